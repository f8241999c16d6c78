# aff-sitl run --plant helicopter --seed 5 --config docs/examples/noisy_sensors.yaml
# The noisy configuration of issue 13 (docs/flight-quality.md §6): a noisy LOS sensor with 5 %
# dropouts and white-noise navigation, with the guidance's LOS processing matched to it: the
# LOS tracker (1 rad/s), the NN update's dead-zone (0.15 m) with a weaker sigma-modification
# (k_w 0.05: the dead-zone bounds the weights; the paper's 0.2 holds e outside the zone on the
# legs) and the velocity command along the (tracked) LOS instead of the noisy heading; the
# speed pre-filter as a notch at the autopilot's speed resonance (docs/flight-quality.md §6.5:
# target 2.2 rad/s = the modelled resonance, zeta 0.7, so its high-frequency gain is 1 and
# not the 5x of the noise-free 5 rad/s) with its ramp lag (0.41 s) given back by a lead that
# acts below 1 rad/s only, and a smooth acceleration feed-forward (0.3 rad/s) that takes the
# autopilot reference model's lag out of the leader's deceleration; the autopilot's horizontal
# outer loop matched to the noisy navigation (§6.4-§6.5: its reference model at 0.9 rad/s
# instead of 1.0, and a weaker outer NN training weight, 0.02 instead of 0.2, which pass less
# of the navigation noise into the attitude).
los_sensor:
  ros__parameters:
    preset: noisy
    dropout_probability: 0.05
navigation:
  ros__parameters:
    position_noise_std: 0.3
    velocity_noise_std: 0.1
    heading_noise_std: 0.01
guidance:
  ros__parameters:
    los_filter_bandwidth: 1.0
    nn_dead_zone: 0.15
    k_w: 0.05
    velocity_direction: los
    speed_prefilter_wn: 2.2
    speed_prefilter_zeta: 0.7
    speed_lead: 0.41
    speed_lead_wn: 1.0
    speed_lead_zeta: 0.7
    speed_feedforward_wn: 0.3
autopilot:
  ros__parameters:
    jk.outer_wn_horizontal: 0.9
    jk.nn_q_outer: 0.02
