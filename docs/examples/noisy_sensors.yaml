# aff-sitl run --plant helicopter --seed 5 --config docs/examples/noisy_sensors.yaml
# The noisy configuration of issue 13 (docs/flight-quality.md §6): a noisy LOS sensor with 5 %
# dropouts and white-noise navigation, with the guidance's LOS processing matched to it: the
# LOS tracker (1 rad/s), the NN update's dead-zone (0.15 m) with a weaker sigma-modification
# (k_w 0.05: the dead-zone bounds the weights; the paper's 0.2 holds e outside the zone on the
# legs) and the velocity command along the (tracked) LOS instead of the noisy heading; the
# autopilot's horizontal outer loop matched to the noisy navigation (docs/flight-quality.md
# §6.4: a slower outer reference model, 0.8 rad/s instead of 1.0, and a weaker outer NN
# training weight, 0.02 instead of 0.2, which pass less of the noise into the attitude); the
# helicopter's speed pre-filter off (docs/flight-quality.md §4.2: it raises the range noise's
# gain in the band it shapes).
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
    speed_prefilter_wn: 0.0
autopilot:
  ros__parameters:
    jk.outer_wn_horizontal: 0.8
    jk.nn_q_outer: 0.02
