"""
The paper's full loop on the 6-DOF helicopter: guidance -> JK adaptive autopilot -> plant.

One ``aff-sitl demo --plant helicopter`` run (the three guidance modes, 200 s each,
lockstep, recorded) per session; every number is read back from the bags. Acceptance:
the helicopter-autopilot issue (paper Figs. 9-12 with the helicopter follower).
"""

import json
import os

import pytest
import yaml

from conftest import demo_results, DEMO_MODES as MODES, flight, processes_of

# The module fixture runs four 200 s scenarios.
pytestmark = [pytest.mark.graph, pytest.mark.timeout(3600)]


HELI = flight('heli', lambda tmp: ['demo', '--plant', 'helicopter', '--processes', 'one',
                                    '--out', tmp], timeout=3000)


@pytest.fixture(scope='module')
def heli():
    """
    Run the helicopter demo once; return (out dir, completed process, summaries).

    Composed (``--processes one``): the lockstep bags are those of the per-node graph
    (tests/test_composed.py, both plants, the EKF graph too) and four composed graphs share
    two cores in half the CPU.
    """
    return demo_results(*HELI())


def test_proportional_offset_with_the_helicopter(heli):
    """Fig. 9 on the helicopter: the no-NN law settles about V_L/alpha = 120 ft long."""
    assert 100.0 <= heli[2]['proportional']['legs_mean_range_offset_ft'] <= 140.0


def test_adaptive_tracking_with_the_helicopter(heli):
    """Fig. 10: max |R - R_com| <= 20 ft, RMS <= 6 ft after 30 s; <= 5 ft at rest."""
    s = heli[2]['adaptive']
    assert s['settled_range_error']['ft']['max_abs'] <= 20.0
    assert s['settled_range_error']['ft']['rms'] <= 6.0
    assert s['final_window_max_abs_range_error_ft'] <= 5.0


def test_attitudes_and_heading_stay_within_the_paper_axes(heli):
    """|bank| <= 15 deg, |pitch| <= 20 deg after 15 s; heading within 10 deg of lambda_A."""
    s = heli[2]['adaptive']
    assert s['max_abs_roll_deg_after_15s'] <= 15.0
    assert s['max_abs_pitch_deg_after_15s'] <= 20.0
    assert s['max_heading_error_deg_outside_turn_entries'] <= 10.0


def test_nn_follows_the_leader_los_velocity_with_the_helicopter(heli):
    """Fig. 11: V_ad within 3 ft/s RMS of V_L cos(psi_L - lambda_A) over 40-140 s."""
    assert heli[2]['adaptive']['nn_vs_leader_los_velocity_rms_ftps'] <= 3.0


def test_adaptive_flight_quality_with_the_helicopter(heli):
    """
    Issue 13: the adaptation loop's ringing is damped, the turn exits' overshoot shaped out.

    Bank and pitch minus their 4 s moving average (in-process: 0.37 / 0.47 deg while the leader
    moves with the speed pre-filter, 0.54 / 0.79 with the rate lead alone, 1.99 / 3.06 before
    it; docs/flight-quality.md §3-§4); tracking and Fig. 11 within the issue's limits.
    """
    s = heli[2]['adaptive']
    osc = s['attitude_oscillation']
    assert osc['moving']['roll_std_deg'] <= 0.5 and osc['moving']['pitch_std_deg'] <= 0.5, osc
    assert osc['rest']['roll_std_deg'] <= 0.5 and osc['rest']['pitch_std_deg'] <= 0.5, osc
    assert s['settled_range_error']['ft']['max_abs'] <= 2.0
    assert s['settled_range_error']['ft']['rms'] <= 0.6
    assert s['nn_vs_leader_los_velocity_rms_ftps'] <= 0.5
    # Proportional guidance is the smooth reference (0.13 / 0.17 deg).
    prop = heli[2]['proportional']['attitude_oscillation']['moving']
    assert prop['roll_std_deg'] <= 0.3 and prop['pitch_std_deg'] <= 0.3, prop


def test_acceleration_mode_is_reported_with_its_turn_errors(heli):
    """Fig. 12: the baseline runs bounded and its per-turn peaks sit beside adaptive's."""
    accel = heli[2]['acceleration']
    assert accel['settled_range_error']['ft']['max_abs'] < 60.0
    assert len(accel['turn_peak_errors']) == 3
    assert 'turn 3 peak |R-R_com|' in heli[1].stdout


def test_acceleration_mode_has_no_limit_cycle(heli):
    """
    Issue 13: the acceleration law's 0.4 Hz pitch cycle and its bank cycle are gone.

    In-process: 0.45 / 1.15 deg while the leader moves (11.43 / 7.81 before), 0.00 at rest
    (13.8 deg pitch before); docs/flight-quality.md §5.
    """
    osc = heli[2]['acceleration']['attitude_oscillation']
    assert osc['moving']['roll_std_deg'] <= 2.0 and osc['moving']['pitch_std_deg'] <= 2.0, osc
    assert osc['rest']['roll_std_deg'] <= 0.5 and osc['rest']['pitch_std_deg'] <= 0.5, osc


def test_the_fig7_chain_keeps_the_paper_tracking(heli):
    """
    Issue 10: emulated sensors, the EKF and a healthy datalink, read back from the bag.

    Adaptive guidance keeps max |R - R_com| <= 6 ft and RMS <= 2 ft after 30 s; the summary
    reports the navigation error, what each link direction lost and delayed, and the LOS
    sensor's availability (the ideal sensor: every tick).
    """
    s = heli[2]['fig7_chain']
    assert s['settled_range_error']['ft']['max_abs'] <= 6.0
    assert s['settled_range_error']['ft']['rms'] <= 2.0
    nav = s['navigation_error']
    assert nav['samples'] == 20001
    assert 0.0 < nav['position_m']['rms'] < 0.5 and 0.0 < nav['attitude_deg']['rms'] < 1.0, nav
    for direction in ('downlink', 'uplink'):
        link = s['datalink'][direction]
        assert link['configured']['preset'] == 'default'
        assert link['loss_measured'] <= 0.01 and link['latency_max_s'] <= 0.05, link
    assert s['los_availability']['fraction'] == 1.0


def test_the_demo_draws_each_run_and_the_runs_overlaid(heli):
    """The main job's figures: every run's own, and the modes overlaid (PNG and SVG)."""
    out, done, summaries = heli
    assert f'figures (PNG, SVG): {out}/figures' in done.stdout
    for name in ('fig08_trajectory', 'fig11_nn_output', 'compare_panels'):
        for ext in ('png', 'svg'):
            assert os.path.getsize(os.path.join(out, 'figures', f'{name}.{ext}')) > 10_000
    for run in summaries:
        assert os.path.getsize(os.path.join(out, run, 'figures', 'fig08_trajectory.png')) > 10_000


def test_helicopter_runs_exit_cleanly_and_record_the_rotor(heli):
    """Every process exited 0, none is left, and the rotor/autopilot topics were recorded."""
    from aff_recording.bag import message_counts
    assert sorted(heli[2]) == sorted([*MODES, 'fig7_chain'])
    for run, report in heli[2].items():
        assert all(c == 0 for c in report['exit_codes'].values())
        assert processes_of(os.path.join(heli[0], run)) == []
    counts = message_counts(os.path.join(heli[0], 'adaptive'))
    assert counts['/follower/rotor_state'] == counts['/follower/odom'] == 20001
    assert counts['/follower/primary/autopilot/state'] == 20001


NOISY_CONFIG = os.path.join(os.path.dirname(__file__), '..', 'docs', 'examples',
                            'noisy_sensors.yaml')


def fly_noisy(name, *args, without=()):
    """
    Declare a flight of issue 13's noisy configuration (seed 5, composed).

    A noisy LOS sensor with 5 % dropouts, white-noise navigation, and the guidance's LOS
    processing matched to them (docs/examples/noisy_sensors.yaml); ``without`` drops sections
    of that file (the EKF graph has no white-noise navigation node).
    """
    def build(tmp):
        with open(NOISY_CONFIG, encoding='utf-8') as f:
            config = yaml.safe_load(f)
        for node in without:
            del config[node]
        path = tmp / 'noisy.yaml'
        path.write_text(yaml.safe_dump(config))
        return ['run', '--plant', 'helicopter', '--seed', 5, '--config', path,
                '--processes', 'one', '--no-plot', '--out', tmp / 'run', *args]
    return flight(name, build, timeout=1800)


def noisy_summary(flown):
    """Wait for a noisy flight; return its summary."""
    tmp, _ = flown()
    with open(os.path.join(tmp, 'run', 'summary.json'), encoding='utf-8') as f:
        return json.load(f)


NOISY = fly_noisy('noisy')
NOISY_EKF = fly_noisy('noisy_ekf', '--navigation', 'ekf', '--sensors', 'gtmax',
                      without=('navigation',))


@pytest.fixture(scope='module')
def noisy():
    """Fly the noisy configuration with white-noise navigation; return its summary."""
    return noisy_summary(NOISY)


@pytest.fixture(scope='module')
def noisy_ekf():
    """Fly it with the EKF on the gtmax sensors in place of white noise; return the summary."""
    return noisy_summary(NOISY_EKF)


@pytest.mark.parametrize('run', ['noisy', 'noisy_ekf'])
def test_noisy_sensors_keep_the_range_and_the_attitude_within_the_issue_limits(run, request):
    """
    Issue 13 with noise: range and attitude limits met (docs/flight-quality.md §6).

    Before (white-noise navigation): max 9.9 ft, RMS 3.9 ft, 7.5 ft in the last 20 s, pitch
    std 11.7 deg at rest (a +-15 deg cycle), 4.3 / 10.0 deg while the leader moves. With the
    speed pre-filter as a notch at the autopilot's resonance, its ramp lag given back at low
    frequency and the smooth acceleration feed-forward (§6.5; seed 5, graph): 5.94 / 1.48 ft,
    0.35 ft in the last 20 s, 0.70 / 1.44 deg moving, 0.45 / 0.45 deg at rest (EKF: 5.90 /
    1.48 ft, 0.29 ft, 0.47 / 1.44 deg, 0.13 / 0.19 deg); 1.68 / 1.70 deg of pitch moving
    before §6.5. (Seed 5 is the issue's; in-process, seeds 1-3 still give 1.55-1.65 deg.)
    """
    s = request.getfixturevalue(run)
    assert s['settled_range_error']['ft']['max_abs'] <= 6.0
    assert s['settled_range_error']['ft']['rms'] <= 2.0
    assert s['final_window_max_abs_range_error_ft'] <= 2.0
    osc = s['attitude_oscillation']
    assert osc['rest']['roll_std_deg'] <= 1.5 and osc['rest']['pitch_std_deg'] <= 1.5, osc
    assert osc['moving']['roll_std_deg'] <= 1.5 and osc['moving']['pitch_std_deg'] <= 1.5, osc
