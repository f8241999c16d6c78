"""
The guidance node's tick (ROS-free): the law with its holds, age limits and fall-back.

:class:`GuidanceTick` is what the guidance node (:mod:`aff_guidance.guidance_node`) does at
each tick, on the convention of :mod:`aff_common.tick`: the LOS sample's range, LOS angle and
elevation, the hold of the navigation sample, the age limits of both inputs, the fall-back
and the restart of the law after it, and the initial altitude of the planar laws.
"""

import math

from aff_common.command import TrajectoryCommand
from aff_common.lockstep import NS_PER_S
from aff_common.tick import Held, NO_SAMPLE

from .guidance import make_guidance
from .interface import GuidanceMeasurement

NO_LOS = (math.nan, math.nan, math.nan)
"""The LOS of a tick without a measurement: range, LOS angle and elevation NaN."""


def los_from_relative_position(relative_ned):
    """
    Return (range [m], lambda_A [rad], elevation [rad, up]) of the leader seen from the follower.

    ``relative_ned`` is leader minus follower [m; NED]; None or :data:`NO_SAMPLE` (no
    measurement) give :data:`NO_LOS`. The range is the horizontal one, lambda_A is from
    North, clockwise; the elevation is used by the three-dimensional law only
    (docs/guidance-3d.md).
    """
    if relative_ned is None or relative_ned is NO_SAMPLE:
        return NO_LOS
    north, east, down = relative_ned[0], relative_ned[1], relative_ned[2]
    horizontal = math.hypot(north, east)
    return horizontal, math.atan2(east, north), math.atan2(-down, horizontal)


class GuidanceTick:
    """
    The guidance node's tick: one step of the guidance law, or its hold, or the fall-back.

    ``tick(t_ns, los, nav)``: ``los`` the LOS sample, leader minus follower [m; NED] (None or
    :data:`NO_SAMPLE`: no measurement this tick, a dropout), ``nav`` the own-ship estimate
    (:class:`aff_common.state.VehicleState`, NED/FRD; None if rejected, :data:`NO_SAMPLE` for
    a datalink gap: the last valid one is used). Returns ``{'command': TrajectoryCommand,
    'state': {signal: value}}``: the command (NED, position/velocity/acceleration and heading)
    and the law's signals in SI with ``los_missing``; and, not published, ``measurement``: the
    tick's (range [m], lambda_A [rad], elevation [rad]) of the LOS sample (NaN: none).

    Stale inputs (docs/datalink.md): the last valid navigation sample is used for up to
    ``nav_age_limit_s``; a dropped LOS sample is the law's own hold for up to
    ``los_age_limit_s``. Beyond either limit, or before a first valid navigation sample, the
    tick falls back: its command is None (a gap: the autopilot holds a hover), the law is not
    stepped (its NN weights stay as they were) and the state repeats the last signals with
    ``hold`` = 2; at the first tick whose inputs are fresh again the law restarts from them,
    the weights kept.

    The planar laws hold the altitude of the first navigation sample they step on
    (docs/paper-notes.md §4.8); the three-dimensional one commands the vertical channel.
    """

    def __init__(self, params, period_ns, nav_age_limit_s, los_age_limit_s):
        """
        Make the tick of a law and its period.

        ``params``: GuidanceParams in SI (the node's ``build``); ``period_ns`` the tick period
        [ns]; the age limits [s].
        """
        self.params = params
        self.law = make_guidance(params)
        self.dt = period_ns / NS_PER_S  # [s]
        self.los_missing = 0     # ticks without a LOS measurement
        self.fallback_ticks = 0  # ticks without a command
        self._nav = Held()
        self._los_age = 0  # ticks since the last valid LOS sample
        self._limits = (nav_age_limit_s / self.dt, los_age_limit_s / self.dt)  # [ticks]
        self._down = None  # the initial altitude [m; Down], at the first step
        self._fell_back = False
        self._signals = {}  # the last signals of a step (none before the first)

    def tick(self, t_ns, los, nav):
        """Return the command and signals of tick ``t_ns`` [ns] (see the class)."""
        nav = self._nav.update(nav)
        los = los_from_relative_position(los)
        if not math.isfinite(los[0]):
            self.los_missing += 1
            self._los_age += 1
        else:
            self._los_age = 0
        if (nav is None  # before the first valid sample (a link's latency): nothing to guide
                or self._nav.age > self._limits[0]
                or self._los_age > self._limits[1]):
            return self._fall_back(los)
        if self._fell_back:  # fresh inputs again: restart the law from them, NN weights kept
            self.law.restart()
            self._fell_back = False
        meas = GuidanceMeasurement(range=los[0], los_angle=los[1],
                                   position_ne=nav.position_ned[:2],
                                   velocity_ne=nav.velocity_ned[:2], heading=nav.heading,
                                   elevation=los[2], down=float(nav.position_ned[2]),
                                   velocity_down=float(nav.velocity_ned[2]))
        out = self.law.step(t_ns / NS_PER_S, self.dt, meas)
        if self._down is None:  # hold the initial altitude (docs/paper-notes.md §4.8)
            self._down = float(nav.position_ned[2])
        # The planar laws hold it; the three-dimensional one commands the vertical channel.
        down, w_down, a_down = out.vertical or (self._down, 0.0, 0.0)
        command = TrajectoryCommand([*out.position_cmd_ne, down],
                                    [*out.velocity_cmd_ne, w_down],
                                    [*out.accel_cmd_ne, a_down], out.heading_cmd,
                                    out.heading_rate)
        self._signals = {**out.signals, 'los_missing': float(self.los_missing)}
        return {'command': command, 'state': self._signals, 'measurement': los}

    def _fall_back(self, los):
        """
        Return no command (None: a gap) and the last signals with ``hold`` = 2.

        The inputs are too old. The law is not stepped (its NN weights stay as they were at
        the last valid tick); when the data returns it restarts from it
        (:meth:`aff_guidance.interface.GuidanceLaw.restart`: filter, hedge, position command
        and delay lines from the fresh sample, the weights kept).
        """
        self.fallback_ticks += 1
        self._fell_back = True
        return {'command': None, 'state': {**self._signals, 'hold': 2.0,
                                           'los_missing': float(self.los_missing)},
                'measurement': los}

    def counters(self):
        """Return the ticks without a LOS measurement and those without a command."""
        return {'los_missing': self.los_missing, 'fallback_ticks': self.fallback_ticks}
