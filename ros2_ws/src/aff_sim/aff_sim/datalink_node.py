"""
The datalink between the follower's flight computers: one direction per node.

A link node takes what one computer sends (``tx``) and publishes what the other receives
(``rx``), through :class:`aff_sim.datalink.Datalink` (rate = the node's tick rate, latency
and jitter in ticks, seeded loss, outage windows). Messages are relayed as they were sent
(the CDR bytes), restamped with the delivery tick; a tick at which nothing arrives
publishes a gap message (header.frame_id ``datalink/gap``,
:data:`aff_common.ros.conversions.LINK_GAP_FRAME`), which readers take as "no sample", so
lockstep never stalls on a lost message.

``status`` (sensor_msgs/JointState, stamped with the tick) carries the counters: ``sent``,
``dropped``, ``delivered``, ``stale`` (overtaken by a newer sample) [count], ``age`` (delay
of the sample delivered at this tick [s], NaN if none) and ``source_time`` (its stamp on
the sending computer [s], NaN if none: the time onboard the primary of the paper's
downlink).

Two directions, each its own module and node (:mod:`aff_sim.downlink_node`,
:mod:`aff_sim.uplink_node`):

* down (primary -> secondary): nav_msgs/Odometry, the navigation state (inertial
  position, body velocity and rates, stamped with the primary's time), and
  geometry_msgs/Vector3Stamped, the autopilot's body angular-rate command
  (``tx_rate_command`` -> ``rx_rate_command``), both taken at the same tick;
* up (secondary -> primary): trajectory_msgs/MultiDOFJointTrajectory, the guidance
  command, the sender's newest at or before the tick (``tx_rate_hz``).

What one tick offers is one frame of the link: every channel of the direction, lost or
delayed together (one radio packet); a lost frame publishes a gap on each channel.

The tick is :class:`aff_sim.datalink.DatalinkTick`, with each direction's ports
(:func:`bind`). Parameters: ``preset`` (:data:`aff_sim.datalink.PRESETS`), ``seed``,
``tx_rate_hz``, ``rate_command_rate_hz`` (the downlink's second channel) and the fields of
:class:`aff_sim.datalink.LinkParams`, which override the preset's.
"""

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from aff_common.lockstep import period_ns
from aff_common.ros.conversions import (is_link_gap, joint_state_writer, link_gap_cdr,
                                        restamp_cdr, stamp_ns_from_cdr)
from aff_common.ros.ticknode import Binding, In, Out
from aff_common.schema import NodeSchema

from .datalink import DatalinkTick, LinkParams, preset_params, PRESETS

DIRECTIONS = {
    'down': (('', Odometry, 'same', 'tx_rate_hz'),
             ('_rate_command', Vector3Stamped, 'same', 'rate_command_rate_hz')),
    'up': (('', MultiDOFJointTrajectory, 'latest', 'tx_rate_hz'),),
}
"""The channels each direction carries: (suffix of ``tx``/``rx``, message type, stamp rule,
the parameter giving the sender's rate)."""

_LINK = {
    'preset': ('ideal', 'link configuration: ' + ', '.join(PRESETS)),
    'seed': (3, 'loss and jitter seed'),
    'tx_rate_hz': (50.0, 'rate of the sending node [Hz] (uplink: the guidance rate)'),
}
SCHEMAS = {
    'up': NodeSchema('uplink', _LINK, {'': LinkParams}),
    'down': NodeSchema('downlink', {**_LINK, 'rate_command_rate_hz': (
        100.0, "rate of the autopilot's rate command [Hz]")}, {'': LinkParams}),
}
"""Each direction's parameters: the downlink has a second channel, the rate command."""


def build(values, schema):
    """Validate the parameters of one direction's ``schema``; return (LinkParams, seed)."""
    given = schema.section(values, '')
    return (preset_params(schema.scalar(values, 'preset'), given),
            schema.scalar(values, 'seed'))


def _sample(data):
    """Return ``(stamp [ns], bytes)`` of a sent message, or None for a gap (nothing sent)."""
    return None if is_link_gap(data) else (stamp_ns_from_cdr(data), bytes(data))


def _relay_writer(msg_type):
    """Return ``write(t_ns, data)``: the bytes restamped with the tick, a gap for None."""
    gap = link_gap_cdr(msg_type)

    def write(t_ns, data):
        return restamp_cdr(gap if data is None else data, t_ns)
    return write


def bind(values, rate_hz, direction):
    """Return the tick and ports of one ``direction`` (:mod:`aff_common.ros.ticknode`)."""
    schema = SCHEMAS[direction]
    channels = DIRECTIONS[direction]
    tick = DatalinkTick(*build(values, schema), period_ns(rate_hz),
                        [('tx' + suffix, 'rx' + suffix) for suffix, *_ in channels])
    # Realtime: only the first channel holds the link's ticks back. The autopilot sends its
    # rate command once guidance has spoken, and guidance waits for the navigation state
    # this link carries.
    inputs = tuple(In('tx' + suffix, 'tx' + suffix, msg_type, _sample, rule,
                      schema.scalar(values, rate_key), gates_realtime=i == 0)
                   for i, (suffix, msg_type, rule, rate_key) in enumerate(channels))
    outputs = tuple(Out('rx' + suffix, 'rx' + suffix, msg_type, _relay_writer(msg_type))
                    for suffix, msg_type, *_ in channels)
    return Binding(tick, inputs, outputs + (Out('status', 'status', JointState,
                                                joint_state_writer()),))
