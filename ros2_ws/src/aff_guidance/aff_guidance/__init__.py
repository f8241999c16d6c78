"""Adaptive neural-network velocity-command formation guidance (Moon et al., AHS 2007) with baselines."""
