"""
The paper's Fig. 7 chain in the whole graph: the helicopter flies on the filter's estimate.

``aff-sitl run --plant helicopter --navigation ekf --sensors gtmax --datalink default`` for
10 s (composed), read back from the bag: every sensor topic at its rate, each GPS fix stamped
with its measurement time and matching the truth of that time, the navigation estimate close
to the truth with its covariance filled in, and the downlink's frames (navigation state and
the autopilot's body-rate command) arriving on the secondary as sent, delayed as configured.
"""

import json
import os
import sys

import numpy as np
import pytest

from aff_common.frames import quat_multiply, rotvec_from_quat
from aff_common.ros.conversions import (gps_position_from_pose, is_link_gap,
                                        rate_command_from_vector3, stamp_ns_from_cdr,
                                        stamp_to_ns, state_from_odometry)
from aff_recording.bag import message_counts, open_bag, read_messages, read_metadata
from aff_sim.datalink import Datalink, preset_params

from conftest import flight

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'tools'))
from compare_bags import compare, payloads  # noqa: E402 (the tool's own comparison)

pytestmark = pytest.mark.graph

TOPICS = ('/follower/odom', '/follower/primary/nav/odom', '/follower/gps/pose')


LINK_TICK_NS = 20_000_000  # the link's 50 Hz
RATES = ('/follower/primary/autopilot/rate_command', '/follower/secondary/autopilot/rate_command')


FIG7 = flight('fig7_chain', lambda tmp: [
    'run', '--plant', 'helicopter', '--navigation', 'ekf', '--sensors', 'gtmax',
    '--datalink', 'default', '--duration', '10', '--processes', 'one', '--out', tmp / 'ekf',
    '--no-plot'])


@pytest.fixture(scope='module')
def fig7_chain():
    """Fly 10 s of the Fig. 7 chain composed; return the bag."""
    return FIG7()[0] / 'ekf'


def test_helicopter_flies_on_the_ekf_with_gtmax_sensors(fig7_chain):
    out = fig7_chain
    counts = message_counts(str(out))
    assert {t: counts[t] for t in ('/follower/imu', '/follower/gps/pose', '/follower/gps/twist',
                                   '/follower/mag', '/follower/altimeter',
                                   '/follower/primary/nav/odom')} == {
        '/follower/imu': 1001, '/follower/gps/pose': 100, '/follower/gps/twist': 100,
        '/follower/mag': 201, '/follower/altimeter': 101, '/follower/primary/nav/odom': 1001}
    truth, nav, fixes = {}, {}, {}
    for topic, _, msg in read_messages(str(out), TOPICS):
        t = stamp_to_ns(msg.header.stamp)
        if topic == '/follower/gps/pose':
            fixes[t] = gps_position_from_pose(msg)
        else:
            (truth if topic == '/follower/odom' else nav)[t] = (state_from_odometry(msg), msg)
    # Fixes measured every 0.1 s, published 50 ms later with their measurement stamps.
    assert sorted(fixes) == [k * 100_000_000 for k in range(100)]
    errors = np.array([fixes[t] - truth[t][0].position_ned for t in fixes])
    assert np.all(np.abs(errors) < 5.0 * np.array([0.38, 0.38, 0.76]))
    assert errors[:, :2].std() == pytest.approx(0.38, rel=0.25)  # 200 samples: within 25 %
    late = [t for t in nav if t >= 2_000_000_000]
    dp = np.array([nav[t][0].position_ned - truth[t][0].position_ned for t in late])
    att = np.array([rotvec_from_quat(quat_multiply(
        truth[t][0].quaternion * [1.0, -1.0, -1.0, -1.0], nav[t][0].quaternion))
        for t in late])
    assert np.sqrt((dp ** 2).mean()) < 0.3  # [m] from 2 s on (the alignment error is 0.5 m)
    assert np.degrees(np.abs(att).max()) < 1.0
    cov = np.array(nav[late[-1]][1].pose.covariance).reshape(6, 6)
    assert 0.0 < cov[0, 0] < 0.3 ** 2 and 0.0 < cov[5, 5] < np.radians(1.0) ** 2


def test_the_downlink_carries_the_rate_commands_as_sent_delayed_as_configured(fig7_chain):
    topics = (*RATES, '/follower/primary/nav/odom', '/follower/secondary/nav/odom',
              '/follower/downlink/status', '/follower/odom')
    raw = {topic: {} for topic in topics}
    for topic, _, _, _, data in open_bag(str(fig7_chain)).raw_messages(topics):
        data = bytes(data)
        raw[topic][stamp_ns_from_cdr(data)] = data
    sent_rates, got_rates = raw[RATES[0]], raw[RATES[1]]
    assert len(sent_rates) == 1001 and len(got_rates) == 501  # autopilot 100 Hz, link 50 Hz
    status = {}
    for _, _, msg in read_messages(str(fig7_chain), ['/follower/downlink/status']):
        status[stamp_to_ns(msg.header.stamp)] = dict(zip(msg.name, msg.position))
    delays, gaps = [], 0
    for t, data in got_rates.items():
        age = status[t]['age']
        nav = raw['/follower/secondary/nav/odom'][t]
        if not np.isfinite(age):  # nothing delivered: a gap on both channels of the frame
            assert is_link_gap(data) and is_link_gap(nav)
            gaps += 1
            continue
        ticks = round(age * 1e9 / LINK_TICK_NS)
        delays.append(ticks)
        source = t - ticks * LINK_TICK_NS
        # the payload sent at the offer tick (all but the stamp: the delivery tick's)
        assert data[12:] == sent_rates[source][12:] and stamp_ns_from_cdr(data) == t
        assert nav[12:] == raw['/follower/primary/nav/odom'][source][12:]
        assert status[t]['source_time'] * 1e9 == pytest.approx(source, abs=1)
    # preset default: latency 1 tick, jitter 0-1 tick; a tick without delivery (the first,
    # a lost frame, one overtaken by the next) is a gap
    last = status[max(status)]
    assert set(delays) == {1, 2} and len(delays) == last['delivered'] == 501 - gaps
    # exactly the link the configuration describes: its core with the run's seed and preset
    values = json.loads(read_metadata(str(fig7_chain))['config']['downlink'])
    link = Datalink(preset_params(values['preset']), values['seed'])
    expected = [link.step(k, k * LINK_TICK_NS, k) for k in range(501)]
    assert [None if e is None else k - e[1] for k, e in enumerate(expected)] == [
        None if not np.isfinite(status[t]['age']) else round(status[t]['age'] * 50)
        for t in sorted(status)]
    # what it carries: the commanded body rates, which the vehicle follows
    commanded, flown = [], []
    for _, _, msg in read_messages(str(fig7_chain), [RATES[0], '/follower/odom']):
        t = stamp_to_ns(msg.header.stamp)
        if t >= 2_000_000_000 and t % LINK_TICK_NS == 0:
            if hasattr(msg, 'vector'):
                commanded.append(rate_command_from_vector3(msg))
            else:
                flown.append(state_from_odometry(msg).rates_frd)
    commanded, flown = np.array(commanded), np.array(flown)
    assert commanded.shape == flown.shape
    assert np.abs(commanded).max() > 0.02  # [rad/s] it manoeuvres: not zeros
    assert np.sqrt(((commanded - flown) ** 2).mean()) < 0.5 * np.sqrt((flown ** 2).mean())


def _layout_bag(layout):
    """Declare 4 s with the sensors and the filter in ``layout`` (degraded sensors, seed 3)."""
    return flight(f'ekf_{layout.replace("-", "_")}', lambda tmp: [
        'run', '--plant', 'helicopter', '--navigation', 'ekf', '--sensors', 'degraded',
        '--duration', '4', '--seed', '3', '--processes', layout, '--out', tmp / 'run',
        '--no-plot'])


EKF_PER_NODE, EKF_ONE = _layout_bag('per-node'), _layout_bag('one')


def _payloads(flown):
    return payloads(str(flown()[0] / 'run'), {'/sim/status'})


@pytest.fixture(scope='module')
def ekf_per_node():
    """Fly the EKF graph a process per node; return its payloads."""
    return _payloads(EKF_PER_NODE)


@pytest.fixture(scope='module')
def ekf_one():
    """Fly the EKF graph composed; return its payloads."""
    return _payloads(EKF_ONE)


def test_the_ekf_graph_records_the_same_bag_per_node_and_composed(ekf_per_node, ekf_one):
    """Lockstep with the sensors and the filter: every payload equal in both layouts."""
    assert len(ekf_one['/follower/gps/pose']) == 20  # 5 Hz
    assert compare(ekf_per_node, ekf_one) == []
