"""Autopilot: trajectory tracking for the point-mass plant (helicopter autopilot later)."""
