"""
The in-process loop (aff_bringup.loop.fly_formation): the paper scenario on the point mass.

The thresholds are docs/paper-notes.md §6.3 (feet, as in the paper). Each mode runs once per
module.
"""

import math

import numpy as np
import pytest

from aff_autopilot.point_mass_tracker import PointMassTracker, TrackerParams
from aff_common.frames import wrap_angle
from aff_common.units import FT
from aff_guidance.params import GuidanceParams
from aff_sensors.los_sensor import LOS_PRESETS, LosSensorParams
from aff_bringup.loop import fly_formation

STRAIGHT_LEGS = ((20.0, 40.0), (49.0, 69.0), (78.0, 98.0), (107.0, 127.0))   # 30 ft/s, no turn
TURNS = ((40.0, 49.0), (69.0, 78.0), (98.0, 107.0))


@pytest.fixture(scope='module')
def runs():
    return {mode: fly_formation('point_mass', guidance=GuidanceParams(mode=mode))
            for mode in ('adaptive', 'proportional', 'acceleration')}


def _range_error_ft(res):
    return (res.guidance['R'] - res.range_cmd) / FT


def _window(t, a, b):
    return (t >= a) & (t < b)


def test_leader_is_at_30_fts_on_the_straight_legs(runs):
    res = runs['adaptive']
    for a, b in STRAIGHT_LEGS:
        w = _window(res.t_guidance, a, b)
        np.testing.assert_allclose(res.leader_speed[w] / FT, 30.0, atol=1e-9)


def test_proportional_offset_is_about_v_l_over_alpha(runs):
    """Fig. 9: without the NN, R settles about V_L / alpha = 120 ft beyond R_com."""
    res = runs['proportional']
    err = _range_error_ft(res)
    legs = np.zeros(res.t_guidance.size, bool)
    for a, b in STRAIGHT_LEGS:
        legs |= _window(res.t_guidance, a, b)
    assert 100.0 <= err[legs].mean() <= 140.0
    assert np.all(res.V_ad == 0.0)


def test_adaptive_tracks_the_commanded_range(runs):
    """Fig. 10: max |R - R_com| <= 20 ft and RMS <= 6 ft for t > 30 s; <= 5 ft at rest."""
    res = runs['adaptive']
    t, err = res.t_guidance, _range_error_ft(res)
    late = t > 30.0
    assert np.abs(err[late]).max() <= 20.0
    assert np.sqrt(np.mean(err[late] ** 2)) <= 6.0
    assert np.abs(err[t > 180.0]).max() <= 5.0


def test_adaptive_nn_cancels_the_leader_los_velocity(runs):
    """Fig. 11: RMS(V_ad - V_L cos(psi_L - lambda_A)) <= 3 ft/s over 40-140 s."""
    res = runs['adaptive']
    w = _window(res.t_guidance, 40.0, 140.0)
    miss = (res.V_ad - res.true_los_velocity)[w] / FT
    assert np.sqrt(np.mean(miss ** 2)) <= 3.0
    assert np.abs(res.true_los_velocity[w]).max() / FT > 25.0     # the target is not trivial


def test_adaptive_hedged_error_is_small(runs):
    """PCH done right: RMS(R - R_c) <= 2 ft for t > 30 s (Eq. 9 with V_ad ~ Delta)."""
    res = runs['adaptive']
    late = res.t_guidance > 30.0
    assert np.sqrt(np.mean(((res.guidance['R'] - res.guidance['R_c'])[late] / FT) ** 2)) <= 2.0


def test_adaptive_weights_bounded_and_settled(runs):
    res = runs['adaptive']
    s, t = res.guidance, res.t_guidance
    assert np.all(np.isfinite(s['W_norm'])) and s['W_norm'].max() < 20.0
    assert s['V_norm'].max() < 20.0
    # Leader at rest: the target is 0 and sigma-modification leaks the weights towards 0.
    rest = t > 190.0
    assert s['W_norm'][rest].max() < 0.01 * s['W_norm'].max()
    assert np.abs(np.diff(s['W_norm'][rest])).max() < 1e-4


def test_heading_follows_the_los_outside_turn_starts(runs):
    """
    docs/paper-notes.md §6.3 item 5: |wrap(psi - lambda_A)| <= 10 deg outside turn starts.

    Within 5 s of a turn start the heading may lag the LOS by more.

    """
    res = runs['adaptive']
    tg = res.t_guidance
    psi = res.at_guidance_ticks(res.follower_euler)[:, 2]
    ok = np.ones(tg.size, bool)
    for a, _ in TURNS:
        ok &= ~_window(tg, a, a + 5.0)
    ok &= tg > 5.0
    off = np.degrees(np.abs(wrap_angle(psi - res.guidance['lambda'])))
    assert off[ok].max() <= 10.0


def test_acceleration_mode_is_bounded_and_reports_turn_peaks(runs, capsys):
    """Fig. 12 comparison (a report, not a ranking; docs/paper-notes.md §6.4)."""
    acc, ada = runs['acceleration'], runs['adaptive']
    t = acc.t_guidance
    err_acc, err_ada = _range_error_ft(acc), _range_error_ft(ada)
    assert np.all(np.isfinite(err_acc))
    assert np.abs(err_acc[t > 30.0]).max() <= 30.0
    assert np.abs(err_acc[t > 180.0]).max() <= 5.0
    peaks = []
    for a, _ in TURNS:
        w = _window(t, a, a + 15.0)
        peaks.append((np.abs(err_acc[w]).max(), np.abs(err_ada[w]).max()))
    with capsys.disabled():
        print('\nturn-window (start + 15 s) peak |R - R_com| [ft], acceleration vs adaptive: '
              + ', '.join(f'{p:.2f} vs {q:.2f}' for p, q in peaks))
    assert all(p < 30.0 for p, _ in peaks)


def _assert_flies_guidance_tick(res, tracker, k, j):
    """Assert that the autopilot at exchange tick k flew guidance's command of tick j."""
    # The command flown is guidance's of t_j as it crossed the wire (the heading as a
    # quaternion: wrapped, to rounding).
    np.testing.assert_array_equal(res.position_cmd[k, :2], res.guidance_position_cmd[j])
    np.testing.assert_array_equal(res.velocity_cmd[k, :2], res.guidance_velocity_cmd[j])
    assert wrap_angle(res.heading_cmd[k] - res.guidance_heading_cmd[j]) == pytest.approx(
        0.0, abs=1e-12)
    v, h = tracker.step(res.position_cmd[k, :2], res.velocity_cmd[k, :2], res.heading_cmd[k],
                        res.follower_position[k], res.follower_velocity[k],
                        res.follower_euler[k, 2])
    np.testing.assert_array_equal(res.actuators[k, :2], v)
    assert res.actuators[k, 2] == h


def test_schedule_one_sample_command_delay(runs):
    """Autopilot at t_k uses the command stamped strictly before t_k; k = 0 holds position."""
    res = runs['adaptive']
    tracker = PointMassTracker(TrackerParams())
    p0, heading = res.follower_position[0], res.follower_euler[:, 2]
    v, h = tracker.step(p0, np.zeros(2), heading[0], p0, res.follower_velocity[0], heading[0])
    np.testing.assert_array_equal(res.actuators[0, :2], v)
    assert res.actuators[0, 2] == heading[0]
    for k in (1, 2, 3, 4, 777, 778, 19999):
        j = (k - 1) // 2                         # latest guidance tick t_j < t_k
        assert res.t_guidance[j] < res.t[k] <= res.t_guidance[j] + 0.02 + 1e-12
        _assert_flies_guidance_tick(res, tracker, k, j)


def test_ticks_are_integer_multiples(runs):
    res = runs['adaptive']
    assert res.t.size == 20001 and res.t_guidance.size == 10001  # 0 to 200 s inclusive
    assert res.t[12345] == 12345 / 100
    np.testing.assert_array_equal(res.t_guidance, res.t[::2])


def test_signals_present(runs):
    need = {'R', 'R_c', 'R_com', 'e', 'V_ad', 'V_h', 'V_com', 'V_com_sat', 'cos_term',
            'W_norm', 'V_norm', 'remark1'}
    for res in runs.values():
        assert need <= set(res.guidance)


def test_noisy_sensor_run_is_deterministic_and_seed_dependent():
    los = LosSensorParams.from_config(LOS_PRESETS['noisy'])
    a = fly_formation(duration=20.0, los=los)
    b = fly_formation(duration=20.0, los=los)
    c = fly_formation(duration=20.0, los=los, los_seed=99)
    np.testing.assert_array_equal(a.follower_position, b.follower_position)
    np.testing.assert_array_equal(a.V_ad, b.V_ad)
    assert np.abs(a.follower_position - c.follower_position).max() > 1e-6


def test_adaptive_with_dropouts_still_meets_tracking():
    res = fly_formation(los=LosSensorParams.from_config({'dropout_probability': 0.2}))
    held = res.guidance['hold'] == 1.0
    assert 0.15 < held.mean() < 0.25
    t = res.t_guidance
    err = (res.range - res.range_cmd) / FT
    assert np.abs(err[t > 30.0]).max() <= 20.0
    assert math.isfinite(res.guidance['W_norm'].max())


def test_schedule_follows_the_graph_table_at_other_rates():
    """Guidance at 20 Hz: the autopilot flies the newest command strictly before its tick."""
    res = fly_formation(duration=4.0, rates={'guidance': 20.0})
    np.testing.assert_array_equal(res.t_guidance, res.t[::5])
    tracker = PointMassTracker(TrackerParams())
    for k in (1, 5, 6, 10, 399):
        j = (k - 1) // 5
        _assert_flies_guidance_tick(res, tracker, k, j)


def test_guidance_reads_the_latest_los_sample():
    """LOS sensor at 25 Hz, guidance at 50 Hz: every other guidance tick reuses the sample."""
    res = fly_formation(duration=20.0, rates={'los_sensor': 25.0})
    np.testing.assert_array_equal(res.los_range[1::2], res.los_range[:-1:2])
    moving = res.t_guidance[1::2] > 10.0
    assert np.all(res.range[1::2][moving] != res.range[:-1:2][moving])


def test_rates_that_do_not_fit_the_schedule_are_refused():
    # The datalink ticks at the guidance rate and takes navigation's 100 Hz samples.
    with pytest.raises(ValueError, match='downlink.rate_hz = 30 Hz: it needs '
                       '/follower/primary/nav/odom from navigation'):
        fly_formation(duration=1.0, rates={'guidance': 30.0})
    with pytest.raises(ValueError, match='guidance.rate_hz = 30 Hz'):
        fly_formation(duration=1.0, rates={'guidance': 30.0, 'downlink': 50.0})
