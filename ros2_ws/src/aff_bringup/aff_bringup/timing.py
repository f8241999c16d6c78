"""
Where a run's wall time goes: the phases from the process's start to the summary.

Every mark is a ``time.monotonic()`` reading. On Linux that clock (CLOCK_MONOTONIC) is one
for every process of the machine, so the orchestrator compares its own marks with those
the nodes print in their counters (when each was built and when it was ready).
"""

import os
import time

PHASES = (
    ('startup', 'main', 'the interpreter and the imports of aff-sitl'),
    ('configure', 'run', 'the command line and the configuration resolved'),
    ('spawn', 'spawned', "the orchestrator's ROS node, parameter files, processes started"),
    ('node_imports', 'built', "the node processes' imports and constructors (the last one)"),
    ('discovery', 'ready', 'DDS discovery: every publisher matched (the last node ready)'),
    ('handshake', 'started', 'the orchestrator saw every node ready and sent the start'),
    ('loop', 'finished', "the clock's start to the plant's finished"),
    ('drain', 'drained', 'the recorder waited for the last messages'),
    ('bag_close', 'closed', 'the recorder closed the bag'),
    ('shutdown', 'stopped', 'the processes stopped'),
    ('summary', 'summarised', 'the summary computed from the bag'),
)
"""``(phase, the mark that ends it, what it is)`` in order; the first starts at 'process'."""


def process_start():
    """Return when this process started, on the ``time.monotonic()`` clock (Linux; else now)."""
    try:
        with open('/proc/self/stat', encoding='ascii') as f:
            # Field 22, after the command name in parentheses (which may hold spaces).
            start_ticks = int(f.read().rsplit(')', 1)[1].split()[19])
        age = time.clock_gettime(time.CLOCK_BOOTTIME) - start_ticks / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError, AttributeError):
        return time.monotonic()
    return time.monotonic() - max(age, 0.0)


def phases(marks):
    """
    Return ``{phase: seconds}`` from ``{mark: monotonic time}``, and the total.

    A phase whose end mark is missing is left out and the next one starts where the last
    known one ended; a mark earlier than the one before (a node's clock read while the
    orchestrator was still busy) counts as 0 s.
    """
    durations = {}
    last = marks['process']
    for phase, mark, _ in PHASES:
        if marks.get(mark) is None:
            continue
        durations[phase] = round(max(0.0, marks[mark] - last), 3)
        last = max(last, marks[mark])
    durations['total'] = round(last - marks['process'], 3)
    return durations


def format_phases(durations):
    """Return one line: each phase's wall time, then the total."""
    parts = [f'{name.replace("_", " ")} {s:.2f}' for name, s in durations.items()
             if name != 'total']
    return f'wall time by phase [s]: {", ".join(parts)}; total {durations["total"]:.2f}'
