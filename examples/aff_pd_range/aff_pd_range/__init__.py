"""A classical PD range-keeping guidance law, registered as the plug-in ``pd_range``."""
