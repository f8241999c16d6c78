"""
A string of three helicopters as one graph (issue 14): every number read back from the bag.

One composed (``--processes one``) lockstep run of ``docs/examples/formation_string3.yaml``
on the paper box, ideal sensors, 110 s (the three turns and the leg after them); the
recorder, the summary, the plots, resim and the in-process engine are checked against it.
The leader topology's acceptance flies in process (ros2_ws/src/aff_bringup/test/
test_formation.py); the last test here shows the engine is this graph, bit for bit.
"""

import json
import os
import re

import numpy as np
import pytest

from conftest import aff_sitl, flight

from aff_bringup import engine, formation, graph, runconfig
from aff_common.ros.conversions import stamp_to_ns
from aff_recording import bag, plot, summary

pytestmark = [pytest.mark.graph, pytest.mark.timeout(1800)]

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STRING3 = os.path.join(ROOT, 'docs', 'examples', 'formation_string3.yaml')
DURATION = 110.0
NAMESPACES = ['/follower_1', '/follower_2', '/follower_3']


def formation_run(path, duration, tmp, *extra):
    """Return the arguments that fly a formation file as one composed graph of helicopters."""
    return ['run', '--formation', path, '--plant', 'helicopter', '--duration', duration,
            '--processes', 'one', '--out', tmp / 'run', *extra]


def formation_flown(declared):
    """Wait for a formation flight; return (bag directory, summary, run output)."""
    tmp, done = declared()
    out = tmp / 'run'
    with open(out / 'summary.json', encoding='utf-8') as f:
        return str(out), json.load(f), done.stdout


STRING = flight('string3', lambda tmp: formation_run(STRING3, DURATION, tmp), timeout=1500)


@pytest.fixture(scope='module')
def string3():
    """Fly the string once; return (bag directory, summary, run output)."""
    return formation_flown(STRING)


def test_string_of_three_keeps_its_range_and_its_distance(string3):
    """Issue 14: every follower within 6 ft of R_com after 60 s; separation > 50 ft."""
    _, report, stdout = string3
    f = report['followers']
    assert list(f) == NAMESPACES
    assert [f[ns]['target'] for ns in NAMESPACES] == ['/leader'] + NAMESPACES[:2]
    after60 = [f[ns]['max_abs_range_error_ft_after']['60'] for ns in NAMESPACES]
    assert max(after60) <= 6.0, after60
    # Along the string: the last follower, which sees the others' errors as manoeuvres of
    # its target, has the largest error (measured: 0.9, 1.0, 1.7 ft).
    assert after60[2] >= max(after60[:2]), after60
    for ns in NAMESPACES:
        assert f[ns]['nn_vs_leader_los_velocity_rms_ftps'] <= 3.0, ns
        assert abs(f[ns]['final_range_ft'] - 100.0) <= 3.0, ns
    sep = report['min_separation']
    assert sep['min_ft'] > 50.0, sep
    assert '/follower_3' in stdout and 'minimum separation' in stdout


def test_every_namespace_is_recorded_with_one_clock(string3):
    path, _, _ = string3
    counts = bag.message_counts(path)
    expected = graph.recorded_topics('helicopter', 'truth', NAMESPACES)
    assert set(expected) <= set(counts), sorted(set(expected) - set(counts))
    ticks = round(DURATION * 100) + 1   # the plants' 100 Hz, stamps 0..duration
    for ns in NAMESPACES:
        assert counts[ns + '/odom'] == ticks, ns
        assert counts[ns + '/secondary/guidance/state'] == round(DURATION * 50) + 1, ns
    assert counts['/clock'] == ticks   # one clock source, not three
    opened = bag.open_bag(path)
    record = opened.mcap_metadata()['formation']
    assert json.loads(record['namespaces']) == NAMESPACES
    config = opened.mcap_metadata()['config']
    assert json.loads(config['/follower_2/plant'])['publish_clock'] is False
    frames = {}
    for topic, _, msg in opened.messages([ns + '/odom' for ns in NAMESPACES]):
        frames.setdefault(topic, msg.child_frame_id)
    assert frames == {ns + '/odom': ns[1:] + '/base_link' for ns in NAMESPACES}


def test_each_los_sensor_sees_its_target_and_no_other(string3):
    """No cross-talk: follower k's LOS is vehicle k-1's truth relative to its own."""
    path, _, _ = string3
    opened = bag.open_bag(path)
    odom, los = {}, {}
    topics = [ns + '/odom' for ns in ['/leader'] + NAMESPACES] + [
        ns + '/secondary/los' for ns in NAMESPACES]
    for topic, _, msg in opened.messages(topics):
        t = stamp_to_ns(msg.header.stamp)
        if topic.endswith('/los'):
            los.setdefault(topic, {})[t] = (msg.point.x, msg.point.y, msg.point.z)
        else:
            p = msg.pose.pose.position
            odom.setdefault(topic[:-len('/odom')], {})[t] = (p.x, p.y, p.z)
    for ns, target in zip(NAMESPACES, ['/leader'] + NAMESPACES[:2]):
        stamps = sorted(los[ns + '/secondary/los'])
        seen = np.array([los[ns + '/secondary/los'][t] for t in stamps])
        truth = np.array([np.subtract(odom[target][t], odom[ns][t]) for t in stamps])
        assert np.max(np.abs(seen - truth)) < 1e-9, ns
        others = [v for v in ['/leader'] + NAMESPACES if v not in (ns, target)]
        for other in others:
            wrong = np.array([np.subtract(odom[other][t], odom[ns][t]) for t in stamps])
            assert np.max(np.abs(seen - wrong)) > 10.0, (ns, other)


def test_formation_figures_show_every_vehicle(string3, tmp_path):
    path, _, _ = string3
    assert os.path.isfile(os.path.join(path, 'figures', 'fig08_formation.png'))
    drawn = plot.make_figures([path], str(tmp_path), formats=('png',))
    lines = drawn['figures']['fig08_formation']
    paths = lines['North [ft]']
    assert set(paths) == {'leader'} | {f'{ns[1:]} (tracks {t[1:]})' for ns, t in zip(
        NAMESPACES, ['/leader'] + NAMESPACES[:2])}
    errors = lines['R - R_com [ft]']
    assert set(errors) == {ns[1:] for ns in NAMESPACES}
    t, e = errors['follower_3']
    assert np.max(np.abs(e[t > 60.0])) <= 6.0
    assert {f'fig10_panels_{ns[1:]}' for ns in NAMESPACES} <= set(drawn['figures'])


def test_resim_of_a_followers_nodes_is_bit_identical(string3):
    """Determinism with several followers: the bag's inputs give the bag's outputs."""
    path, _, _ = string3
    done = aff_sitl('resim', path, '--nodes',
                    '/follower_3/secondary/guidance,/follower_2/secondary/los_sensor',
                    timeout=900)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert 'outputs are bit-identical to the recording' in done.stdout
    ticks = round(DURATION * 50) + 1
    assert re.search(rf'/follower_3/secondary/guidance/state +{ticks} +{ticks} +{ticks}\n',
                     done.stdout), done.stdout   # recorded, re-run, identical


def test_the_in_process_engine_is_this_graph(string3):
    """The first 20 s in process (aff_bringup.engine.fly): the same ticks, the bag's bits."""
    path, _, _ = string3
    config = runconfig.resolve(plant='helicopter', duration=20.0,
                               formation=formation.load_formation(STRING3))
    flown = engine.fly(config).bag
    targets = ['/leader'] + NAMESPACES[:2]
    for ns, target in zip(NAMESPACES, targets):
        loop = summary.load_series(flown, ns, target)
        recorded = summary.load_series(path, ns, target)
        n = loop['t'].size
        assert n == 1001 and np.array_equal(loop['t'], recorded['t'][:n]), ns
        for key in ('R', 'sig_V_ad', 'sig_V_com_sat', 'follower_heading'):
            # The engine runs the nodes' own ticks on the same bytes (tests/test_engines.py).
            assert np.array_equal(loop[key], recorded[key][:n]), (ns, key)


def test_the_bag_viewer_finds_each_followers_target_range_and_rotor(string3):
    """aff-sitl view's scene of a formation bag: every follower's target, R_com and model."""
    from aff_recording.view import bag_vehicles
    path, _, _ = string3
    vehicles = bag_vehicles(bag.open_bag(path))
    assert [(v.name, v.target, v.range_cmd, v.rotor) for v in vehicles[1:]] == [
        (ns[1:], t[1:], 100 * 0.3048, True)
        for ns, t in zip(NAMESPACES, ['/leader'] + NAMESPACES[:2])]
