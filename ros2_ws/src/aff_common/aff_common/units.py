"""
Unit conversions, the one place that knows feet.

The project is SI on the wire and in the cores. Feet appear only where results are
compared with the paper (Moon et al. 2007 works in ft, ft/s, deg) and where a user
writes a configuration in the paper's units.
"""

FT = 0.3048
"""One international foot [m]."""

G0 = 9.80665
"""Standard gravity [m/s^2]."""
