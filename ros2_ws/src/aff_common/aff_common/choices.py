"""
The sets of named choices that several packages check or list, each defined once (ROS-free).

Plain tuples of the strings that parameter files, node parameters and the command line carry,
so those values stay as they are. Where the order matters it is the order they are listed in.

"""

# The follower's plant model: plant.fidelity, autopilot.fidelity, aff-sitl --plant.
PLANT_FIDELITIES = ('point_mass', 'helicopter')

# The guidance law: guidance.mode, aff-sitl run --guidance; the demo flies them in this order.
GUIDANCE_MODES = ('adaptive', 'proportional', 'acceleration')

# Unit systems of a parameter file (guidance.units) and of the figures (aff-sitl plot --units).
UNIT_SYSTEMS = ('si', 'ft')

# How a node is clocked: the time_mode parameter, aff-sitl --mode.
TIME_MODES = ('lockstep', 'realtime')

# Which producer stamp a lockstep input needs at tick t (aff_common.ros.simnode): exactly t,
# the newest at or before t, or the newest strictly before t.
STAMP_RULES = ('same', 'latest', 'previous')
