"""
Benchmark (not a test): real-time factor of the paper scenario, node graph vs. cores alone.

Runs the paper scenario (adaptive guidance; point-mass plant, or ``--plant helicopter``)
twice on this machine:
(1) the full ROS 2 node graph in lockstep through ``aff-sitl run`` (seven processes,
recorded to MCAP), and (2) the same closed loop, same schedule, in one process from the
ROS-free cores (``aff_bringup.loop.fly_formation``): the floor that the middleware adds to.
Prints both real-time factors and their ratio. Usage: ``make bench`` or
``.venv/bin/python bench/bench_rtf.py [--duration 200] [--plant helicopter]``.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from aff_common.choices import PLANT_FIDELITIES


def main():
    """Run both and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=200.0, help='simulated time [s]')
    parser.add_argument('--plant', choices=PLANT_FIDELITIES, default='point_mass',
                        help='follower fidelity (default point_mass)')
    args = parser.parse_args()

    from aff_bringup.loop import fly_formation
    print(f'[bench] cores alone, one process: {args.duration:.0f} s of the paper scenario, '
          f'{args.plant} ...', flush=True)
    wall, cpu = time.perf_counter(), time.process_time()
    fly_formation(args.plant, args.duration)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    floor = args.duration / wall

    print('[bench] node graph, lockstep, recorded ...', flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, 'run')
        done = subprocess.run([sys.executable, '-m', 'aff_bringup.cli', 'run', '--duration',
                               str(args.duration), '--plant', args.plant, '--out', out,
                               '--no-plot'], capture_output=True, text=True)
        if done.returncode:
            sys.exit(f'graph run failed:\n{done.stderr}')
        with open(os.path.join(out, 'summary.json'), encoding='utf-8') as f:
            summary = json.load(f)
    graph = summary['real_time_factor']
    print(f'\n{"configuration":<44}{"real-time factor":>18}{"wall [s]":>10}')
    print(f'{"cores alone (1 process, the floor)":<44}{floor:17.1f}x{wall:10.1f}')
    print(f'{"ROS 2 node graph (7 processes + MCAP)":<44}{graph:17.1f}x'
          f'{summary["wall_time_s"]:10.1f}')
    print(f'{"ratio graph / cores":<44}{graph / floor:17.3f}')
    print(f'(cores alone used {cpu:.1f} s CPU; {os.cpu_count()} cores on this machine)')


if __name__ == '__main__':
    main()
