"""The lockstep stamp rules of SimNode inputs: which producer tick an input needs at tick t."""

import pytest

from aff_common.choices import STAMP_RULES
from aff_common.ros.simnode import _Input

MS = 1_000_000  # [ns]


def _needed(rule, t_ns, producer_period=20 * MS):
    return _Input('/x', None, rule, producer_period, None).needed_stamp(t_ns)


def test_each_rule_picks_its_producer_tick():
    assert STAMP_RULES == ('same', 'latest', 'previous')
    # A 50 Hz producer read at 100 Hz ticks: t = 30 ms falls between its ticks 20 and 40 ms.
    assert _needed('same', 30 * MS) == 30 * MS
    assert _needed('latest', 30 * MS) == 20 * MS
    assert _needed('latest', 40 * MS) == 40 * MS
    assert _needed('previous', 40 * MS) == 20 * MS    # strictly before t
    assert _needed('previous', 0) is None             # nothing before the first tick


@pytest.mark.parametrize('rule', ['prev', 'Same', ''])
def test_an_unknown_rule_is_refused_naming_the_topic_and_the_rules(rule):
    with pytest.raises(ValueError, match=f"/x: stamp rule '{rule}' is not one of same, "
                                         'latest, previous'):
        _needed(rule, 0)


def test_a_producer_latency_shifts_the_rule_and_nothing_is_needed_before_it():
    # A 10 Hz GPS stamped with its measurement time, published 50 ms later, read at 100 Hz.
    gps = _Input('/gps', None, 'latest', 100 * MS, None, latency_ns=50 * MS)
    assert [gps.needed_stamp(t * 10 * MS) for t in (0, 4, 5, 14, 15, 16)] == [
        None, None, 0, 0, 100 * MS, 100 * MS]
