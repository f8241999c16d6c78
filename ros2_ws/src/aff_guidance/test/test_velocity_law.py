"""The paper's velocity-command guidance law against closed forms (docs/paper-notes.md §2)."""

import math

import numpy as np
import pytest
import yaml

from aff_common.units import FT
from aff_guidance import velocity_law
from aff_guidance.guidance import GuidanceMeasurement, GuidanceParams, make_guidance

DT = 0.02


def meas(r, lam, speed=0.0, psi=None, pos=(0.0, 0.0), lateral=0.0):
    """Measurement with the own velocity ``speed`` along ``psi`` plus a lateral part."""
    psi = lam if psi is None else psi
    v = speed * np.array([math.cos(psi), math.sin(psi)])
    v += lateral * np.array([-math.sin(psi), math.cos(psi)])
    return GuidanceMeasurement(r, lam, np.array(pos, dtype=float), v, psi)


def ideal_loop(params, n, delta, r0=200 * FT, unit=1.0, tau_v=2.0):
    """
    Follower on the LOS (c = 1) with a first-order speed lag, leader LOS speed ``delta(t)`` [m/s].

    Everything is expressed in units of ``unit`` metres (1 for SI, FT for a law run in feet).
    Returns the list of outputs.

    """
    law = make_guidance(params)
    r, v_f, outs = r0 / unit, 0.0, []
    for k in range(n):
        out = law.step(k * DT, DT, meas(r, 0.0, v_f))
        outs.append(out)
        v_sat = out.signals['V_com_sat']
        r += (-v_f + delta(k * DT) / unit) * DT
        v_f += (v_sat - v_f) * DT / tau_v
    return outs


def test_first_call_initialises_filter_and_position():
    law = make_guidance(GuidanceParams())
    out = law.step(0.0, DT, meas(60.0, 0.3, pos=(5.0, -2.0)))
    np.testing.assert_array_equal(out.position_cmd_ne, [5.0, -2.0])
    assert out.signals['e'] == 0.0
    assert out.heading_cmd == 0.3
    assert out.signals['h'] == pytest.approx((30.48 - 60.0) / 3.0)


@pytest.mark.parametrize('mode', ['adaptive', 'proportional'])
def test_filter_alone_is_the_discrete_exponential(mode):
    """With e = 0 and V_F c = -h the hedge is 0: R_c follows 1/(tau s + 1) (Euler) exactly."""
    prm = GuidanceParams(mode=mode)
    law = make_guidance(prm)
    r0, rcom, a = 200 * FT, prm.range_cmd, 1.0 - DT / prm.tau
    for k in range(500):
        r_c = rcom + (r0 - rcom) * a ** k          # the law's R_c at tick k
        out = law.step(k * DT, DT, meas(r_c, 0.0, speed=-(rcom - r_c) / prm.tau))
        s = out.signals
        assert s['V_h'] == pytest.approx(0.0, abs=1e-12)
        assert s['V_ad'] == pytest.approx(0.0, abs=1e-12)
        assert s['R_c'] == pytest.approx(rcom + (r0 - rcom) * a ** (k + 1), rel=1e-12)
    t_end = 500 * DT
    assert (s['R_c'] - rcom) / (r0 - rcom) == pytest.approx(math.exp(-t_end / prm.tau),
                                                            rel=t_end * DT / prm.tau ** 2)


def test_hedge_makes_error_follow_eq9_exactly():
    """
    Whatever the speed (lag, saturation, Remark 1), e follows Eq. 9 (docs/paper-notes.md §2.6).

    With the rate lead (docs/flight-quality.md) the NN's part of Eq. 9 is V_ad + T dV_ad/dt.

    The range is propagated with the exact Euler form of Eq. 5 from arbitrary follower
    speeds and headings and an arbitrary leader LOS speed.
    """
    rng = np.random.default_rng(7)
    prm = GuidanceParams()
    law = make_guidance(prm)
    r, lam, prev, remark = 60.0, 0.2, None, 0
    for k in range(3000):
        psi = lam + (rng.uniform(-0.5, 0.5) if rng.random() < 0.9 else rng.uniform(-3.1, 3.1))
        v_f = rng.uniform(-8.0, 25.0)                  # beyond v_min/v_max on purpose
        delta = 9.0 * math.sin(0.05 * k) + rng.normal()
        out = law.step(k * DT, DT, meas(r, lam, v_f, psi, lateral=rng.normal()))
        s = out.signals
        remark += s['remark1']
        if prev is not None:
            e0, v_ad0, delta0 = prev
            assert s['e'] == pytest.approx(
                e0 + (delta0 - prm.alpha * e0 - v_ad0) * DT, abs=1e-9)
        prev = (s['e'], s['V_ad'] + prm.nn_rate_lead * s['V_ad_rate'], delta)
        r += (-v_f * math.cos(psi - lam) + delta) * DT
        lam += rng.normal(scale=0.01)
    assert remark > 100          # Remark 1 was exercised


def test_proportional_offset_is_delta_over_alpha():
    """Without the NN, Eq. 9 gives e_ss = V_L cos(.) / alpha = 120 ft (paper Fig. 9)."""
    outs = ideal_loop(GuidanceParams(mode='proportional'), 4000, lambda t: 30 * FT)
    assert outs[-1].signals['e'] / FT == pytest.approx(120.0, rel=1e-6)
    assert outs[-1].signals['R'] - outs[-1].signals['R_com'] == pytest.approx(
        120 * FT, rel=1e-3)


def test_adaptive_nn_learns_leader_los_speed():
    outs = ideal_loop(GuidanceParams(), 6000, lambda t: 30 * FT)
    s = outs[-1].signals
    assert s['V_ad'] / FT == pytest.approx(30.0, abs=0.5)
    assert abs(s['R'] - s['R_com']) / FT < 2.0
    assert max(abs(o.signals['e']) for o in outs[1000:]) / FT < 4.0


def test_literal_eq12_sign_diverges_corrected_sign_converges():
    """Sign trap (docs/paper-notes.md §0.1): with e = R - R_c the printed sign blows up W, e."""
    good = ideal_loop(GuidanceParams(), 1500, lambda t: 30 * FT)
    bad = ideal_loop(GuidanceParams(literal_eq12_sign=True), 1500, lambda t: 30 * FT)
    assert max(o.signals['W_norm'] for o in good) < 10.0
    assert max(abs(o.signals['e']) for o in good[1000:]) / FT < 4.0
    assert bad[-1].signals['W_norm'] > 1e3
    assert abs(bad[-1].signals['e']) / FT > 1e3
    first = next(k for k, o in enumerate(bad) if abs(o.signals['e']) > 100 * FT)
    assert first * DT < 20.0        # within seconds


def test_remark1_holds_speed_for_small_and_negative_cos():
    prm = GuidanceParams(mode='proportional')
    law = make_guidance(prm)
    for k in range(50):
        out = law.step(k * DT, DT, meas(60.0, 0.0, 5.0))
    held = out.signals['V_com_sat']
    assert out.signals['remark1'] == 0.0
    for k, psi in enumerate([math.pi / 2, 1.4, -math.pi / 2, math.pi, 2.0]):
        out = law.step((50 + k) * DT, DT, meas(60.0, 0.0, 5.0, psi))
        assert out.signals['remark1'] == 1.0
        assert out.signals['V_com_sat'] == held
        assert out.signals['V_com'] == held
        np.testing.assert_allclose(out.velocity_cmd_ne, held * np.array([math.cos(psi),
                                                                           math.sin(psi)]))
    out = law.step(60 * DT, DT, meas(60.0, 0.0, 5.0, 0.5))
    assert out.signals['remark1'] == 0.0


def test_rate_limit_and_saturation():
    prm = GuidanceParams(mode='proportional')
    law = make_guidance(prm)
    prev = 0.0
    hit_max = False
    for k in range(600):
        s = law.step(k * DT, DT, meas(300.0, 0.0, 0.0)).signals
        assert abs(s['V_com_sat'] - prev) <= prm.accel_limit * DT * (1 + 1e-12)
        assert prm.v_min <= s['V_com_sat'] <= prm.v_max
        hit_max |= s['V_com_sat'] == prm.v_max
        prev = s['V_com_sat']
    assert hit_max and s['V_com'] > prm.v_max
    for k in range(600, 1500):        # far too close: backs off, down to v_min
        s = law.step(k * DT, DT, meas(1.0, 0.0, 0.0)).signals
        assert prm.v_min <= s['V_com_sat']
    assert s['V_com_sat'] == prm.v_min


def test_position_command_integrates_velocity_and_is_leashed():
    prm = GuidanceParams()
    law = make_guidance(prm)
    outs = [law.step(k * DT, DT, meas(60.0, 0.3, 3.0, 0.3)) for k in range(20)]
    for a, b in zip(outs, outs[1:]):
        np.testing.assert_allclose(b.position_cmd_ne, a.position_cmd_ne + a.velocity_cmd_ne * DT,
                                   rtol=1e-14)
    out = law.step(20 * DT, DT, meas(60.0, 0.3, 3.0, 0.3, pos=(100.0, 0.0)))
    assert np.linalg.norm(out.position_cmd_ne - [100.0, 0.0]) == pytest.approx(prm.position_leash)


def test_velocity_direction_los_variant():
    law = make_guidance(GuidanceParams(velocity_direction='los'))
    out = law.step(0.0, DT, meas(60.0, 0.4, 5.0, psi=0.1))
    v = out.velocity_cmd_ne
    assert math.atan2(v[1], v[0]) == pytest.approx(0.4)


def test_los_angle_is_unwrapped():
    law = make_guidance(GuidanceParams())
    lams = np.linspace(3.0, 3.4, 41)
    cmds = [law.step(k * DT, DT, meas(60.0, float(math.remainder(lam, 2 * math.pi)))).heading_cmd
            for k, lam in enumerate(lams)]
    np.testing.assert_allclose(cmds, lams, atol=1e-12)


def test_dropped_sample_holds_and_freezes():
    law = make_guidance(GuidanceParams())
    for k in range(100):
        out = law.step(k * DT, DT, meas(60.0 - 0.05 * k, 0.2, 4.0, 0.25))
    w, v, r_c = law.nn.W.copy(), law.nn.V.copy(), law.r_c
    held = law.step(100 * DT, DT, meas(math.nan, math.nan, 4.0, 0.3))
    assert held.signals['hold'] == 1.0
    np.testing.assert_allclose(held.position_cmd_ne, out.position_cmd_ne
                               + out.velocity_cmd_ne * DT, rtol=1e-14)
    np.testing.assert_allclose(held.velocity_cmd_ne,
                               out.signals['V_com_sat'] * np.array([math.cos(0.3),
                                                                    math.sin(0.3)]))
    assert held.heading_cmd == out.heading_cmd
    np.testing.assert_array_equal(law.nn.W, w)
    np.testing.assert_array_equal(law.nn.V, v)
    assert law.r_c == r_c
    assert law.step(101 * DT, DT, meas(55.0, 0.2, 4.0, 0.25)).signals['hold'] == 0.0


def test_dropped_first_sample_holds_own_position():
    law = make_guidance(GuidanceParams())
    out = law.step(0.0, DT, meas(math.nan, math.nan, 0.0, 0.7, pos=(1.0, 2.0)))
    np.testing.assert_array_equal(out.position_cmd_ne, [1.0, 2.0])
    np.testing.assert_array_equal(out.velocity_cmd_ne, [0.0, 0.0])
    assert out.heading_cmd == 0.7


def _yaml(text):
    return yaml.safe_load(text)


FEET = _yaml("""
range_cmd: 100.0
v_min: -15.0
v_max: 60.0
accel_limit: 9.0
norm_range: 100.0
norm_speed: 30.0
position_leash: 50.0
gamma_v: 0.5
k_v: 0.1
""")


def _outputs_array(outs, scale=1.0):
    keys = ('R', 'R_c', 'e', 'V_ad', 'V_h', 'V_com', 'V_com_sat')
    return np.array([[o.signals[k] * scale for k in keys] + list(o.position_cmd_ne * scale)
                     + [o.heading_cmd, o.signals['W_norm'] * scale, o.signals['V_norm']]
                     for o in outs])


def _delta(t):
    return 30 * FT * (1 + 0.5 * math.sin(0.1 * t))


def test_feet_yaml_and_si_yaml_give_identical_trajectories():
    scale = {'gamma_v': FT ** -2, 'k_v': FT ** 2}
    si = {k: v * scale.get(k, FT) for k, v in FEET.items()}
    a = _outputs_array(ideal_loop(GuidanceParams.from_config(FEET, units='ft'), 3000, _delta))
    b = _outputs_array(ideal_loop(GuidanceParams.from_config(si, units='si'), 3000, _delta))
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())


def test_law_run_in_feet_equals_law_run_in_si():
    """docs/paper-notes.md §2.9: with Gamma_V scaled by 1/length^2 the law is unit-invariant."""
    feet_law = GuidanceParams.from_config(FEET, units='si')     # the paper's numbers, in feet
    si_law = GuidanceParams.from_config(FEET, units='ft')
    a = _outputs_array(ideal_loop(feet_law, 3000, _delta, unit=FT), scale=FT)
    b = _outputs_array(ideal_loop(si_law, 3000, _delta))
    assert np.abs(b[:, 5]).max() > 1.0                          # the NN is working
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max())


@pytest.mark.parametrize('key', ['gamma_v', 'k_v'])
def test_unscaled_gamma_v_or_k_v_changes_the_result(key):
    """Control for the test above: keeping the paper's Gamma_V or k_V unscaled in SI differs."""
    unscaled = {'gamma_v': 0.5 * FT ** 2, 'k_v': 0.1 / FT ** 2}[key]   # from_config undoes FT
    wrong = GuidanceParams.from_config({**FEET, key: unscaled}, units='ft')
    a = _outputs_array(ideal_loop(wrong, 3000, _delta))
    b = _outputs_array(ideal_loop(GuidanceParams.from_config(FEET, units='ft'), 3000, _delta))
    assert np.abs(a[:, -1] - b[:, -1]).max() > 0.1


def test_hedged_derivative_in_eq8_rings_at_period_two():
    """The PCH trap (docs/paper-notes.md §0.2): feeding h - V_h into Eq. 8 makes V_h alternate."""
    good = ideal_loop(GuidanceParams(), 250, lambda t: 30 * FT)
    bad = ideal_loop(GuidanceParams(literal_hedged_derivative=True), 250, lambda t: 30 * FT)

    def ringing(outs):     # RMS period-2 component of V_h over the first 5 s [ft/s]
        v_h = np.array([o.signals['V_h'] for o in outs]) / FT
        return np.sqrt(np.mean(((v_h[2:] - 2 * v_h[1:-1] + v_h[:-2]) / 4) ** 2))

    assert ringing(good) < 0.05
    assert ringing(bad) > 5.0


def _ringing(lead):
    """Ideal loop, Delta ramps down 9 -> 8 m/s over 40-50 s: swing of V_ad - Delta over 55-70 s."""
    def delta(t):
        return 9.0 - min(max(t - 40.0, 0.0), 10.0) * 0.1

    outs = ideal_loop(GuidanceParams(nn_rate_lead=lead), 4000, delta)
    t = np.arange(4000) * DT
    err = np.array([o.signals['V_ad'] for o in outs]) - np.array([delta(x) for x in t])
    return np.ptp(err[(t > 55.0) & (t < 70.0)]), outs


def test_rate_lead_damps_the_adaptation_loop():
    """
    The e <-> V_ad loop rings at sqrt(K) after a kink in Delta; the rate lead damps it.

    docs/flight-quality.md §2.1, §3: with the paper's Eq. 8 (lead 0) the ringing after the ramp's
    end decays at about alpha/2; with T = 0.5 s the damping ratio is above 0.5.
    """
    paper, outs0 = _ringing(0.0)
    lead, outs = _ringing(0.5)
    assert paper > 0.1                    # [m/s] the paper's law rings
    assert lead < 0.05 * paper
    # Steady state: the lead vanishes and V_ad settles where the paper's law still rings about.
    assert outs[-1].signals['V_ad_rate'] == pytest.approx(0.0, abs=1e-3)
    paper_mean = np.mean([o.signals['V_ad'] for o in outs0[-500:]])
    assert outs[-1].signals['V_ad'] == pytest.approx(paper_mean, abs=0.02)
    assert outs0[-1].signals['V_ad_rate'] == 0.0   # lead 0: not even computed


def test_acceleration_feedforward_is_off_unless_asked():
    """Paper Eq. 23 sends P_com, V_com, psi_com; accel_feedforward adds the speed's rate."""
    outs, first = {}, None
    for ff in (False, True):
        law = make_guidance(GuidanceParams(mode='proportional', accel_feedforward=ff))
        first = law.step(0.0, 0.02, meas(40.0, 0.0)).signals['V_com_sat']
        outs[ff] = law.step(0.02, 0.02, meas(40.0, 0.0))
    np.testing.assert_array_equal(outs[False].accel_cmd_ne, [0.0, 0.0])
    np.testing.assert_array_equal(outs[False].velocity_cmd_ne, outs[True].velocity_cmd_ne)
    rate = (outs[True].signals['V_com_sat'] - first) / 0.02
    assert rate > 0.0
    np.testing.assert_allclose(outs[True].accel_cmd_ne, [rate, 0.0], rtol=1e-12)


@pytest.mark.parametrize('lead', [0.0, 0.5])
def test_command_filter_sends_a_consistent_smooth_trajectory(lead):
    """
    command_filter_wn: the sent velocity is the critically damped filter of V_com_sat.

    Its feed-forward is the filter's derivative (a_com integrates to V_com, V_com to P_com,
    tick by tick, also with the lead ``command_filter_lead``), without the lead the step
    response does not overshoot, and the hedge (Eq. 14) still uses the unfiltered desired
    pseudo-control, so the error follows Eq. 9 as without the filter.
    """
    wn, n = 2.0, 400
    law = make_guidance(GuidanceParams(mode='proportional', command_filter_wn=wn,
                                       command_filter_lead=lead))
    ref = make_guidance(GuidanceParams(mode='proportional'))
    outs, refs = [], []
    for k in range(n):      # the leader 10 m beyond R_com, the follower at rest on the LOS
        outs.append(law.step(k * DT, DT, meas(40.48, 0.0)))
        refs.append(ref.step(k * DT, DT, meas(40.48, 0.0)))
    v = np.array([o.velocity_cmd_ne for o in outs])
    a = np.array([o.accel_cmd_ne for o in outs])
    p = np.array([o.position_cmd_ne for o in outs])
    np.testing.assert_allclose(v[1:], v[:-1] + a[:-1] * DT, rtol=0, atol=1e-12)
    free = p[1:, 0] < GuidanceParams().position_leash      # (the follower stays put)
    np.testing.assert_allclose(p[1:][free], (p[:-1] + v[:-1] * DT)[free], rtol=0, atol=1e-12)
    assert free.sum() > 250
    assert v[0, 0] == 0.0                               # starts at the measured speed
    v_raw = np.array([o.signals['V_com_sat'] for o in refs])
    if lead == 0.0:
        assert a[0, 0] == 0.0
        assert np.all(v[:, 0] <= np.maximum.accumulate(v_raw) + 1e-12)   # no overshoot
        assert v_raw[50] - v[50, 0] > 0.5                # and a lag: 1 s after the start
    else:    # the lead adds the filter's rate times the lead time to the lead-free command
        base = make_guidance(GuidanceParams(mode='proportional', command_filter_wn=wn))
        b = [base.step(k * DT, DT, meas(40.48, 0.0)) for k in range(n)]
        v0 = np.array([o.velocity_cmd_ne for o in b])
        a0 = np.array([o.accel_cmd_ne for o in b])
        np.testing.assert_allclose(v, v0 + lead * a0, rtol=0, atol=1e-12)
        assert np.max(v[:, 0] - v0[:, 0]) > 0.5
    # The law's own signals (and so R_c, e, the hedge) are those of the unfiltered law.
    for key in ('e', 'h', 'V_h', 'V_com_sat'):
        assert outs[-1].signals[key] == refs[-1].signals[key]
    np.testing.assert_array_equal(v[:, 1], 0.0)


def _assert_law_signals_unchanged(prm):
    """Check that the law with ``prm`` sends another velocity but keeps e, h, V_h, V_com_sat."""
    ref = make_guidance(GuidanceParams(mode='proportional'))
    law = make_guidance(prm)
    for k in range(300):
        a = law.step(k * DT, DT, meas(40.0, 0.0, speed=2.0))
        b = ref.step(k * DT, DT, meas(40.0, 0.0, speed=2.0))
    for key in ('e', 'h', 'V_h', 'V_com_sat'):
        assert a.signals[key] == b.signals[key]
    assert not np.array_equal(a.velocity_cmd_ne, b.velocity_cmd_ne)


@pytest.mark.parametrize('model_wn', [2.2, 0.0])
def test_speed_prefilter_is_the_inverse_model_times_the_target(model_wn):
    """
    speed_prefilter_wn: the speed sent is V_com_sat through F = target / model.

    docs/flight-quality.md §4.2: F(s) = (w_d^2/w_p^2)(s^2 + 2 z_p w_p s + w_p^2) /
    (s^2 + 2 z_d w_d s + w_d^2), DC gain 1 (a constant speed passes unchanged from the first
    tick), a notch at the model's resonance; without a model the target response alone.
    """
    prm = GuidanceParams(mode='proportional', speed_prefilter_wn=5.0, speed_model_wn=model_wn)
    law = make_guidance(prm)
    r0 = prm.range_cmd + prm.tau * 3.0      # -h = 3 m/s = V_F: V_com_sat is the speed
    out = law.step(0.0, DT, meas(r0, 0.0, speed=3.0))
    assert out.signals['V_com_sat'] == pytest.approx(3.0, abs=1e-12)
    np.testing.assert_allclose(out.velocity_cmd_ne, [3.0, 0.0], rtol=0, atol=1e-12)

    def sine_gain(w):
        law._pre = [9.0 / 25.0, 0.0]        # steady at 9 m/s
        t = np.arange(int(60.0 / DT)) * DT
        out = []
        for x in t:
            law.v_sat = 9.0 + 0.2 * math.sin(w * x)
            out.append(law._prefilter(DT))
        m = t > 30.0
        basis = np.column_stack([np.sin(w * t[m]), np.cos(w * t[m]), np.ones(m.sum())])
        c = np.linalg.lstsq(basis, np.array(out)[m], rcond=None)[0]
        return math.hypot(c[0], c[1]) / 0.2, c[2]
    s = 2.2j
    num = (s * s + 2 * 0.25 * 2.2 * s + 2.2 ** 2) * 25.0 / 2.2 ** 2 if model_wn else 25.0
    expected = abs(num / (s * s + 10.0 * s + 25.0))
    gain, mean = sine_gain(2.2)
    assert gain == pytest.approx(expected, rel=0.03)
    assert mean == pytest.approx(9.0, abs=1e-6)
    assert sine_gain(0.05)[0] == pytest.approx(1.0, abs=0.01)
    if model_wn:
        assert gain < 0.5                    # the notch at the autopilot's resonance
    # The hedge uses the unfiltered desired pseudo-control: the law's signals are unchanged.
    _assert_law_signals_unchanged(prm)


def _drive(law, v_of_t, seconds, send):
    """Feed ``law.v_sat = v_of_t(t)`` tick by tick; return t and ``send(DT)`` per tick."""
    t = np.arange(int(seconds / DT)) * DT
    out = []
    for x in t:
        law.v_sat = v_of_t(x)
        out.append(send(DT))
    return t, np.array(out)


def _sine_gain(t, y, w, amp, after=30.0):
    m = t > after
    basis = np.column_stack([np.sin(w * t[m]), np.cos(w * t[m]), np.ones(m.sum())])
    c = np.linalg.lstsq(basis, y[m], rcond=None)[0]
    return complex(c[0], c[1]) / amp


def test_speed_lead_takes_back_the_prefilter_ramp_lag_at_low_frequency_only():
    """
    speed_lead: the sent speed is F V_com_sat + T_c D V_com_sat (docs/flight-quality.md §6.5).

    On a ramp (the leader's deceleration) the pre-filter alone lags by 2 z_d/w_d - 2 z_p/w_p;
    with T_c equal to that lag the sent speed settles on V_com_sat itself. At the autopilot's
    resonance the gain is the closed form |F + T_c D|, still a notch; the law's signals (and
    so the hedge) are untouched.
    """
    wd, zd, wa, za = 2.2, 0.7, 1.0, 0.7
    lag = 2 * zd / wd - 2 * 0.25 / 2.2
    ramp = lambda x: 9.0 - 0.6 * x                 # noqa: E731  (m/s, 0.6 m/s^2)
    sent = {}
    for lead in (0.0, lag):
        prm = GuidanceParams(mode='proportional', speed_prefilter_wn=wd,
                             speed_prefilter_zeta=zd, speed_lead=lead, speed_lead_wn=wa,
                             speed_lead_zeta=za)
        law = make_guidance(prm)
        law._pre, law._rate = [9.0 / wd ** 2, 0.0], (9.0, 0.0)     # steady at 9 m/s
        t, sent[lead] = _drive(law, ramp, 15.0, law._sent_speed)
    late = t > 12.0
    # Without the lead: the ramp lag of F (0.41 s, 0.25 m/s at 0.6 m/s^2).
    np.testing.assert_allclose(sent[0.0][late] - ramp(t[late]), 0.6 * lag, atol=0.01)
    # With it: on the command (what is left is D's settling, exp(-z_a w_a t) small at 12 s).
    np.testing.assert_allclose(sent[lag][late], ramp(t[late]), atol=0.005)
    # The gain at the resonance: the closed form of F + T_c D, a notch with the lead in it.
    prm = GuidanceParams(mode='proportional', speed_prefilter_wn=wd, speed_prefilter_zeta=zd,
                         speed_lead=lag, speed_lead_wn=wa, speed_lead_zeta=za)
    law = make_guidance(prm)
    law._pre, law._rate = [9.0 / wd ** 2, 0.0], (9.0, 0.0)
    w = 2.2
    t, y = _drive(law, lambda x: 9.0 + 0.2 * math.sin(w * x), 60.0, law._sent_speed)
    s = 1j * w
    f = (s * s + 2 * 0.25 * 2.2 * s + 2.2 ** 2) / (s * s + 2 * zd * wd * s + wd ** 2)
    d = s * wa ** 2 / (s * s + 2 * za * wa * s + wa ** 2)
    gain = abs(_sine_gain(t, y, w, 0.2))
    assert gain == pytest.approx(abs(f + lag * d), rel=0.03)
    assert gain < 0.55
    # The hedge sees the unfiltered pseudo-control: the law's signals are those without it.
    _assert_law_signals_unchanged(prm)


def test_speed_feedforward_is_the_smooth_rate_of_the_speed_command_and_is_held():
    """
    speed_feedforward_wn: a_com = D_f V_com_sat along the command (z 1).

    A constant deceleration passes (after the filter's settling), a component at the
    autopilot's resonance with the closed-form gain |s w_f^2 / (s^2 + 2 w_f s + w_f^2)|
    (about w_f^2 / w, 0.04 at 0.3 rad/s); over a dropped LOS sample the last a_com is held,
    not zeroed (a 5 % dropout would otherwise be a 5 % chopped feed-forward).
    """
    wf = 0.3
    state = (9.0, 0.0)
    rates = []
    t = np.arange(int(40.0 / DT)) * DT
    for x in t:
        state = velocity_law._speed_rate(state, 9.0 - 0.6 * x, wf, 1.0, DT)
        rates.append(state[1])
    rates = np.array(rates)
    assert rates[t > 35.0] == pytest.approx(-0.6, abs=0.01)
    assert np.all(rates >= -0.6 - 1e-9)              # critically damped: no overshoot
    state, y = (9.0, 0.0), []
    t = np.arange(int(200.0 / DT)) * DT
    for x in t:
        state = velocity_law._speed_rate(state, 9.0 + 0.2 * math.sin(2.2 * x), wf, 1.0, DT)
        y.append(state[1])
    s = 2.2j
    expected = abs(s * wf ** 2 / (s * s + 2 * wf * s + wf ** 2))
    assert abs(_sine_gain(t, np.array(y), 2.2, 0.2, after=100.0)) == pytest.approx(
        expected, rel=0.03)
    assert expected < 0.045
    # In the law: along the velocity command, zero at the start, held over a dropout.
    law = make_guidance(GuidanceParams(mode='proportional', speed_feedforward_wn=wf))
    for k in range(100):
        out = law.step(k * DT, DT, meas(40.48, 0.0))
    assert out.accel_cmd_ne[0] > 0.0 and out.accel_cmd_ne[1] == 0.0
    held = law.step(100 * DT, DT, meas(float('nan'), 0.0))
    assert held.signals['hold'] == 1.0
    np.testing.assert_array_equal(held.accel_cmd_ne, out.accel_cmd_ne)
    off = make_guidance(GuidanceParams(mode='proportional'))
    for k in range(100):
        ref = off.step(k * DT, DT, meas(40.48, 0.0))
    np.testing.assert_array_equal(ref.accel_cmd_ne, [0.0, 0.0])
    np.testing.assert_array_equal(ref.velocity_cmd_ne, out.velocity_cmd_ne)


def test_dead_zone_freezes_the_nn_inside_and_shrinks_the_error_outside():
    """|e| <= nn_dead_zone: no update (W, V and V_ad hold); outside: e - sign(e) e0 trains."""
    def run(dead_zone, r1):
        law = make_guidance(GuidanceParams(nn_dead_zone=dead_zone))
        law.step(0.0, 0.02, meas(30.0, 0.0))
        w0 = law.nn.W.copy()
        out = law.step(0.02, 0.02, meas(r1, 0.0))
        return law.nn.W - w0, out.signals
    dw, sig = run(0.2, 30.1)
    assert 0.0 < abs(sig['e']) < 0.2
    assert not dw.any() and sig['V_ad_rate'] == 0.0
    # Outside: the same step as the paper's law with |e| - e0 in place of |e|.
    big = run(0.2, 31.0)
    e = big[1]['e']
    plain_law = make_guidance(GuidanceParams())
    plain_law.step(0.0, 0.02, meas(30.0, 0.0))
    w0 = plain_law.nn.W.copy()
    plain_law.nn.update(plain_law._mu(plain_law.params.norm_speed),
                        2.0 * -(e - 0.2) * plain_law.p_lyap, 0.02, plain_law.params.k_w,
                        plain_law.params.k_v)
    np.testing.assert_allclose(big[0], plain_law.nn.W - w0, rtol=1e-12, atol=1e-18)
    assert np.abs(big[0]).max() > 0.0
