"""The phases of a run's wall time (aff_bringup.timing)."""

import time

import pytest

from aff_bringup import timing


def test_each_phase_is_the_time_between_its_mark_and_the_one_before():
    marks = {'process': 10.0, 'main': 10.5, 'run': 11.0, 'spawned': 11.25, 'built': 12.0,
             'ready': 13.0, 'started': 13.125, 'finished': 13.5, 'drained': 14.0,
             'closed': 14.0625, 'stopped': 14.5, 'summarised': 15.0}
    assert timing.phases(marks) == {
        'startup': 0.5, 'configure': 0.5, 'spawn': 0.25, 'node_imports': 0.75,
        'discovery': 1.0, 'handshake': 0.125, 'loop': 0.375, 'drain': 0.5,
        'bag_close': 0.062, 'shutdown': 0.438, 'summary': 0.5, 'total': 5.0}


def test_a_missing_mark_leaves_its_phase_out_and_an_early_one_counts_zero():
    # No counters from the nodes (built, ready unknown); a node's ready read before the
    # orchestrator's 'spawned' mark (it was busy) counts as no time.
    marks = {'process': 0.0, 'main': 1.0, 'run': 2.0, 'spawned': 3.0, 'ready': 2.5,
             'started': 4.0, 'summarised': 6.0}
    assert timing.phases(marks) == {'startup': 1.0, 'configure': 1.0, 'spawn': 1.0,
                                    'discovery': 0.0, 'handshake': 1.0, 'summary': 2.0,
                                    'total': 6.0}


def test_the_process_started_before_now_on_the_monotonic_clock():
    start = timing.process_start()
    assert start <= time.monotonic()
    # This test process has run for a while: its start is more than a clock tick back.
    assert time.monotonic() - start > 0.01


def test_the_printed_line_names_every_phase_and_the_total():
    line = timing.format_phases({'startup': 0.5, 'node_imports': 1.25, 'total': 1.75})
    assert line == 'wall time by phase [s]: startup 0.50, node imports 1.25; total 1.75'


@pytest.mark.parametrize('phase', [p for p, _, _ in timing.PHASES])
def test_every_phase_is_described(phase):
    assert dict((p, d) for p, _, d in timing.PHASES)[phase]
