"""
Benchmark: simulated seconds per CPU second of the helicopter model alone (not a test).

Runs the 500 Hz RK4 model (``HelicopterModel.step`` with dt = 0.01 s, i.e. five 2 ms sub-steps,
the plant node's exchange period) from hover trim under small sinusoidal stick inputs, in one
process, and prints the best and median of several repeats (CPU time, so other load on the
machine matters less than with wall time).

Usage: ``.venv/bin/python bench/bench_helicopter.py [--params rmax|xcell|PATH] [--seconds S]
[--repeats N] [--dt DT] [--turbulence]``
"""

import argparse
import math
import statistics
import sys
import time

from aff_sim.helicopter import HelicopterModel, load_params, trim, Wind, WindParams


def run_once(model, x0, u0, seconds, dt):
    """Simulate ``seconds`` and return the CPU time used [s]."""
    x = x0
    n = int(round(seconds / dt))
    t0 = time.process_time()
    for k in range(n):
        t = k * dt
        s = 0.02 * math.sin(2.0 * t)
        u = (u0[0] + 0.2 * s, u0[1] + s, u0[2] - s, u0[3] + 0.5 * s)
        x = model.step(x, u, dt)
    return time.process_time() - t0


def main(argv=None):
    """Run the benchmark and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--params', default='rmax')
    parser.add_argument('--seconds', type=float, default=20.0, help='simulated time per run [s]')
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--dt', type=float, default=0.01, help='step() period [s]')
    parser.add_argument('--turbulence', action='store_true', help='Dryden turbulence on')
    args = parser.parse_args(argv)
    wind = Wind(WindParams(turbulence=True, seed=1)) if args.turbulence else None
    model = HelicopterModel(load_params(args.params), wind=wind)
    tr = trim(model)
    cpu = [run_once(model, tr.state, tr.controls.tolist(), args.seconds, args.dt)
           for _ in range(args.repeats)]
    rtf = [args.seconds / c for c in cpu]
    print(f'helicopter {args.params}: RK4 at 500 Hz, step dt {args.dt} s, '
          f'{args.seconds:g} s simulated x {args.repeats}')
    print(f'simulated s per CPU s: best {max(rtf):.1f}, median {statistics.median(rtf):.1f}, '
          f'worst {min(rtf):.1f}  ({1e6 * min(cpu) / (args.seconds * 2000):.2f} us per '
          'derivative evaluation, best)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
