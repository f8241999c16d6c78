"""
The one entry point the guidance node and the in-process loop use (ROS-free).

``law = make_guidance(params)`` then, every guidance tick, ``out = law.step(t, dt, meas)``
with a :class:`GuidanceMeasurement` (a NaN range/LOS angle means the sample was dropped: the
law holds, see ``hold``), returning a :class:`GuidanceOutput`. The first call initialises
``R_c = R`` and ``P_com`` = the own position. The law of ``params.mode`` is an installed
plug-in (:mod:`aff_common.plugins`; the built-in three are :mod:`aff_guidance.laws`).
"""

from aff_common.choices import PAPER_GUIDANCE_MODES
from aff_common.config import ConfigError
from aff_common.plugins import guidance_law

from .interface import GuidanceMeasurement, GuidanceOutput
from .laws import BuiltinLaw
from .params import GuidanceParams
from .slant_law import SlantGuidance

__all__ = ['GuidanceMeasurement', 'GuidanceOutput', 'GuidanceParams', 'make_guidance']


def make_guidance(params):
    """
    Return the guidance law selected by ``params.mode``.

    Parameters
    ----------
    params : GuidanceParams
        ``mode`` names an installed law (:mod:`aff_common.plugins`, docs/plugins.md), whose
        ``make_core(params.law_params, params)`` makes it: ``'adaptive'`` / ``'proportional'``
        give a :class:`VelocityGuidance`, ``'acceleration'`` an
        :class:`AccelerationGuidance` (:mod:`aff_guidance.laws`); with ``vertical_mode =
        'offset'`` that planar law is wrapped in the three-dimensional
        :class:`aff_guidance.slant_law.SlantGuidance` (docs/guidance-3d.md).
        ``law_params`` None for a law with parameters of its own: their defaults.

    Returns
    -------
    object
        With ``step(t, dt, meas) -> GuidanceOutput`` and ``restart()``
        (:class:`aff_common.plugins.GuidanceCore`).

    Raises
    ------
    aff_common.config.ConfigError
        The law is not installed or fails to load; ``vertical_mode = 'offset'`` with a
        plug-in law (the three-dimensional channel wraps the built-in laws only).

    """
    law = guidance_law(params.mode)
    own = params.law_params
    if own is None and law.params_type is not None:
        own = law.params_type()
    check_vertical_mode(law, params)
    core = law.make_core(own, params)
    return SlantGuidance(core, params) if params.vertical_mode == 'offset' else core


def check_vertical_mode(law, params):
    """Raise ConfigError if ``vertical_mode = 'offset'`` asks to wrap a plug-in ``law``."""
    if params.vertical_mode == 'offset' and not isinstance(law, BuiltinLaw):
        raise ConfigError(f"guidance.vertical_mode: 'offset' wraps the built-in laws "
                          f"({', '.join(PAPER_GUIDANCE_MODES)}) only; law {params.mode!r} is "
                          "a plug-in (a vertical command is its own output's)")
