# Default parameters of the leader node (SI units unless a name says otherwise).
# Generated from the node's schema; tests/test_config_files.py keeps the two equal.
# Use with: ros2 run aff_sim leader_node --ros-args --params-file leader.yaml
leader:
  ros__parameters: {rate_hz: 50.0, time_mode: lockstep, scenario: paper_box, initial_north: 0.0, initial_east: 0.0,
    initial_heading_deg: 0.0}
