# Default parameters of the plant node (SI units unless a name says otherwise).
# Generated from the node's schema; tests/test_config_files.py keeps the two equal.
# Use with: ros2 run aff_sim plant_node --ros-args --params-file plant.yaml
plant:
  ros__parameters:
    rate_hz: 100.0
    time_mode: lockstep
    fidelity: point_mass
    duration: 200.0
    initial_north: -60.96
    initial_east: 0.0
    initial_heading_deg: 0.0
    realtime_factor: 1.0
    point_mass: {velocity_time_constant: 2.0, max_accel: 3.0, heading_time_constant: 0.5, max_yaw_rate: 0.5236,
      substep: 0.002, altitude: 20.0}
