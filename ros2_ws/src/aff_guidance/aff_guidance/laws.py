"""
The built-in guidance laws as plug-ins of ``aff_sitl.guidance_laws`` (ROS-free).

``setup.py`` registers :data:`ADAPTIVE`, :data:`PROPORTIONAL` and :data:`ACCELERATION` under
their names; :func:`aff_guidance.guidance.make_guidance` finds every law, these included,
through :func:`aff_common.plugins.guidance_law`. Their parameters are the guidance node's own
(:class:`aff_guidance.params.GuidanceParams`, no section of their own), so ``params_type`` is
None.
"""

from .accel_law import AccelerationGuidance
from .velocity_law import VelocityGuidance


class BuiltinLaw:
    """
    A law of this package: its core is built from the node's GuidanceParams alone.

    Parameters
    ----------
    name : str
        The law's name (``guidance.mode``).
    core : type
        The law's class, called with the GuidanceParams.

    """

    params_type = None
    schema_fields = ()

    def __init__(self, name, core):
        self.name = name
        self._core = core

    def params_from_config(self, mapping, units):
        """Return None: the law's parameters are the node's GuidanceParams."""
        return None

    def make_core(self, params, guidance):
        """Return the law's core for the node's GuidanceParams ``guidance``."""
        return self._core(guidance)

    def __repr__(self):
        return f'BuiltinLaw({self.name!r})'


ADAPTIVE = BuiltinLaw('adaptive', VelocityGuidance)
"""The paper's adaptive velocity-command law (NN and PCH; Fig. 10)."""
PROPORTIONAL = BuiltinLaw('proportional', VelocityGuidance)
"""The same law with the NN off (Fig. 9)."""
ACCELERATION = BuiltinLaw('acceleration', AccelerationGuidance)
"""The acceleration-command baseline (Ref. [10] reconstructed; Fig. 12)."""
