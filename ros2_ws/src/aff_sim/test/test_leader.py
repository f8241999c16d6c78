"""Leader scenarios and trajectory: the paper box in numbers, exactness, and config errors."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from aff_common.config import ConfigError
from aff_common.frames import wrap_angle
from aff_common.units import FT
from aff_sim.leader import (
    LeaderTrajectory, SCENARIOS, Scenario, load_scenario, paper_box)

V_LEG = 30.0 * FT
RADIUS = V_LEG / math.radians(10.0)          # turn radius at 10 deg/s [m]
TURNS = [(40.0, 49.0), (69.0, 78.0), (98.0, 107.0)]
BOUNDARIES = [5, 20, 40, 49, 69, 78, 98, 107, 127, 142, 200]


@pytest.fixture
def box():
    return LeaderTrajectory(paper_box())


def test_segments_table_is_the_paper_schedule(box):
    expected = [(0, 5, 'rest'), (5, 20, 'accelerate'), (20, 40, 'straight'), (40, 49, 'turn'),
                (49, 69, 'straight'), (69, 78, 'turn'), (78, 98, 'straight'), (98, 107, 'turn'),
                (107, 127, 'straight'), (127, 142, 'decelerate'), (142, 200, 'rest')]
    assert [(pytest.approx(a), pytest.approx(b), k) for a, b, k in expected] == \
        box.segments_table()
    assert box.duration == pytest.approx(200.0)
    assert SCENARIOS['paper_box']().segments == paper_box().segments


def test_speed_is_30_fts_on_every_leg_and_turn(box):
    for t in np.arange(20.0, 127.0, 0.37):
        assert box.state(t).speed == pytest.approx(V_LEG, rel=1e-12)
    # Accelerating at 2 ft/s^2 from t = 5 s.
    assert box.state(12.5).speed == pytest.approx(2 * FT * 7.5)
    assert box.state(134.5).speed == pytest.approx(V_LEG - 2 * FT * 7.5)


def test_each_turn_is_exactly_90_degrees_to_the_right(box):
    for start, end in TURNS:
        dpsi = wrap_angle(box.state(end).heading - box.state(start).heading)
        assert dpsi == pytest.approx(math.pi / 2, abs=1e-12)
        assert box.state(0.5 * (start + end)).yaw_rate == pytest.approx(math.radians(10.0))
    assert box.state(130.0).heading == pytest.approx(-math.pi / 2)   # heading West at the end


def test_corner_positions_match_the_integrals(box):
    # Accelerate: 1/2 a t^2 = 225 ft; legs 600 ft; a right turn from North moves (+R, +R).
    acc, leg = 0.5 * 2 * FT * 15**2, 600 * FT
    corners = {
        20: (acc, 0), 40: (acc + leg, 0), 49: (acc + leg + RADIUS, RADIUS),
        69: (acc + leg + RADIUS, RADIUS + leg), 78: (acc + leg, 2 * RADIUS + leg),
        98: (acc, 2 * RADIUS + leg), 107: (acc - RADIUS, RADIUS + leg),
        127: (acc - RADIUS, RADIUS), 142: (acc - RADIUS, RADIUS - acc)}
    for t, (north, east) in corners.items():
        np.testing.assert_allclose(box.state(t).position_ned, [north, east, 0.0], atol=1e-9)


def test_path_length_equals_integral_of_speed(box):
    t = np.linspace(0.0, 200.0, 200001)
    p = np.array([box.state(ti).position_ned for ti in t])
    length = np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))
    # 225 + 4 * 600 + 3 * 30 * 9 + 225 ft; chords underestimate arcs by ~1e-9 here.
    assert length == pytest.approx(3660.0 * FT, rel=1e-8)


def test_position_is_continuous_at_segment_boundaries(box):
    for tb in BOUNDARIES:
        before, after = box.state(tb - 1e-9), box.state(tb)
        np.testing.assert_allclose(before.position_ned, after.position_ned, atol=1e-7)
        assert before.speed == pytest.approx(after.speed, abs=1e-8)


def test_velocity_and_accel_are_the_derivatives(box):
    h = 1e-5
    for t in [12.0, 30.0, 44.0, 73.3, 101.0, 135.0]:
        s = box.state(t)
        dp = (box.state(t + h).position_ned - box.state(t - h).position_ned) / (2 * h)
        dv = (box.state(t + h).velocity_ned - box.state(t - h).velocity_ned) / (2 * h)
        np.testing.assert_allclose(s.velocity_ned, dp, atol=1e-6)
        np.testing.assert_allclose(s.accel_ned, dv, atol=1e-5)
    # Centripetal acceleration in a turn: V^2 / R, pointing right of the velocity.
    s = box.state(44.0)
    assert np.linalg.norm(s.accel_ned) == pytest.approx(V_LEG**2 / RADIUS)
    assert np.cross(s.velocity_ned, s.accel_ned)[2] > 0.0   # z Down: clockwise turn


def test_matches_numerical_unicycle_integration():
    traj = LeaderTrajectory(paper_box(), position_ned=(10.0, -5.0, 0.0), heading=0.3)

    def rhs(t, x):
        s = traj.state(t)
        return [s.speed * math.cos(x[2]), s.speed * math.sin(x[2]), s.yaw_rate]

    # Integrate segment by segment so that the integrator never steps over a kink.
    x = np.array([10.0, -5.0, 0.3])
    for start, end, _ in traj.segments_table():
        x = solve_ivp(rhs, (start, end), x, method='DOP853', rtol=1e-12, atol=1e-12).y[:, -1]
        s = traj.state(end)
        np.testing.assert_allclose(s.position_ned[:2], x[:2], atol=1e-7)
        assert wrap_angle(s.heading - x[2]) == pytest.approx(0.0, abs=1e-10)


def test_rests_before_start_and_after_the_end(box):
    final = box.state(142.0).position_ned
    for t in [142.0, 170.0, 200.0, 500.0]:
        s = box.state(t)
        assert s.speed == 0.0 and box.phase(t) == 'rest'
        np.testing.assert_array_equal(s.velocity_ned, 0.0)
        np.testing.assert_allclose(s.position_ned, final, atol=1e-12)
    assert box.phase(-1.0) == 'rest'
    np.testing.assert_array_equal(box.state(-1.0).position_ned, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        box.state(math.nan)


def test_phase_names(box):
    assert [box.phase(t) for t in [1, 6, 25, 45, 130]] == \
        ['rest', 'accelerate', 'straight', 'turn', 'decelerate']


def test_initial_pose_and_down_offset():
    traj = LeaderTrajectory(paper_box(), position_ned=(100.0, 50.0, 2.0), heading=math.pi / 2)
    s = traj.state(20.0)
    np.testing.assert_allclose(s.position_ned, [100.0, 50.0 + 225 * FT, 2.0], atol=1e-9)
    assert s.heading == pytest.approx(math.pi / 2)


def test_from_config_equals_paper_box_and_accepts_deg():
    rows = [{'kind': 'rest', 'duration': 5}, {'kind': 'accelerate', 'duration': 15,
                                               'accel': 2 * FT},
            {'kind': 'straight', 'duration': 20}, {'kind': 'turn', 'duration': 9,
                                                   'rate_deg_s': 10}]
    sc = Scenario.from_config(rows)
    assert sc.segments == paper_box().segments[:4]
    assert sc.segments[3].rate == pytest.approx(math.pi / 18)
    assert Scenario.from_config({'segments': rows}).segments == sc.segments


@pytest.mark.parametrize('rows, words', [
    ([{'kind': 'hover', 'duration': 1}], ["'hover'", 'rest, accelerate, straight, turn']),
    ([{'duration': 1}], ['segments[0]', "'kind'"]),
    ([{'kind': 'straight'}], ["'duration'"]),
    ([{'kind': 'straight', 'duration': 0}], ['duration', '> 0.0']),
    ([{'kind': 'straight', 'duration': -3}], ['duration', '-3']),
    ([{'kind': 'straight', 'duration': 'ten'}], ['duration', 'number']),
    ([{'kind': 'straight', 'duration': 1, 'rate': 1}], ["'rate'", 'unknown']),
    ([{'kind': 'accelerate', 'duration': 1}], ["'accel'"]),
    ([{'kind': 'accelerate', 'duration': 2, 'accel': 1},
      {'kind': 'accelerate', 'duration': 3, 'accel': -1}], ['segments[1]', 'negative']),
    ([{'kind': 'accelerate', 'duration': 2, 'accel': 1},
      {'kind': 'rest', 'duration': 3}], ['segments[1]', 'moving']),
    ([{'kind': 'turn', 'duration': 2}], ['rate_deg_s']),
    ([{'kind': 'turn', 'duration': 2, 'rate': 0.1, 'rate_deg_s': 5}], ['exactly one']),
    ([], ['non-empty']),
    (['straight'], ['segments[0]', 'mapping']),
])
def test_config_errors_name_the_key(rows, words):
    with pytest.raises(ConfigError) as err:
        Scenario.from_config(rows)
    for word in words:
        assert word in str(err.value)


def test_load_scenario_by_name_and_yaml(tmp_path):
    assert load_scenario('paper_box').segments == paper_box().segments
    path = tmp_path / 'short.yaml'
    path.write_text('segments:\n  - {kind: accelerate, duration: 4, accel: 1.5}\n'
                    '  - {kind: turn, duration: 3, rate_deg_s: -20}\n'
                    '  - {kind: accelerate, duration: 4, accel: -1.5}\n')
    traj = LeaderTrajectory(load_scenario(str(path)))
    assert traj.duration == pytest.approx(11.0)
    assert traj.state(5.0).speed == pytest.approx(6.0)
    assert traj.state(7.0).heading == pytest.approx(-math.radians(60.0))


def test_load_scenario_errors(tmp_path):
    missing = tmp_path / 'nope.yaml'
    with pytest.raises(ConfigError, match='nope.yaml'):
        load_scenario(str(missing))
    with pytest.raises(ConfigError, match='paper_box'):
        load_scenario('paper_boks')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('segments:\n  - {kind: straight, duration: 1, speed: 3}\n')
    with pytest.raises(ConfigError, match=r"bad.yaml.*'speed'"):
        load_scenario(str(bad))
    notmap = tmp_path / 'list.yaml'
    notmap.write_text('- {kind: straight, duration: 1}\n')
    with pytest.raises(ConfigError, match='segments'):
        load_scenario(str(notmap))
