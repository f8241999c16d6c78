"""Simulated passive line-of-sight range/angle sensor and own-ship navigation."""
