"""
The one entry point the guidance node and the in-process loop use (ROS-free).

``law = make_guidance(params)`` then, every guidance tick, ``out = law.step(t, dt, meas)``
with a :class:`GuidanceMeasurement` (a NaN range/LOS angle means the sample was dropped: the
law holds, see ``hold``), returning a :class:`GuidanceOutput`. The first call initialises
``R_c = R`` and ``P_com`` = the own position.
"""

from .accel_law import AccelerationGuidance
from .interface import GuidanceMeasurement, GuidanceOutput
from .params import GuidanceParams
from .velocity_law import VelocityGuidance

__all__ = ['GuidanceMeasurement', 'GuidanceOutput', 'GuidanceParams', 'make_guidance']


def make_guidance(params):
    """
    Return the guidance law selected by ``params.mode``.

    Parameters
    ----------
    params : GuidanceParams
        ``'adaptive'`` / ``'proportional'`` give a :class:`VelocityGuidance`,
        ``'acceleration'`` an :class:`AccelerationGuidance`.

    Returns
    -------
    object
        With ``step(t, dt, meas) -> GuidanceOutput`` and ``hold(t, dt, meas) -> GuidanceOutput``.

    """
    if params.mode == 'acceleration':
        return AccelerationGuidance(params)
    return VelocityGuidance(params)
