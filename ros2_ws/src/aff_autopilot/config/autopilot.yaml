# Default parameters of the autopilot node (SI units unless a name says otherwise).
# Generated from the node's schema; tests/test_config_files.py keeps the two equal.
# Use with: ros2 run aff_autopilot autopilot_node --ros-args --params-file autopilot.yaml
autopilot:
  ros__parameters: {rate_hz: 100.0, time_mode: lockstep, command_rate_hz: 50.0, position_gain: 0.5, max_position_error: 15.24}
