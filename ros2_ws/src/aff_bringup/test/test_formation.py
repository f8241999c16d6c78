"""
Formations (docs/formations.md): the file, the graph's names, one clock, and the leader topology.

The leader topology's acceptance flies in process (:func:`aff_bringup.engine.fly`, the
graph's own ticks and schedule, read by the summary as a bag; tests/test_engines.py shows
that a formation's bag and the engine's agree byte for byte); the string of three flies as a
graph in tests/test_formation_graph.py.
"""

import dataclasses
import math
import os

import numpy as np
import pytest

from aff_bringup import engine, formation, graph, runconfig
from aff_bringup.loop import fly_formation, fly_followers, LoopFollower
from aff_common.config import ConfigError
from aff_common.frames import wrap_angle
from aff_common.units import FT
from aff_guidance.guidance import GuidanceMeasurement, make_guidance
from aff_guidance.params import GuidanceParams
from aff_recording import formation_summary, summary

LEADER2 = {'topology': 'leader', 'followers': [
    {'initial_north': -52.79, 'initial_east': -30.48, 'bearing_offset_deg': 30.0},
    {'initial_north': -52.79, 'initial_east': 30.48, 'bearing_offset_deg': -30.0}]}


def test_one_follower_is_the_graph_of_today():
    assert graph.formation_nodes(1) == graph.NODES
    assert graph.follower_namespaces(1) == ['/follower']


def test_three_followers_have_their_own_names_and_one_clock():
    nodes = graph.formation_nodes(3, 'string')
    assert [n.vehicle for n in nodes].count('/leader') == 1
    assert len(nodes) == 1 + 3 * 7   # the leader, then plant, two computers, two links
    assert len({n.fqn for n in nodes}) == len(nodes)   # no two nodes share a name
    assert [n.key for n in nodes if n.name == 'guidance'] == [
        f'/follower_{k}/secondary/guidance' for k in (1, 2, 3)]
    clocks = [n.fqn for n in nodes if '/clock' in n.outputs]
    assert clocks == ['/follower_1/plant']
    # String: follower k's LOS sensor measures vehicle k-1; leader topology: the leader.
    sensors = [n for n in nodes if n.name == 'los_sensor']
    assert [next(t for t in n.inputs if t.endswith('/odom') and not t.startswith(n.vehicle))
            for n in sensors] == ['/leader/odom', '/follower_1/odom', '/follower_2/odom']
    assert all('/leader/odom' in n.inputs
               for n in graph.formation_nodes(3, 'leader') if n.name == 'los_sensor')
    # Every topic has one producer, and the handshake counts its readers in the formation.
    outputs = [t for n in nodes for t in n.outputs]
    assert len(outputs) == len(set(outputs))
    plant_1 = next(n for n in nodes if n.fqn == '/follower_1/plant')
    counts = dict(item.split('=') for item in graph.expected_subscribers(plant_1, nodes))
    # /follower_1/odom: its navigation and LOS sensor, follower_2's LOS sensor, the recorder.
    assert counts == {'/clock': '2', '/follower_1/odom': '4', '/follower_1/rotor_state': '1'}
    assert graph.rate_conflicts({n.name: n.default_rate_hz for n in nodes}, nodes) == []


def test_recorded_topics_are_every_followers():
    topics = graph.recorded_topics('point_mass', 'truth', graph.follower_namespaces(2))
    assert '/follower_2/secondary/guidance/state' in topics
    assert '/follower/odom' not in topics
    assert sum(t.endswith('/odom') and t.count('/') == 2 for t in topics) == 3
    assert list(topics).count('/clock') == 1


@pytest.mark.parametrize('content, message', [
    ({'topology': 'ring', 'followers': [{'initial_north': -60.0, 'initial_east': 0.0}]},
     "topology: 'ring' is not allowed; choose one of: string, leader"),
    ({'followers': []}, 'followers: expected a list of 1 to 9 followers'),
    ({'followers': [{'initial_north': -60.0}]}, 'followers[0].initial_east: missing'),
    ({'followers': [{'initial_north': -60.0, 'initial_east': 0.0, 'speed': 3}]}, 'speed'),
    ({'followers': [{'initial_north': -60.0, 'initial_east': 0.0},
                    {'initial_north': -60.5, 'initial_east': 0.0}]},
     '/follower_2 starts within 1 m of /follower_1'),
    ({'followers': [{'initial_north': -60.0, 'initial_east': 0.0,
                     'bearing_offset_deg': 95.0}]}, 'bearing_offset_deg'),
    ({'followers': [{'initial_north': 'far', 'initial_east': 0.0}]}, 'initial_north'),
    ({'followers': [{'initial_north': -60.0, 'initial_east': 0.0, 'tau': 0}]},
     'followers[0].tau: must be > 0'),
])
def test_bad_formation_files_are_refused_with_the_key(content, message):
    with pytest.raises(ConfigError, match=message.replace('[', r'\[').replace(']', r'\]')):
        formation.Formation.from_config(content)


def test_formation_file_is_read_and_validated(tmp_path):
    path = tmp_path / 'f.yaml'
    path.write_text('topology: leader\nfollowers:\n  - {initial_north: -50, initial_east: 5,'
                    ' range_cmd: 40, tau: 6, bearing_offset_deg: 20}\n')
    f = formation.load_formation(str(path))
    assert f.namespaces == ['/follower'] and f.targets == ['/leader']
    config = runconfig.resolve(formation=f)
    assert config.params['plant']['initial_north'] == -50.0
    assert config.params['guidance']['range_cmd'] == 40.0
    assert config.params['guidance']['tau'] == 6.0
    assert config.params['guidance']['bearing_offset'] == pytest.approx(math.radians(20.0))
    with pytest.raises(ConfigError, match='no such file'):
        formation.load_formation(str(tmp_path / 'missing.yaml'))


def test_each_follower_gets_its_start_its_seeds_and_its_guidance():
    f = formation.Formation.from_config(LEADER2)
    config = runconfig.resolve(seed=3, formation=f, overrides={'guidance': {'units': 'ft'}})
    by = {spec.key: values for spec, values in config.placed}
    assert by['/follower_2/plant']['initial_east'] == 30.48
    assert by['/follower_1/plant'].get('publish_clock', True) is True
    assert by['/follower_2/plant']['publish_clock'] is False
    assert by['/follower_1/secondary/los_sensor']['seed'] == 7
    assert by['/follower_2/secondary/los_sensor']['seed'] == 7 + formation.SEED_STRIDE
    assert by['/follower_2/secondary/guidance']['bearing_offset'] == pytest.approx(
        math.radians(-30.0))
    assert '/follower_2/odom=3' in by['/follower_2/plant']['expected_subscribers']
    slower = dict(LEADER2, followers=[LEADER2['followers'][0],
                                      dict(LEADER2['followers'][1], tau=9.0)])
    config = runconfig.resolve(formation=formation.Formation.from_config(slower),
                               overrides={'guidance': {'units': 'ft'}})
    guidance = {spec.key: values.get('tau') for spec, values in config.placed
                if spec.name == 'guidance'}
    assert guidance == {'/follower_1/secondary/guidance': None,  # the guidance's default
                        '/follower_2/secondary/guidance': 9.0}   # [s] in feet units too
    bad = dict(LEADER2, followers=[dict(LEADER2['followers'][0], bearing_offset_deg=80.0)])
    with pytest.raises(ConfigError, match='/follower: guidance.bearing_offset: must be <='):
        runconfig.resolve(formation=formation.Formation.from_config(bad))


def test_bearing_offset_turns_the_heading_command_only():
    """The heading command is lambda_A - beta; the range channel does not see beta."""
    meas = GuidanceMeasurement(40.0, 0.7, np.array([0.0, 0.0]), np.array([8.0, 2.0]), 0.4)
    plain = make_guidance(GuidanceParams())
    offset = make_guidance(GuidanceParams(bearing_offset=0.5))
    for _ in range(3):
        a, b = plain.step(0.0, 0.02, meas), offset.step(0.0, 0.02, meas)
        assert b.heading_cmd == a.heading_cmd - 0.5
        assert b.signals == a.signals
        assert np.array_equal(b.velocity_cmd_ne, a.velocity_cmd_ne)
    with pytest.raises(ConfigError, match='bearing_offset.*velocity law'):
        GuidanceParams(mode='acceleration', bearing_offset=0.1)
    with pytest.raises(ConfigError, match='bearing_offset: must be <= 1.2661'):
        GuidanceParams(bearing_offset=1.3)   # cos(beta) < c_min = 0.3: Remark 1 for ever


def test_a_follower_beside_another_flies_as_alone():
    """No cross-talk: each follower's histories are those it flies on its own, bit for bit."""
    guidance = GuidanceParams(bearing_offset=math.radians(-30.0))
    second = LoopFollower((-52.79, 30.48), 0.0, guidance, los_seed=5, nav_seed=6)
    first = LoopFollower((-52.79, -30.48), 0.0, GuidanceParams(
        bearing_offset=math.radians(30.0)), los_seed=1, nav_seed=2)
    from aff_sensors.los_sensor import LosSensorParams
    noisy = LosSensorParams.from_config({'range_noise_std': 0.5, 'azimuth_noise_std': 0.01})
    both = fly_followers([first, second], 'point_mass', 20.0, topology='leader', los=noisy)
    alone = fly_formation('point_mass', 20.0, guidance=guidance, los=noisy, los_seed=5,
                          nav_seed=6, follower_position_ne=(-52.79, 30.48))
    for name in ('follower_position', 'actuators', 'los_range', 'V_ad', 'range'):
        assert np.array_equal(getattr(both[1], name), getattr(alone, name)), name
        assert not np.array_equal(getattr(both[0], name), getattr(alone, name)), name


@pytest.fixture(scope='module')
def leader_pair():
    """
    Fly the leader topology, two helicopters at +-30 deg, the paper box: 200 s in process.

    Returns the flight (:func:`aff_bringup.engine.fly`) and its summary (the bag's).
    """
    config = runconfig.resolve(plant='helicopter', formation=formation.Formation.from_config(
        LEADER2))
    flight = engine.fly(config)
    return flight, summary.summarize(flight.bag)


def test_leader_topology_holds_range_and_bearing(leader_pair):
    """
    Issue 14: range within 6 ft after 60 s, bearing within 5 deg, on both sides.

    The 5 deg is the bearing off the nose, everywhere after 60 s, the turns included
    (docs/formations.md §4.1: the law's commanded angle, the sensor's view); the formation
    angle is at the offset at every leg's end and swings in the turns.
    """
    _, report = leader_pair
    for ns, offset in (('/follower_1', 30.0), ('/follower_2', -30.0)):
        r = report['followers'][ns]
        assert r['max_abs_range_error_ft_after']['60'] <= 6.0, ns
        b = r['bearing']
        assert b['commanded_deg'] == pytest.approx(offset)
        assert b['off_nose']['max_abs_error_deg_after']['60'] <= 5.0, ns
        # Where they sit: at the offset behind the leader at the end of every leg ...
        ends = b['formation_angle']['leg_ends_deg']
        assert len(ends) == 4
        assert np.max(np.abs(np.array(ends) - offset)) <= 1.0, ns
        # ... but not in the turns, which a follower seeing only the LOS cannot anticipate
        # (measured: 26.8 and 27.7 deg from the offset), nor 5 s into the leg after one
        # (7.2 and 5.9 deg: it returns at the rate of the local analysis, V_L cos(beta) / R).
        assert b['formation_angle']['max_abs_error_deg_after']['60'] > 15.0, ns
        assert b['formation_angle']['max_abs_error_deg_legs_after']['60'] <= 10.0, ns


def test_without_the_heading_rate_feed_forward_the_turns_break_the_bearing():
    """The heading loop's ramp lag: pure deviated pursuit leaves the nose 11 deg off."""
    cfg = runconfig.resolve(plant='helicopter', duration=110.0,
                            formation=formation.Formation.from_config(LEADER2),
                            overrides={'guidance': {'heading_rate_feedforward': False}})
    flight = engine.fly(cfg)
    worst = []
    for ns, offset in zip(cfg.namespaces, (30.0, -30.0)):
        s = summary.load_series(flight.bag, ns, '/leader')
        late = s['t'] > 60.0
        worst.append(np.max(np.abs(np.degrees(wrap_angle(
            s['lambda'] - s['follower_heading'])) - offset)[late]))
    assert worst[0] > 10.0 and worst[1] > 6.0, worst


def test_the_heading_rate_feed_forward_is_the_filtered_los_rate():
    """With beta: the low-passed difference quotient of lambda; without: 0 (Eq. 23)."""
    dt, rate = 0.02, 0.1
    offset = make_guidance(GuidanceParams(bearing_offset=0.5))
    plain = make_guidance(GuidanceParams())
    a = GuidanceParams().los_rate_tau / (GuidanceParams().los_rate_tau + dt)
    for k in range(40):
        meas = GuidanceMeasurement(40.0, 0.7 + rate * dt * k, np.array([0.0, 0.0]),
                                   np.array([8.0, 2.0]), 0.4)
        out, ref = offset.step(k * dt, dt, meas), plain.step(k * dt, dt, meas)
        assert out.heading_rate == pytest.approx(rate * (1.0 - a ** k), rel=1e-9, abs=1e-15)
        assert ref.heading_rate == 0.0
    held = offset.step(40 * dt, dt, dataclasses.replace(meas, range=math.nan))
    assert held.heading_rate == 0.0 and held.heading_cmd == out.heading_cmd


def test_the_heading_rate_travels_on_the_wire():
    """The command's first velocity's angular z (ENU, about Up); 0 keeps today's bytes."""
    rclpy_msg = pytest.importorskip('trajectory_msgs.msg')
    from rclpy.serialization import deserialize_message
    from aff_common.ros import conversions as cv
    write = cv.trajectory_writer()
    command = cv.TrajectoryCommand([1.0, 2.0, -3.0], [4.0, 5.0, 0.0], [0.0, 0.0, 0.0], 0.3,
                                   0.25)
    data = write(7, command)
    msg = deserialize_message(data, rclpy_msg.MultiDOFJointTrajectory)
    assert msg.points[0].velocities[0].angular.z == -0.25
    back = cv.command_from_trajectory_cdr(data)
    assert back.heading_rate == 0.25 and back.heading == pytest.approx(0.3)
    assert cv.command_from_trajectory(msg).heading_rate == 0.25
    still = cv.TrajectoryCommand(command.position_ned, command.velocity_ned,
                                 command.accel_ned, 0.3)
    plain = cv.trajectory_from_command(7, still)
    plain.points[0].velocities[0].angular.z = 0.0   # what the writer sent before the rate
    assert write(7, still) == cv.serialized_as_sent(plain)


def _positions(flight, count):
    """Return (t, {vehicle: (n, 2) positions [m; North, East]}) of a flight's vehicles."""
    return formation_summary.vehicle_positions(
        flight.bag, [graph.LEADER_NS] + graph.follower_namespaces(count))


def test_leader_topology_keeps_the_vehicles_apart(leader_pair):
    flight, report = leader_pair
    t, positions = _positions(flight, 2)
    sep = formation_summary.min_separation(t, positions)
    assert sep == report['min_separation']
    assert sep['min_ft'] > 50.0, sep
    # The two followers sit 2 R sin(30 deg) = R_com = 100 ft apart on the legs.
    gap = np.hypot(*(positions['/follower_1'] - positions['/follower_2']).T) / FT
    assert 95.0 <= np.median(gap[t > 60.0]) <= 105.0


def test_min_separation_is_the_closest_pair_and_when():
    t = np.array([0.0, 1.0, 2.0])
    positions = {'/leader': np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]]),
                 '/follower_1': np.array([[-30.0, 0.0], [-10.0, 0.0], [0.0, 0.0]]),
                 '/follower_2': np.array([[-30.0, 40.0], [-10.0, 4.0], [0.0, 3.0]])}
    sep = formation_summary.min_separation(t, positions)
    assert sep == {'min_m': 3.0, 'min_ft': 3.0 / FT, 't_s': 2.0,
                   'pair': ['/follower_1', '/follower_2']}
    assert formation_summary.min_separation(t, {'/leader': positions['/leader']}) is None


def test_the_point_mass_tracker_turns_the_rate_into_a_heading_lead():
    """psi_com + T r (T = the plant's heading lag, 0.5 s); no rate: the command untouched."""
    from aff_autopilot.point_mass_tracker import PointMassTracker, TrackerParams
    tracker = PointMassTracker(TrackerParams())
    args = ([1.0, 2.0], [3.0, 4.0], -0.0, [1.0, 2.0], [0.0, 0.0], 0.0)
    assert math.copysign(1.0, tracker.step(*args)[1]) == -1.0   # -0.0 passed through
    assert tracker.step(*args, heading_rate=0.2)[1] == 0.5 * 0.2
    with pytest.raises(ValueError, match='heading_rate'):
        tracker.step(*args, heading_rate=math.nan)


@pytest.mark.parametrize('lead, worst_ft', [(0.5, (15.0, 30.0)), (0.0, (100.0, math.inf))])
def test_the_point_masss_outside_follower_needs_the_heading_lead(lead, worst_ft):
    """Without the lead the +30 deg point mass's range oscillation grows from turn to turn."""
    cfg = runconfig.resolve(plant='point_mass', formation=formation.Formation.from_config(
        LEADER2), overrides={'autopilot': {'heading_lead': lead}})
    outside = summary.load_series(engine.fly(cfg).bag, '/follower_1', '/leader')
    late = outside['t'] > 60.0
    worst = np.max(np.abs(outside['R'] - outside['sig_R_com'])[late]) / FT
    assert worst_ft[0] < worst < worst_ft[1], worst   # measured: 22.2 ft / 197.7 ft


JOIN_UP = os.path.join(os.path.dirname(__file__), *(['..'] * 4), 'docs', 'examples',
                       'formation_string3_join.yaml')


def test_a_slower_range_filter_for_each_later_follower_lets_the_string_join_up():
    """200 ft apart (docs/examples/formation_string3_join.yaml), 30 s in process (helicopter)."""
    join = formation.load_formation(JOIN_UP)
    assert [f.tau for f in join.followers] == [None, 6.0, 12.0]
    one_filter = dataclasses.replace(join, followers=tuple(
        dataclasses.replace(f, tau=None) for f in join.followers))
    closest = {}
    for name, flown in (('join', join), ('one filter', one_filter)):
        flight = engine.fly(runconfig.resolve(formation=flown, plant='helicopter',
                                              duration=30.0))
        closest[name] = formation_summary.min_separation(*_positions(flight, 3))
    assert closest['one filter']['pair'] == ['/follower_2', '/follower_3']
    assert closest['one filter']['min_ft'] == pytest.approx(5.5, abs=0.1)  # follower 3 overruns
    assert closest['join']['min_ft'] > 98.0, closest  # nobody closer than the spacing
