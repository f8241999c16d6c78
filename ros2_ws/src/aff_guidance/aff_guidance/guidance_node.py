"""
The guidance node (the paper's secondary flight computer).

Ticks at its rate (default 50 Hz) on ``/follower/secondary/los`` (the latest LOS sample)
and ``/follower/secondary/nav/odom`` (own ship, from the primary over the downlink), runs
the guidance law of ``mode`` (adaptive, proportional or acceleration;
:mod:`aff_guidance.velocity_law`, :mod:`aff_guidance.accel_law`) and publishes

* ``/follower/secondary/guidance/command``: trajectory_msgs/MultiDOFJointTrajectory, one point:
  integrated position command, velocity and acceleration feed-forward (map ENU), heading
  lambda_A as the orientation (paper Eq. 23, REP 147 ``command_trajectory``);
* ``/follower/secondary/guidance/state``: sensor_msgs/JointState whose ``name``/``position``
  are the law's internal signals in SI (R, R_c, R_com, e, V_ad, V_h, V_com, W_norm, ...).

Topic names are relative (``los``, ``nav/odom``, ``guidance/...``); the graph starts the
node in ``/follower/secondary`` (the secondary flight computer), which gives the names
above; the uplink carries the command to the primary.

Stale inputs (docs/datalink.md): a navigation sample that does not arrive (a datalink gap)
or is rejected is replaced by the last valid one for up to ``nav_age_limit_s``; a dropped
LOS sample is the law's own hold (velocity command kept, NN and filters frozen) for up to
``los_age_limit_s``. Beyond either limit the node falls back: it publishes a gap instead of
a command (the autopilot then holds a hover), does not step the law (its NN weights stay
as they were) and publishes the last signals with ``hold`` = 2; at the first tick whose
inputs are fresh again it restarts the law from them, the weights kept.

Parameters: the fields of :class:`aff_guidance.params.GuidanceParams`, in the units of
``units`` (``si`` or the paper's ``ft``; converted once, here), ``los_rate_hz``,
``nav_age_limit_s`` and ``los_age_limit_s`` [s].
"""

import math

from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from aff_common.command import TrajectoryCommand
from aff_common.config import check_choice, check_number
from aff_common.ros.conversions import (gap_aware, joint_state_writer, link_gap_cdr,
                                        relative_position_from_point_cdr, restamp_cdr,
                                        state_from_odometry_cdr, trajectory_writer)
from aff_common.ros.simnode import NS_PER_S, SimNode, run_node
from aff_common.schema import NodeSchema

from .interface import GuidanceMeasurement
from .params import GuidanceParams, UNITS
from .guidance import make_guidance

_NO_LOS = (math.nan, math.nan, math.nan)


def _los_from_point(data):
    """
    Return (range [m], lambda_A [rad], elevation [rad, up]) of a serialized LOS sample.

    NaNs = none. The elevation is used by the three-dimensional law only
    (docs/guidance-3d.md).
    """
    rel = relative_position_from_point_cdr(data)
    if rel is None:
        return _NO_LOS
    horizontal = math.hypot(rel[0], rel[1])
    return horizontal, math.atan2(rel[1], rel[0]), math.atan2(-rel[2], horizontal)


SCHEMA = NodeSchema('guidance', {
    'units': ('si', 'units of the length parameters: si or ft (the paper)'),
    'los_rate_hz': (50.0, 'rate of the LOS sensor [Hz]'),
    'nav_age_limit_s': (0.5, 'hold the last navigation sample this long, then fall back [s]'),
    'los_age_limit_s': (2.0, 'hold through LOS dropouts this long, then fall back [s]'),
}, {'': GuidanceParams}, skip=('rate_hz',))


def build(values, rate_hz):
    """Validate the guidance parameters; return GuidanceParams in SI (raises ConfigError)."""
    for key in ('nav_age_limit_s', 'los_age_limit_s'):
        check_number('guidance', key, SCHEMA.scalar(values, key), 0.0)
    units = check_choice('guidance', 'units', SCHEMA.scalar(values, 'units'), UNITS)
    given = SCHEMA.section(values, '')
    given['rate_hz'] = rate_hz  # the node's tick rate is the law's rate
    return GuidanceParams.from_config(given, units)


class GuidanceNode(SimNode):
    """Runs the formation guidance law."""

    def __init__(self, **kwargs):
        super().__init__('guidance', 50.0, **kwargs)
        values = self.declare_schema(SCHEMA)
        self.params = build(values, self.rate_hz)
        los_rate = SCHEMA.scalar(values, 'los_rate_hz')
        self.law = make_guidance(self.params)
        self.dt = self.period_ns / NS_PER_S
        self.los_missing = 0
        self.fallback_ticks = 0
        self._los_age = 0  # ticks since the last valid LOS sample
        self._limits = (SCHEMA.scalar(values, 'nav_age_limit_s') / self.dt,
                        SCHEMA.scalar(values, 'los_age_limit_s') / self.dt)  # [ticks]
        self._gap = link_gap_cdr(MultiDOFJointTrajectory)
        self._cmd_pub = self.add_output('guidance/command', MultiDOFJointTrajectory)
        self._state_pub = self.add_output('guidance/state', JointState)
        self._cmd_cdr, self._state_cdr = trajectory_writer(), joint_state_writer('map')
        self.add_input('los', PointStamped, _los_from_point, 'latest', los_rate, raw=True)
        self.add_input('nav/odom', Odometry, gap_aware(state_from_odometry_cdr), raw=True)
        self.start_schedule()

    def on_tick(self, t_ns, inputs):
        """Run one guidance step and publish its command and signals (or hold, or fall back)."""
        nav = self.held(inputs, 'nav/odom')
        los = inputs['los'] or _NO_LOS
        if not math.isfinite(los[0]):
            self.los_missing += 1
            self._los_age += 1
        else:
            self._los_age = 0
        if (nav is None  # before the first valid sample (a link's latency): nothing to guide
                or self.held_age('nav/odom') > self._limits[0]
                or self._los_age > self._limits[1]):
            self._fall_back(t_ns)
            return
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
        self._cmd_pub.publish(self._cmd_cdr(t_ns, command))
        self._signals = {**out.signals, 'los_missing': float(self.los_missing)}
        self._state_pub.publish(self._state_cdr(t_ns, self._signals))

    def _fall_back(self, t_ns):
        """
        Publish no command (a gap: the autopilot falls back to its hover hold).

        Called when the inputs are too old. The law is not stepped (its NN weights stay as
        they were at the last valid tick); when the data returns it restarts from it
        (:meth:`aff_guidance.interface.GuidanceLaw.restart`: filter, hedge, position command
        and delay lines from the fresh sample, the weights kept). The state repeats the last
        signals with ``hold`` = 2.
        """
        self.fallback_ticks += 1
        self._fell_back = True
        self._cmd_pub.publish(restamp_cdr(self._gap, t_ns))
        self._state_pub.publish(self._state_cdr(t_ns, {**self._signals, 'hold': 2.0,
                                                       'los_missing': float(self.los_missing)}))

    _down = None
    _fell_back = False
    _signals = {}  # the last published signals (none before the first step)

    def report_counters(self, **extra):
        """Add the count of ticks without a LOS measurement."""
        super().report_counters(los_missing=self.los_missing,
                                fallback_ticks=self.fallback_ticks, **extra)


def main(args=None):
    """Run the guidance node."""
    raise SystemExit(run_node(lambda: GuidanceNode(), args))


if __name__ == '__main__':
    main()
