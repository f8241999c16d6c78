# Default parameters of the navigation node (SI units unless a name says otherwise).
# Generated from the node's schema; tests/test_config_files.py keeps the two equal.
# Use with: ros2 run aff_sensors navigation_node --ros-args --params-file navigation.yaml
navigation:
  ros__parameters: {rate_hz: 100.0, time_mode: lockstep, seed: 2, position_noise_std: 0.0, velocity_noise_std: 0.0,
    heading_noise_std: 0.0}
