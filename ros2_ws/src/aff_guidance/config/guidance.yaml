# Default parameters of the guidance node (SI units unless a name says otherwise).
# Generated from the node's schema; tests/test_config_files.py keeps the two equal.
# Use with: ros2 run aff_guidance guidance_node --ros-args --params-file guidance.yaml
guidance:
  ros__parameters:
    rate_hz: 50.0
    time_mode: lockstep
    units: si
    los_rate_hz: 50.0
    mode: adaptive
    range_cmd: 30.48
    alpha: 0.25
    tau: 3.0
    lyap_q: 0.5
    gamma_w: 0.5
    gamma_v: 5.381955208354861
    k_w: 0.2
    k_v: 0.009290304000000001
    activation: [0.2, 0.4, 0.6000000000000001, 0.8, 1.0, 1.2, 1.4000000000000001, 1.6]
    n1: 3
    delay: 0.5
    norm_range: 30.48
    norm_speed: 9.144
    nn_los_inputs: false
    nn_w_max: 0.0
    nn_v_max: 0.0
    freeze_nn_in_remark1: false
    c_min: 0.3
    v_min: -4.572
    v_max: 18.288
    accel_limit: 2.7432000000000003
    velocity_direction: heading
    position_leash: 15.24
    literal_eq12_sign: false
    accel_omega_c: 0.25
    accel_zeta_c: 1.0
    accel_omega_n: 0.5
    accel_zeta: 0.8
    accel_k_psi: 1.0
    accel_deriv_tau: 0.2
    accel_norm: 3.048
    accel_lyap_q: 1.0
