"""
The sets of named choices that several packages check or list, each defined once (ROS-free).

Plain tuples of the strings that parameter files, node parameters and the command line carry,
so those values stay as they are. Where the order matters it is the order they are listed in.
``GUIDANCE_MODES`` (:func:`guidance_modes`) and ``PLANT_FIDELITIES`` (:func:`plant_fidelities`)
are read from the installed distributions: the plug-ins registered (docs/plugins.md).

"""

# The built-in plant models (aff_sim, with their autopilots in aff_autopilot); every installed
# one is plant_fidelities().
PAPER_PLANT_FIDELITIES = ('point_mass', 'helicopter')

# The paper's three guidance laws (built in, registered by aff_guidance): the demo flies
# them in this order.
PAPER_GUIDANCE_MODES = ('adaptive', 'proportional', 'acceleration')

# Unit systems of a parameter file (guidance.units) and of the figures (aff-sitl plot --units).
UNIT_SYSTEMS = ('si', 'ft')

# How a node is clocked: the time_mode parameter, aff-sitl --mode.
TIME_MODES = ('lockstep', 'realtime')

# Which producer stamp a lockstep input needs at tick t (aff_common.ros.simnode): exactly t,
# the newest at or before t, or the newest strictly before t.
STAMP_RULES = ('same', 'latest', 'previous')


def guidance_modes():
    """
    Return the installed guidance laws: guidance.mode, aff-sitl run --guidance.

    From the registry of the entry-point group ``aff_sitl.guidance_laws``
    (:mod:`aff_common.plugins`): the paper's three first, in their order, then any plug-in
    law, by name.
    """
    from .plugins import law_names
    names = law_names()
    return (tuple(m for m in PAPER_GUIDANCE_MODES if m in names)
            + tuple(n for n in names if n not in PAPER_GUIDANCE_MODES))


def plant_fidelities():
    """
    Return the installed plant models: plant.fidelity, autopilot.fidelity, aff-sitl --plant.

    From the registry of ``aff_sitl.plants`` (:mod:`aff_common.plugins`): the built-in two
    first, then any plug-in, by name.
    """
    from .plugins import PLANTS
    return PLANTS.names()


def __getattr__(name):
    # GUIDANCE_MODES and PLANT_FIDELITIES are read from the installed entry points when asked.
    if name == 'GUIDANCE_MODES':
        return guidance_modes()
    if name == 'PLANT_FIDELITIES':
        return plant_fidelities()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
