"""Adaptive NN velocity-command formation guidance (Moon et al., AHS 2007) and baselines."""
