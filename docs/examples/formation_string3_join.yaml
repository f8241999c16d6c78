# A string of three that joins up from the paper's start (docs/formations.md §6): each
# follower starts 200 ft behind the vehicle ahead. With one range filter for all, the third
# overruns the second (5.5 ft apart); a filter twice as slow for each later follower lets
# each close after the one ahead has settled (never closer than 98 ft).
# aff-sitl run --formation docs/examples/formation_string3_join.yaml --plant helicopter --duration 90
topology: string
followers:
  - {initial_north: -60.96, initial_east: 0.0}              # /follower_1: tau 3 s (the default)
  - {initial_north: -121.92, initial_east: 0.0, tau: 6.0}   # /follower_2
  - {initial_north: -182.88, initial_east: 0.0, tau: 12.0}  # /follower_3
