"""
The leader topology as one graph (issue 14): its acceptance read back from the bag, and replay.

One composed (``--processes one``) lockstep run of ``docs/examples/formation_leader2.yaml``
(two helicopters at +-30 deg off the leader, the paper box, ideal sensors and links), 110 s:
the second and third turns come after 60 s. From its bag and summary: range within 6 ft and
the bearing off the nose within 5 deg of the offset everywhere after 60 s, the formation
angle at the offset at the legs' ends, the separation, each follower's chain statistics, the
heading-rate feed-forward on the wire and the in-process engine equal to the bag; then
``aff-sitl replay`` of a window of it gives back every follower's topics, payload for
payload.
"""

import os

import numpy as np
import pytest

from conftest import flight
from test_formation_graph import formation_flown, formation_run
from test_replay_resim import _recorded_payloads, replay_until_received

from aff_bringup import engine, formation, runconfig
from aff_common.ros.conversions import stamp_to_ns
from aff_guidance.params import GuidanceParams
from aff_recording import bag, summary

pytestmark = [pytest.mark.graph, pytest.mark.timeout(1800)]

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LEADER2 = os.path.join(ROOT, 'docs', 'examples', 'formation_leader2.yaml')
DURATION = 110.0
NAMESPACES = ['/follower_1', '/follower_2']
OFFSETS = {'/follower_1': 30.0, '/follower_2': -30.0}


# No figures: test_formation_graph checks the formation figures on the string's run.
LEADER = flight('leader2', lambda tmp: formation_run(LEADER2, DURATION, tmp, '--no-plot'),
                timeout=1500)


@pytest.fixture(scope='module')
def leader2():
    """Fly the leader topology once; return (bag directory, summary, run output)."""
    return formation_flown(LEADER)


def test_leader_topology_holds_range_and_bearing_in_the_bag(leader2):
    """Issue 14: R within 6 ft, the bearing off the nose within 5 deg, after 60 s."""
    _, report, stdout = leader2
    f = report['followers']
    assert list(f) == NAMESPACES
    for ns in NAMESPACES:
        r = f[ns]
        assert r['target'] == '/leader'
        assert r['max_abs_range_error_ft_after']['60'] <= 6.0, ns
        b = r['bearing']
        assert b['commanded_deg'] == pytest.approx(OFFSETS[ns])
        assert b['off_nose']['max_abs_error_deg_after']['60'] <= 5.0, ns
        ends = np.array(b['formation_angle']['leg_ends_deg'])
        assert ends.size == 3 and np.max(np.abs(ends - OFFSETS[ns])) <= 1.0, ns
    assert report['min_separation']['min_ft'] > 50.0
    assert 'off-nose err >60 s all deg' in stdout and 'formation angle' in stdout


def test_each_followers_chain_is_summarised(leader2):
    """Per follower: its two links, its LOS sensor, its navigation (ideal: all delivered)."""
    path, report, stdout = leader2
    counts = bag.message_counts(path)
    for ns in NAMESPACES:
        r = report['followers'][ns]
        for link in ('downlink', 'uplink'):
            s = r['datalink'][link]
            assert s['sent'] == counts[f'{ns}/{link}/status'], (ns, link)
            assert s['dropped'] == 0 and s['delivered'] == s['sent'], (ns, link)
            assert s['configured']['preset'] == 'ideal'
        los = r['los_availability']
        assert los == {'ticks': counts[ns + '/secondary/los'],
                       'with_measurement': counts[ns + '/secondary/los'], 'fraction': 1.0}
        nav = r['navigation_error']   # truth navigation
        assert nav['samples'] == counts[ns + '/odom']
        assert nav['position_m']['max'] < 1e-9 and nav['velocity_mps']['max'] < 1e-9
        assert f'{ns}:' in stdout
    assert stdout.count('uplink (ideal)') == len(NAMESPACES)


def test_the_heading_rate_feed_forward_is_on_the_wire(leader2):
    """The command's angular z is minus the low-passed rate of the state's lambda_A."""
    path, _, _ = leader2
    opened = bag.open_bag(path)
    tau = GuidanceParams().los_rate_tau
    for ns in NAMESPACES:
        sent, lam = {}, {}
        for topic, _, msg in opened.messages([ns + '/secondary/guidance/command',
                                              ns + '/secondary/guidance/state']):
            t = stamp_to_ns(msg.header.stamp)
            if topic.endswith('/command'):
                sent[t] = msg.points[0].velocities[0].angular.z
            else:
                lam[t] = dict(zip(msg.name, msg.position))['lambda']
        stamps = sorted(lam)
        assert len(stamps) == round(DURATION * 50) + 1 and set(stamps) <= set(sent), ns
        dt, rate, expected = 0.02, 0.0, []
        for previous, t in zip([stamps[0]] + stamps[:-1], stamps):
            rate += ((lam[t] - lam[previous]) / dt - rate) * (dt / (tau + dt))
            expected.append(rate)
        got = -np.array([sent[t] for t in stamps])
        assert np.max(np.abs(got - np.array(expected))) < 1e-12, ns
        # In the right turns the LOS turns at about the leader's 10 deg/s.
        assert np.degrees(got.max()) > 8.0, ns


def test_the_in_process_engine_is_this_graph(leader2):
    """The whole run in process (aff_bringup.engine.fly): the same ticks, the bag's bits."""
    path, _, _ = leader2
    config = runconfig.resolve(plant='helicopter', duration=DURATION,
                               formation=formation.load_formation(LEADER2))
    flown = engine.fly(config).bag
    for ns in NAMESPACES:
        loop = summary.load_series(flown, ns, '/leader')
        recorded = summary.load_series(path, ns, '/leader')
        assert np.array_equal(loop['t'], recorded['t']), ns
        for key in ('R', 'sig_V_com_sat', 'follower_heading', 'lambda'):
            assert np.array_equal(loop[key], recorded[key]), (ns, key)


def test_replay_gives_back_every_namespace(leader2):
    """``aff-sitl replay`` of 1.0-2.0 s: every follower's topics, in order, byte for byte."""
    path, _, _ = leader2
    topics = ['/clock', '/leader/odom'] + [ns + suffix for ns in NAMESPACES for suffix in (
        '/odom', '/primary/nav/odom', '/primary/guidance/command', '/secondary/los',
        '/secondary/guidance/state', '/downlink/status')]
    window = {'start': 1.0, 'end': 2.0}
    expected = _recorded_payloads(path, topics, **window)
    received, _, _ = replay_until_received(path, expected, '--rate', 5, '--topics', *topics,
                                           '--start', 1.0, '--end', 2.0)
    for topic in topics:
        assert expected[topic] and received[topic] == expected[topic], topic
    assert len(expected['/follower_2/odom']) == 101   # 100 Hz, both ends included
