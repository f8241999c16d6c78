"""
The downlink node in-process: delay, loss and gaps on the wire, and its counters.

What it relays is the sender's message byte for byte but for the stamp (the delivery tick);
a tick without delivery publishes the gap message, which readers take as "no sample". The
navigation state and the autopilot's rate command travel in one frame: delayed and lost
together.
"""

import math

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from aff_common.frames import quat_from_euler
from aff_common.ros.conversions import (gap_aware, is_link_gap, NO_SAMPLE,
                                        odometry_from_state, rate_command_from_vector3,
                                        restamp_cdr, state_from_odometry_cdr,
                                        vector3_from_rate_command)
from aff_common.ros.domain import DomainLease
from aff_common.ros.qos import DATA_QOS
from aff_common.state import VehicleState
from aff_sim.downlink_node import DownlinkNode

TICK = 20_000_000  # 50 Hz [ns]


def odometry(k):
    """Return the sender's sample of tick k: its North position is k metres."""
    state = VehicleState([float(k), 2.0, -20.0], [1.0, 0.0, 0.0],
                         quat_from_euler(0.0, 0.0, 0.3), [0.0, 0.0, 0.1])
    return odometry_from_state(k * TICK, 'follower/base_link', state)


def rate_command(k):
    """Return the autopilot's rate command of tick k: p = k rad/s [FRD]."""
    return vector3_from_rate_command(k * TICK, 'follower/base_link', [float(k), -0.25, 0.5])


@pytest.fixture
def link():
    lease = DomainLease()
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=lease.domain_id)
    params = [Parameter('latency_ticks', value=2),
              Parameter('outages', value=[5 * TICK * 1e-9, 7 * TICK * 1e-9])]
    node = DownlinkNode(context=context, namespace='/follower', parameter_overrides=params)
    peer = rclpy.create_node('link_test_peer', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(peer)
    got = {'rx': [], 'rates': [], 'status': []}
    tx = peer.create_publisher(Odometry, '/follower/tx', DATA_QOS)
    tx_rates = peer.create_publisher(Vector3Stamped, '/follower/tx_rate_command', DATA_QOS)
    peer.create_subscription(Odometry, '/follower/rx', got['rx'].append, DATA_QOS, raw=True)
    peer.create_subscription(Vector3Stamped, '/follower/rx_rate_command', got['rates'].append,
                             DATA_QOS, raw=True)
    peer.create_subscription(JointState, '/follower/status', got['status'].append, DATA_QOS)

    def spin_until(condition, timeout=10.0):
        deadline = peer.get_clock().now().nanoseconds + timeout * 1e9
        while not condition():
            assert peer.get_clock().now().nanoseconds < deadline, 'timed out'
            executor.spin_once(timeout_sec=0.05)

    spin_until(lambda: tx.get_subscription_count() == tx_rates.get_subscription_count() == 1
               and all(pub.get_subscription_count() == 1 for _, pub in node._out_ports))

    def send(k, odom=None, rates=None):
        tx.publish(odometry(k) if odom is None else odom)
        tx_rates.publish(rate_command(k) if rates is None else rates)
    yield node, send, got, spin_until
    executor.shutdown()
    node.destroy_node()
    peer.destroy_node()
    rclpy.try_shutdown(context=context)
    lease.release()


def test_delay_outage_and_gaps_on_the_wire(link):
    node, send, got, spin_until = link
    for k in range(10):
        send(k)
    spin_until(lambda: len(got['rx']) == len(got['rates']) == len(got['status']) == 10)
    read = gap_aware(state_from_odometry_cdr)
    delivered = {}
    for k, data in enumerate(got['rx']):
        value = read(data)
        if value is NO_SAMPLE:
            continue
        offer = round(value.position_ned[0])
        delivered[k] = offer
        # byte for byte what was sent, restamped with the delivery tick
        assert data == restamp_cdr(serialize_message(odometry(offer)), k * TICK)
        # the rate command of the same offer tick, in the same frame
        assert got['rates'][k] == restamp_cdr(serialize_message(rate_command(offer)), k * TICK)
    assert all(is_link_gap(got['rates'][k]) for k in set(range(10)) - set(delivered))
    assert rate_command_from_vector3(rate_command(3)) == pytest.approx([3.0, -0.25, 0.5])
    # two ticks late; the samples offered at ticks 5 and 6 (in the outage) never arrive
    assert delivered == {2: 0, 3: 1, 4: 2, 5: 3, 6: 4, 9: 7}
    last = dict(zip(got['status'][-1].name, got['status'][-1].position))
    assert (last['sent'], last['dropped'], last['delivered'], last['stale']) == (10, 2, 6, 0)
    assert last['age'] == pytest.approx(2 * TICK * 1e-9)
    assert last['source_time'] == pytest.approx(7 * TICK * 1e-9)
    gap = dict(zip(got['status'][7].name, got['status'][7].position))
    assert math.isnan(gap['age']) and math.isnan(gap['source_time'])
    assert node.rejected == {}


def test_a_gap_sent_into_the_link_is_not_a_sample(link):
    # A sender with nothing valid (e.g. guidance in its fallback) sends a gap: not counted sent.
    node, send, got, spin_until = link
    gap = Odometry()
    gap.header.frame_id = 'datalink/gap'
    rates_gap = Vector3Stamped()
    rates_gap.header.frame_id = 'datalink/gap'
    send(0, gap, rates_gap)
    send(1)
    spin_until(lambda: len(got['status']) == 2)
    assert dict(zip(got['status'][1].name, got['status'][1].position))['sent'] == 1
