"""The datalink core: latency, jitter, loss, outages and counters, against their definitions."""

import math

import pytest

from aff_common.config import ConfigError
from aff_sim.datalink import Datalink, DatalinkTick, LinkParams, PRESETS, preset_params

PERIOD_NS = 20_000_000  # 50 Hz


def fly(params, ticks, seed=7):
    """Offer the tick number at each tick; return (link, {delivery tick: offer tick})."""
    link = Datalink(params, seed)
    got = {}
    for k in range(ticks):
        out = link.step(k, k * PERIOD_NS, k)
        if out is not None:
            assert out[0] == out[1]  # the payload is the sample offered at that tick
            got[k] = out[1]
    return link, got


def test_ideal_link_delivers_every_sample_in_its_own_tick():
    link, got = fly(preset_params('ideal'), 500)
    assert got == {k: k for k in range(500)}
    assert (link.sent, link.dropped, link.delivered, link.stale) == (500, 0, 500, 0)
    assert link.last_age_ticks == 0


def test_fixed_latency_delays_by_whole_ticks():
    link, got = fly(LinkParams(latency_ticks=3), 100)
    assert got == {k: k - 3 for k in range(3, 100)}
    assert link.delivered == 97 and link.last_age_ticks == 3
    assert len(link._pending) == 3  # in flight at the end


def test_jitter_stays_within_bounds_and_never_delivers_older_samples():
    link, got = fly(LinkParams(latency_ticks=1, jitter_ticks=2), 5000)
    ages = [k - offer for k, offer in got.items()]
    assert min(ages) == 1 and max(ages) == 3
    offers = list(got.values())
    assert offers == sorted(offers) and len(set(offers)) == len(offers)
    # every offered sample was delivered, discarded as overtaken, or is still in flight
    assert link.delivered + link.stale + len(link._pending) == link.sent == 5000
    assert link.stale > 0 and link.dropped == 0


def test_loss_rate_matches_the_probability_and_is_seeded():
    link, got = fly(LinkParams(loss_probability=0.3), 20000, seed=3)
    assert link.dropped + link.delivered == 20000
    # binomial: sigma = sqrt(20000 * 0.3 * 0.7) = 65 samples; 5 sigma
    assert abs(link.dropped - 6000) < 5 * 65
    again, got_again = fly(LinkParams(loss_probability=0.3), 20000, seed=3)
    assert got_again == got
    other, got_other = fly(LinkParams(loss_probability=0.3), 20000, seed=4)
    assert got_other != got


def test_outage_window_drops_everything_offered_inside_it():
    link, got = fly(LinkParams(latency_ticks=1, outages=(1.0, 1.5)), 150)
    lost = [k for k in range(149) if k + 1 not in got]
    assert lost == list(range(50, 75))  # t = k * 20 ms in [1.0, 1.5) s
    assert link.dropped == 25


def test_random_draws_do_not_depend_on_the_outcome():
    # Loss or no loss, the jitter drawn for the samples that survive is the same stream.
    base, got = fly(LinkParams(jitter_ticks=3), 300, seed=11)
    out, got_out = fly(LinkParams(jitter_ticks=3, outages=(2.0, 3.0)), 300, seed=11)
    before = {k: v for k, v in got.items() if k < 100}
    assert {k: v for k, v in got_out.items() if k < 100} == before


def test_nothing_offered_is_not_counted_as_sent():
    link = Datalink(LinkParams(), 0)
    assert link.step(0, 0, None) is None
    assert link.sent == 0 and link.last_age_ticks is None


@pytest.mark.parametrize('mapping, key', [
    ({'latency_ticks': -1}, 'latency_ticks'),
    ({'latency_ticks': 1.5}, 'latency_ticks'),
    ({'loss_probability': 1.2}, 'loss_probability'),
    ({'outages': (1.0,)}, 'outages'),
    ({'outages': (2.0, 1.0)}, 'outages'),
    ({'burst': 3}, 'burst'),
])
def test_bad_configuration_names_the_key(mapping, key):
    with pytest.raises(ConfigError, match=key):
        LinkParams.from_config(mapping)


def test_presets():
    assert set(PRESETS) >= {'ideal', 'default'}
    assert preset_params('ideal') == LinkParams()
    healthy = preset_params('default')
    assert 1 <= healthy.latency_ticks and healthy.latency_ticks + healthy.jitter_ticks <= 2
    assert 0 < healthy.loss_probability <= 0.01
    assert preset_params('default', {'loss_probability': 0.5}).loss_probability == 0.5
    with pytest.raises(ConfigError, match='preset'):
        preset_params('perfect')


def test_the_tick_relays_frames_and_reports_gaps_and_status():
    # Two channels, one tick of latency, an outage over ticks 3 and 4; the second channel
    # sends nothing at tick 1, and nothing at all is sent at tick 6.
    params = LinkParams(latency_ticks=1, outages=(3 * PERIOD_NS * 1e-9, 5 * PERIOD_NS * 1e-9))
    tick = DatalinkTick(params, 7, PERIOD_NS, [('tx', 'rx'), ('tx_b', 'rx_b')])
    got = []
    for k in range(8):
        stamp = k * PERIOD_NS - 5  # the sender's stamp, not the link's tick
        sent = None if k == 6 else (stamp, f'a{k}')
        got.append(tick.tick(k * PERIOD_NS, tx=sent,
                             tx_b=None if k in (1, 6) else (stamp, f'b{k}')))
    assert [(out['rx'], out['rx_b']) for out in got] == [
        (None, None), ('a0', 'b0'), ('a1', None), ('a2', 'b2'), (None, None), (None, None),
        ('a5', 'b5'), (None, None)]
    status = got[-1]['status']
    assert (status['sent'], status['dropped'], status['delivered'], status['stale']) == (
        7.0, 2.0, 4.0, 0.0)
    assert got[6]['status']['age'] == pytest.approx(PERIOD_NS * 1e-9)
    assert got[6]['status']['source_time'] == (5 * PERIOD_NS - 5) / 1e9
    assert math.isnan(status['age']) and math.isnan(status['source_time'])
    assert tick.counters() == {'sent': 7, 'dropped': 2, 'delivered': 4, 'stale': 0}
