"""
A bad datalink between the two flight computers, flown by the whole graph (point mass).

One run carries both cases of the hold and fallback behaviour: 30 % of the messages lost
each way all along, and a 3 s outage of both directions (30-33 s). Read back from the bag:
the loss and the latency the link nodes measured against their configuration; the NN
guidance tracking through the loss; the hover during the outage, the bounded excursion and
the recovery after it.
"""

import json

import numpy as np
import pytest

from aff_common.ros.conversions import stamp_to_ns
from aff_common.topics import GUIDANCE_STATE
from aff_common.units import FT
from aff_recording import bag, summary
from conftest import flight

LOSS, OUTAGE, DURATION = 0.3, (30.0, 33.0), 55.0
LINK_RATE_HZ = 50.0
CONFIG = ''.join(f"""{link}:
  ros__parameters:
    preset: lossy
    loss_probability: {LOSS}
    outages: [{OUTAGE[0]}, {OUTAGE[1]}]
""" for link in ('downlink', 'uplink'))


def _bad_link(tmp):
    """Write the link's configuration; return the run's arguments."""
    config = tmp / 'link.yaml'
    config.write_text(CONFIG)
    return ['run', '--duration', DURATION, '--config', config, '--out', tmp / 'run',
            '--no-plot', '--processes', 'one']  # the same bag as per node, at half the CPU


BAD_LINK = flight('bad_link', _bad_link)


@pytest.fixture(scope='module')
def bad_link():
    """Fly 55 s of the paper scenario over a lossy link with an outage; return the bag."""
    return BAD_LINK()[0] / 'run'


def status(run, link):
    """Return (t [s], {channel: array}) of a link's status topic."""
    t, rows = [], []
    for _, _, msg in bag.read_messages(run, [f'/follower/{link}/status']):
        t.append(stamp_to_ns(msg.header.stamp) * 1e-9)
        rows.append(dict(zip(msg.name, msg.position)))
    return np.array(t), {k: np.array([r[k] for r in rows]) for k in rows[0]}


@pytest.mark.graph
def test_loss_and_latency_measured_from_the_bag_match_the_configuration(bad_link):
    fallback = np.array([dict(zip(m.name, m.position))['hold'] == 2.0  # guidance sent nothing
                         for _, _, m in bag.read_messages(bad_link, [GUIDANCE_STATE])])
    for link in ('downlink', 'uplink'):
        t, s = status(bad_link, link)
        assert t.size == DURATION * LINK_RATE_HZ + 1
        offered = np.diff(s['sent'], prepend=0.0)
        lost = np.diff(s['dropped'], prepend=0.0)
        # the primary's navigation at every tick; guidance's command but in its fallback
        assert np.all(offered == (1.0 if link == 'downlink' else ~fallback))
        outage = (t >= OUTAGE[0]) & (t < OUTAGE[1])
        assert np.all(lost[outage] == offered[outage])  # every one offered in it is lost
        n, k = offered[~outage].sum(), lost[~outage].sum()
        # binomial: sigma = sqrt(2600 * 0.3 * 0.7) = 23 samples; the bound is 5 sigma
        assert abs(k - LOSS * n) < 5 * np.sqrt(n * LOSS * (1 - LOSS))
        assert s['delivered'][-1] + s['dropped'][-1] == s['sent'][-1] - offered[-1]
        age = s['age'][np.isfinite(s['age'])]
        assert np.all(age == pytest.approx(1 / LINK_RATE_HZ))  # latency 1 tick, no jitter
        # a delivery's source time is the sender's stamp one tick earlier
        ok = np.isfinite(s['source_time'])
        np.testing.assert_allclose(t[ok] - s['source_time'][ok], 1 / LINK_RATE_HZ, atol=1e-9)


@pytest.mark.graph
def test_guidance_holds_through_loss_falls_back_in_the_outage_and_recovers(bad_link):
    s = summary.load_series(bad_link)
    t, err = s['t'], (s['R'] - s['sig_R_com']) / FT
    fallback = s['sig_hold'] == 2.0
    # The ticks before the first navigation sample (a tick of latency, or lost) carry no
    # signals, and the series leaves them out; then 30 % loss alone never ages the inputs
    # past the limit (0.5 s = 25 lost in a row).
    assert 0.0 < t[0] <= 0.1
    assert not np.any(fallback & ((t < OUTAGE[0]) | (t > OUTAGE[1] + 0.1)))
    # in the outage: a navigation sample too old after 0.5 s, then no command until it ends
    in_fb = t[fallback]
    assert in_fb.min() == pytest.approx(OUTAGE[0] + 0.5 + 0.02, abs=0.021)
    assert in_fb.max() == pytest.approx(OUTAGE[1], abs=0.041)
    # tracking through the loss before the outage, as the paper asks of the NN (<= 20 ft)
    before = (t >= 20.0) & (t < OUTAGE[0])
    assert np.max(np.abs(err[before])) < 20.0
    # the hover: the autopilot stops the vehicle where the fallback began (point mass lag)
    follower = s['follower_ne']
    start = np.searchsorted(t, OUTAGE[0] + 1.1)   # the autopilot's limit ran out (+0.5 s)
    end = np.searchsorted(t, OUTAGE[1])
    drift = np.hypot(*(follower[start:end] - follower[start]).T) / FT
    speed = np.hypot(*np.diff(follower[end - 10:end], axis=0).T) / 0.02 / FT
    assert drift.max() < 60.0 and speed.max() < 15.0  # from 30 ft/s toward rest
    # bounded while it catches up, and back within the paper's band 15 s after the outage
    assert np.max(np.abs(err[t > OUTAGE[1]])) < 150.0
    after = t > OUTAGE[1] + 15.0
    assert np.max(np.abs(err[after])) < 10.0
    assert np.all(np.isfinite(s['sig_W_norm'])) and s['sig_W_norm'].max() < 20.0


@pytest.mark.graph
def test_the_summary_reports_the_link_the_sensor_and_the_navigation(bad_link):
    with open(bad_link / 'summary.json', encoding='utf-8') as f:
        report = json.load(f)
    down = report['datalink']['downlink']
    assert down['configured']['loss_probability'] == LOSS
    assert down['configured']['outages_s'] == list(OUTAGE)
    assert down['sent'] == DURATION * LINK_RATE_HZ + 1
    # 30 % of 2600 outside the outage and all 150 in it
    assert down['loss_measured'] == pytest.approx((0.3 * 2601 + 150) / 2751, abs=0.02)
    assert down['latency_mean_s'] == down['latency_max_s'] == pytest.approx(0.02)
    # the ideal LOS sensor and truth navigation: always a measurement, no error
    assert report['los_availability']['fraction'] == 1.0
    nav = report['navigation_error']
    assert nav['samples'] == DURATION * 100 + 1
    assert nav['position_m']['max'] == 0.0  # velocity and attitude: the last digits of the
    assert nav['velocity_mps']['max'] < 1e-12  # body-frame round trip of the message
    assert nav['attitude_deg']['max'] < 1e-4
