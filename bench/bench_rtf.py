"""
Benchmark (not a test): real-time factors of the paper scenario, and what each node costs.

For each plant (point mass, helicopter) and in one invocation, the paper scenario
(adaptive guidance, lockstep, recorded to MCAP) is flown three ways on this machine:

* ``graph, per-node``: ``aff-sitl run``, each node its own process (the default);
* ``graph, composed``: ``aff-sitl run --processes one``, the same nodes in one process;
* ``in-process``: the in-process engine (``aff_bringup.engine.fly``: every node's own tick on
  the graph's schedule, the same bytes, no middleware), the floor that the middleware adds
  to; timed after an untimed 1 s run, so that imports and first calls are not counted (the
  graph's figure does not count its nodes' start either). The helicopter is also flown in
  process with the paper's Fig. 7 chain (``--navigation ekf --sensors gtmax --datalink
  default``).

The real-time factor is the loop's own figure (simulated time over the wall time from the
clock's start to the plant's last step, ``summary.json: real_time_factor``); the delivery
wait after it (``drain_s``) is printed apart. Per node: CPU seconds and messages published
per simulated second (CPU from each node's counters line, messages from the bag). The
machine (cores, CPU model, load average at the start) and the date are printed first:
absolute figures depend on them, ratios measured in one run much less.

Usage: ``make bench`` or ``.venv/bin/python bench/bench_rtf.py [--duration 60]
[--plant point_mass|helicopter ...] [--inprocess-only [--repeats N]]``. ``--inprocess-only``
flies the in-process engine alone (no graph), ``--repeats`` times, and prints the best and median
real-time factor by wall and by CPU time (CPU time moves less when the machine is shared), and
the CPU milliseconds per simulated second.
"""

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

from aff_bringup import graph
from aff_common.choices import PAPER_PLANT_FIDELITIES
from aff_recording.bag import message_counts


def machine():
    """Return one line: date, cores, CPU model, load average now."""
    model = platform.processor() or 'unknown CPU'
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as f:
            model = next(line.split(':', 1)[1].strip() for line in f
                         if line.startswith('model name'))
    except (OSError, StopIteration):
        pass
    load = ' '.join(f'{x:.2f}' for x in os.getloadavg())
    now = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    return f'{now}; {os.cpu_count()} cores, {model}; load average at start {load}'


def counters(run_dir):
    """Return ``{node: AFF_COUNTERS record}`` from a run's logs (either layout)."""
    records = {}
    log_dir = os.path.join(run_dir, 'logs')
    for name in os.listdir(log_dir):
        if not name.endswith('.log'):
            continue  # logs/ros/: rcl's own log files
        with open(os.path.join(log_dir, name), encoding='utf-8', errors='replace') as f:
            for line in f:
                if line.startswith('AFF_COUNTERS '):
                    record = json.loads(line.split(' ', 1)[1])
                    records[record['node']] = record
    return records


def fly_graph(plant, duration, layout, tmp):
    """Run the graph; return (summary, counters, {topic: messages})."""
    out = os.path.join(tmp, f'{plant}-{layout}')
    done = subprocess.run([sys.executable, '-m', 'aff_bringup.cli', 'run', '--duration',
                           str(duration), '--plant', plant, '--processes', layout, '--out',
                           out, '--no-plot'], capture_output=True, text=True)
    if done.returncode:
        sys.exit(f'graph run ({plant}, {layout}) failed:\n{done.stderr}')
    with open(os.path.join(out, 'summary.json'), encoding='utf-8') as f:
        summary = json.load(f)
    return summary, counters(out), message_counts(out)


FIG7_CHAIN = {'navigation': 'ekf', 'sensors': 'gtmax', 'datalink': 'default'}
"""The paper's Fig. 7 chain: emulated sensors, the EKF, a datalink between the computers."""


def fly_loop(plant, duration, **flags):
    """
    Fly the in-process engine; return (real-time factor, wall [s], CPU [s]).

    ``flags`` are further ``aff-sitl run`` flags (:func:`aff_bringup.runconfig.resolve`). A
    1 s run first, untimed: the first call imports the cores (about 0.3-0.7 s, half of what
    a 60 s point-mass run takes) and loads the compiled helicopter kernel; neither is the
    engine's speed.
    """
    from aff_bringup import engine, runconfig
    engine.fly(runconfig.resolve(plant=plant, duration=1.0, **flags))
    config = runconfig.resolve(plant=plant, duration=duration, **flags)
    wall, cpu = time.perf_counter(), time.process_time()
    engine.fly(config)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return duration / wall, wall, cpu


def bench(plant, duration, tmp):
    """Fly the three configurations of one plant and print its tables."""
    print(f'[bench] {plant}: in-process ...', flush=True)
    loop_rtf, loop_wall, loop_cpu = fly_loop(plant, duration)
    graphs = {}
    for layout in graph.PROCESS_LAYOUTS:
        print(f'[bench] {plant}: graph, --processes {layout} ...', flush=True)
        graphs[layout] = fly_graph(plant, duration, layout, tmp)

    print(f'\n{plant}, {duration:g} s of the paper scenario, lockstep, recorder on')
    print(f'{"configuration":<36}{"real-time factor":>17}{"loop wall [s]":>15}'
          f'{"drain [s]":>11}{"vs loop":>9}')
    nodes = len(graph.NODES)
    for layout, label in (('per-node', f'graph, per-node ({nodes + 1} processes)'),
                          ('one', 'graph, composed (2 processes)')):
        s = graphs[layout][0]
        print(f'{label:<36}{s["real_time_factor"]:16.2f}x{s["loop_wall_time_s"]:15.1f}'
              f'{s["drain_s"] or 0.0:11.2f}{s["real_time_factor"] / loop_rtf:9.3f}')
    print(f'{"in-process (1 process, ticks)":<36}{loop_rtf:16.2f}x{loop_wall:15.1f}'
          f'{"-":>11}{1.0:9.3f}')
    if plant == 'helicopter':
        chain_rtf, chain_wall, _ = fly_loop(plant, duration, **FIG7_CHAIN)
        print(f'{"in-process, Fig. 7 chain":<36}{chain_rtf:16.2f}x{chain_wall:15.1f}'
              f'{"-":>11}{chain_rtf / loop_rtf:9.3f}')

    # Per node: CPU in each layout (composed: one process, so one figure), messages.
    print(f'\n{"node":<12}{"CPU s / sim s, per-node":>25}{"messages / sim s":>18}')
    per_node, composed = graphs['per-node'][1], graphs['one'][1]
    counts = graphs['per-node'][2]
    total = total_sent = 0.0
    for spec in graph.NODES:
        cpu = per_node[spec.name]['cpu_after_start_s'] / duration
        sent = sum(counts.get(topic, 0) for topic in spec.outputs) / duration
        total, total_sent = total + cpu, total_sent + sent
        print(f'{spec.name:<12}{cpu:25.3f}{sent:18.0f}')
    container = max(composed[spec.name]['cpu_after_start_s'] for spec in graph.NODES) / duration
    print(f'{f"all {nodes}":<12}{total:25.3f}{total_sent:18.0f}')
    print(f'composed: the container ({nodes} nodes, one process) used {container:.3f} CPU s per '
          f'sim s; in process {loop_cpu / duration:.3f}')


def bench_loop(plant, duration, repeats, **flags):
    """Fly the in-process engine ``repeats`` times; print its real-time factors."""
    runs = [fly_loop(plant, duration, **flags) for _ in range(repeats)]
    wall = sorted(duration / w for _, w, _ in runs)
    cpu = sorted(duration / c for _, _, c in runs)
    per_s = sorted(1e3 * c / duration for _, _, c in runs)
    label = plant + (' (Fig. 7 chain)' if flags else '')
    print(f'{label:<11} in-process, {duration:g} s x {repeats}: real-time factor by wall '
          f'best {wall[-1]:.1f}x median {statistics.median(wall):.1f}x; by CPU best '
          f'{cpu[-1]:.1f}x median {statistics.median(cpu):.1f}x; CPU per simulated s best '
          f'{per_s[0]:.2f} ms median {statistics.median(per_s):.2f} ms', flush=True)


def main():
    """Print the machine, then each plant's figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=60.0,
                        help='simulated time [s] (default 60)')
    parser.add_argument('--plant', nargs='+', choices=PAPER_PLANT_FIDELITIES,
                        default=list(PAPER_PLANT_FIDELITIES), help='plants (default: all)')
    parser.add_argument('--inprocess-only', action='store_true',
                        help='the in-process engine alone (no graph runs)')
    parser.add_argument('--repeats', type=int, default=3,
                        help='--inprocess-only: runs per plant (default 3)')
    args = parser.parse_args()
    print(f'[bench] {machine()}', flush=True)
    if args.inprocess_only:
        for plant in args.plant:
            bench_loop(plant, args.duration, args.repeats)
            if plant == 'helicopter':
                bench_loop(plant, args.duration, args.repeats, **FIG7_CHAIN)
        return
    with tempfile.TemporaryDirectory() as tmp:
        for plant in args.plant:
            bench(plant, args.duration, tmp)
    print(f'\n[bench] done; load average at the end '
          f'{" ".join(f"{x:.2f}" for x in os.getloadavg())}')


if __name__ == '__main__':
    main()
