"""
The guidance node (the paper's secondary flight computer).

Ticks at its rate (default 50 Hz) on ``/follower/secondary/los`` (the latest LOS sample)
and ``/follower/secondary/nav/odom`` (own ship, from the primary over the downlink), runs
the guidance law of ``mode`` (adaptive, proportional or acceleration;
:mod:`aff_guidance.velocity_law`, :mod:`aff_guidance.accel_law`; or a plug-in law,
docs/plugins.md) with its holds and
fall-back (:class:`aff_guidance.guidance_tick.GuidanceTick`) and publishes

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
``nav_age_limit_s`` and ``los_age_limit_s`` [s]; and each installed plug-in law's own
parameters under ``<law>.`` (``pd_range.kp``; docs/plugins.md), ``mode`` naming the law.
"""

import dataclasses

from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from aff_common.choices import UNIT_SYSTEMS
from aff_common.config import check_choice, check_number
from aff_common.plugins import GUIDANCE_LAWS, guidance_law, parameter_sections
from aff_common.ros.conversions import (gap_aware, joint_state_writer, link_gap_cdr,
                                        relative_position_from_point_cdr, restamp_cdr,
                                        state_from_odometry_cdr, trajectory_writer)
from aff_common.ros.simnode import period_ns, run_node
from aff_common.ros.ticknode import Binding, In, Out, TickNode
from aff_common.schema import NodeSchema
from aff_common.tick import NO_SAMPLE

from .guidance import check_vertical_mode
from .guidance_tick import GuidanceTick
from .params import GuidanceParams


def _read_los(data):
    """
    Return leader minus follower [m; NED] of a serialized LOS sample, or NO_SAMPLE if none.

    A dropped sample (NaN: the sensor's answer) or a malformed one is no measurement this
    tick, not a rejected message (not counted, not warned about, and in realtime mode it
    replaces the last sample).
    """
    relative = relative_position_from_point_cdr(data)
    return NO_SAMPLE if relative is None else relative


def _command_writer():
    """Return ``write(t_ns, command) -> bytes``: the trajectory, or a link gap for None."""
    write, gap = trajectory_writer(), link_gap_cdr(MultiDOFJointTrajectory)
    return lambda t_ns, command: (restamp_cdr(gap, t_ns) if command is None
                                  else write(t_ns, command))


SCHEMA = NodeSchema('guidance', {
    'units': ('si', 'units of the length parameters: si or ft (the paper)'),
    'los_rate_hz': (50.0, 'rate of the LOS sensor [Hz]'),
    'nav_age_limit_s': (0.5, 'hold the last navigation sample this long, then fall back [s]'),
    'los_age_limit_s': (2.0, 'hold through LOS dropouts this long, then fall back [s]'),
}, {'': GuidanceParams}, skip=('rate_hz', 'law_params'), plugin_sections=parameter_sections)
"""The node's parameters: its own, GuidanceParams', and each installed plug-in law's own
under ``<law>.`` (:func:`aff_common.plugins.parameter_sections`, docs/plugins.md)."""


def build(values, rate_hz):
    """
    Validate the guidance parameters; return GuidanceParams in SI (raises ConfigError).

    The law of ``mode`` is loaded (:func:`aff_common.plugins.guidance_law`); its own
    parameters (section ``<mode>.``) become ``law_params``. Every plug-in section given is
    checked by its law, flown or not (a campaign may cross a law's parameter with others).
    """
    for key in ('nav_age_limit_s', 'los_age_limit_s'):
        check_number('guidance', key, SCHEMA.scalar(values, key), 0.0)
    units = check_choice('guidance', 'units', SCHEMA.scalar(values, 'units'),
                         UNIT_SYSTEMS)
    given = SCHEMA.section(values, '')
    given['rate_hz'] = rate_hz  # the node's tick rate is the law's rate
    params = GuidanceParams.from_config(given, units)
    law = guidance_law(params.mode)
    check_vertical_mode(law, params)
    own = GUIDANCE_LAWS.params_of(SCHEMA, values, params.mode, 'guidance.mode', units)
    if law.params_type is not None and own is not None:
        params = dataclasses.replace(params, law_params=own)
    return params


def bind(values, rate_hz, vehicle):
    """Return the node's tick and ports (:mod:`aff_common.ros.ticknode`)."""
    tick = GuidanceTick(build(values, rate_hz), period_ns(rate_hz),
                        SCHEMA.scalar(values, 'nav_age_limit_s'),
                        SCHEMA.scalar(values, 'los_age_limit_s'))
    return Binding(tick,
                   (In('los', 'los', PointStamped, _read_los, 'latest',
                       SCHEMA.scalar(values, 'los_rate_hz')),
                    In('nav', 'nav/odom', Odometry, gap_aware(state_from_odometry_cdr))),
                   (Out('command', 'guidance/command', MultiDOFJointTrajectory,
                        _command_writer()),
                    Out('state', 'guidance/state', JointState, joint_state_writer('map'))))


class GuidanceNode(TickNode):
    """Runs the formation guidance law (:class:`aff_guidance.guidance_tick.GuidanceTick`)."""

    def __init__(self, **kwargs):
        super().__init__('guidance', 50.0, SCHEMA, bind, **kwargs)


def main(args=None):
    """Run the guidance node."""
    raise SystemExit(run_node(lambda: GuidanceNode(), args))


if __name__ == '__main__':
    main()
