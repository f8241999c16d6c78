# Default parameters of the los_sensor node (SI units unless a name says otherwise).
# Generated from the node's schema; tests/test_config_files.py keeps the two equal.
# Use with: ros2 run aff_sensors los_sensor_node --ros-args --params-file los_sensor.yaml
los_sensor:
  ros__parameters: {rate_hz: 50.0, time_mode: lockstep, seed: 1, preset: ideal, range_noise_std: 0.0,
    azimuth_noise_std: 0.0, elevation_noise_std: 0.0, range_bias: 0.0, azimuth_bias: 0.0, elevation_bias: 0.0,
    dropout_probability: 0.0, max_range: 10000.0}
