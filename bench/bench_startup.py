"""
Benchmark (not a test): a run's fixed cost, the end-to-end wall time of a short flight.

A 2 s helicopter flight (``aff-sitl run --plant helicopter --duration 2 --no-plot``) is
flown per node, composed, and as the string of three composed
(``docs/examples/formation_string3.yaml``); for each the wall time from starting
``aff-sitl`` to its exit is printed, with the phases its summary.json records
(``wall_phases_s``, :mod:`aff_bringup.timing`) and the exit after the summary (the rest).
The loop itself is a fraction of a second: the rest is start-up, discovery and shutdown.

Usage: ``make bench`` or ``.venv/bin/python bench/bench_startup.py [--repeats N]
[--aff-sitl PATH]`` (another build's ``aff-sitl``, to compare end to end; one without phase
timings prints the end-to-end time alone).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
STRING3 = os.path.join(HERE, '..', 'docs', 'examples', 'formation_string3.yaml')
LAYOUTS = {
    'per-node': ['--processes', 'per-node'],
    'composed': ['--processes', 'one'],
    'string of 3, composed': ['--processes', 'one', '--formation', STRING3],
}


def fly(aff_sitl, flags, out):
    """Fly one 2 s run; return (end-to-end wall [s], the summary's phases or None)."""
    start = time.monotonic()
    done = subprocess.run([aff_sitl, 'run', '--plant', 'helicopter', '--duration', '2',
                           '--no-plot', '--out', out, *flags], capture_output=True, text=True)
    wall = time.monotonic() - start
    if done.returncode:
        sys.exit(f'run {flags} failed (exit {done.returncode}):\n{done.stderr}')
    with open(os.path.join(out, 'summary.json'), encoding='utf-8') as f:
        return wall, json.load(f).get('wall_phases_s')


def main():
    """Fly each layout ``--repeats`` times; print the median end-to-end wall and its phases."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeats', type=int, default=3, help='runs per layout (default 3)')
    parser.add_argument('--aff-sitl', default=os.path.join(os.path.dirname(sys.executable),
                                                           'aff-sitl'),
                        help="the aff-sitl to time (default: this venv's)")
    args = parser.parse_args()
    load = ' '.join(f'{x:.2f}' for x in os.getloadavg())
    print(f'[bench] a 2 s helicopter flight end to end, {args.repeats} runs each, median; '
          f'{os.cpu_count()} cores, load average at start {load}', flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name, flags in LAYOUTS.items():
            runs = [fly(args.aff_sitl, flags, os.path.join(tmp, f'{name}-{k}'.replace(' ', '_')))
                    for k in range(args.repeats)]
            walls = [wall for wall, _ in runs]
            wall = statistics.median(walls)
            line = f'{name:<24}{wall:6.2f} s end to end (min {min(walls):.2f})'
            phases = [p for _, p in runs if p]
            if phases:
                keys = [k for k in phases[0] if k != 'total']
                median = {k: statistics.median(p.get(k, 0.0) for p in phases) for k in keys}
                exit_s = statistics.median(w - p['total'] for w, p in runs)
                line += ': ' + ', '.join(f'{k.replace("_", " ")} {v:.2f}'
                                         for k, v in median.items()) + f', exit {exit_s:.2f}'
            print(line, flush=True)
    print(f'[bench] load average at the end {" ".join(f"{x:.2f}" for x in os.getloadavg())}')


if __name__ == '__main__':
    main()
