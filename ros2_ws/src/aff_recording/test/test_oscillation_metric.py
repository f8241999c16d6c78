"""The attitude-oscillation metric of the summary (issue 13): closed-form cases."""

import math

import numpy as np
import pytest

from aff_recording.summary import attitude_oscillation, detrended


def test_detrended_removes_a_ramp_and_keeps_a_whole_period_sinusoid():
    t = np.arange(0.0, 60.0, 0.02)
    x = 0.3 * t + 2.0 * np.sin(2 * math.pi * 0.5 * t)   # 4 s window = two periods
    d, valid = detrended(t, x)
    assert valid.sum() == t.size - 200                  # half a window (2 s) lost at each end
    assert np.all(np.isnan(d[:100])) and np.all(np.isnan(d[-100:]))
    # 201 samples hold one sample more than two periods: the mean keeps 1/201 of the sinusoid.
    np.testing.assert_allclose(d[valid], 2.0 * np.sin(2 * math.pi * 0.5 * t[valid]) * 200 / 201,
                               atol=1e-9)


def test_attitude_oscillation_windows_std_and_peak():
    t = np.arange(0.0, 200.0, 0.02)
    leader_speed = np.where((t > 5.0) & (t < 142.0), 9.0, 0.0)
    amp_roll, amp_pitch = math.radians(2.0), math.radians(3.0)
    roll = math.radians(10.0) + amp_roll * np.sin(2 * math.pi * 0.5 * t)
    # Pitch oscillates only while the leader moves; a slow 0.05 Hz swing is not oscillation.
    pitch = (np.where(leader_speed > 0, amp_pitch, 0.0) * np.sin(2 * math.pi * 0.5 * t)
             + math.radians(5.0) * np.sin(2 * math.pi * 0.01 * t))
    osc = attitude_oscillation(t, roll, pitch, leader_speed)
    moving, rest = osc['moving'], osc['rest']
    assert moving['roll_std_deg'] == pytest.approx(2.0 / math.sqrt(2.0), rel=1e-2)
    assert moving['roll_peak_deg'] == pytest.approx(2.0, rel=1e-2)
    assert moving['pitch_std_deg'] == pytest.approx(3.0 / math.sqrt(2.0), rel=2e-2)
    assert rest['roll_std_deg'] == pytest.approx(2.0 / math.sqrt(2.0), rel=1e-2)
    assert rest['pitch_std_deg'] < 0.01


def test_attitude_oscillation_without_rest_or_settled_window():
    t = np.arange(0.0, 20.0, 0.02)
    osc = attitude_oscillation(t, np.zeros_like(t), np.zeros_like(t), np.full_like(t, 5.0))
    assert osc == {'moving': None, 'rest': None}
