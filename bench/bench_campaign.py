"""
Benchmark (not a test): campaign throughput, runs per hour, of each engine on this machine.

A campaign of ``--runs`` seeds (the paper scenario, adaptive guidance, noisy LOS sensor, point
mass, ``--duration`` s each) runs on the embedded LocalCluster (one worker per core) with the
``inprocess`` engine, then with the ``graph`` engine (each run ``aff-sitl run``, its node graph
in its own ROS domain, bags dropped). Printed per engine: the wall time from the command's start
(cluster start-up included) and the runs per hour it makes, and the median run's own wall time.
Figures depend on the machine and on what else runs on it: the first line says which.

Usage: ``.venv/bin/python bench/bench_campaign.py [--runs 4] [--duration 60]
[--engine inprocess graph]``.
"""

import argparse
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_rtf import machine  # noqa: E402 - the benchmarks' one machine line

from aff_bringup.campaign import runner, spec  # noqa: E402


def main(argv=None):
    """Run the benchmark; print one line per engine."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=4)
    parser.add_argument('--duration', type=float, default=60.0)
    parser.add_argument('--engine', nargs='+', default=['inprocess', 'graph'],
                        choices=('inprocess', 'graph'))
    args = parser.parse_args(argv)
    print(machine())
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, 'bench.yaml')
        with open(path, 'w', encoding='utf-8') as f:
            f.write(f'name: bench\nduration: {args.duration}\nfactors:\n  seed: {args.runs}\n'
                    f'  los_preset: [noisy]\n')
        campaign = spec.load(path)
        for engine in args.engine:
            start = time.perf_counter()
            rows, failed = runner.run_campaign(campaign, os.path.join(tmp, engine), engine,
                                               keep_bags='none', say=lambda line: None)
            wall = time.perf_counter() - start
            median = statistics.median(r['wall_time_s'] for r in rows)
            print(f'{engine:>9}: {len(rows)} runs of {args.duration:.0f} s ({failed} failed) '
                  f'in {wall:.1f} s wall on {os.cpu_count()} workers: '
                  f'{len(rows) / wall * 3600:.0f} runs/hour (median run {median:.1f} s)')


if __name__ == '__main__':
    main()
