"""
Bit-identity check of the in-process loop (not a test): save every output series, compare.

Flies a fixed set of in-process runs (``aff_bringup.loop`` over :mod:`aff_bringup.engine`:
both fidelities, 60 s and the paper's 200 s, adaptive guidance; seeded noisy sensors and
navigation; proportional and acceleration guidance; turbulence; ``fly_autopilot`` on a step
command; the noise options and the NN's bounds and LOS inputs) and stores every LoopResult
series of each in one ``.npz`` per run. ``--check`` compares a new set with a saved one bit
for bit (the bytes of every array), so a speed change that moves a last bit anywhere is
seen; a run the saved set does not have is named and skipped. Wall times per run are
printed as a rough timer.

Usage: ``.venv/bin/python bench/loop_reference.py --save DIR`` before a change,
``.venv/bin/python bench/loop_reference.py --check DIR`` after it
(``--only NAME ...`` for a subset).

Bit-identity is promised on one machine only: numpy's products go to the OpenBLAS kernel the
CPU (or ``OPENBLAS_CORETYPE``) selects, and each kernel rounds its own way. So a save records
the machine it was made on (``machine.json``: CPU model, the OpenBLAS kernel running and
``OPENBLAS_CORETYPE``, the numpy, scipy, numba and Python builds), and ``--check`` against a
save of another machine says so and reports differences as expected, not as a regression
(exit 0); save anew on this machine to compare bits.
"""

import argparse
import ctypes
import dataclasses
import glob
import json
import os
import platform
import sys
import time

import numpy as np


def _runs():
    """Return {name: callable returning a LoopResult}."""
    from aff_autopilot.jk_autopilot import (JkAutopilot, JkParams, JkPlantModel, PAPER_LOOP,
                                            TrajectoryCommand)
    from aff_bringup.loop import fly_autopilot, fly_formation
    from aff_guidance.params import GuidanceParams
    from aff_sensors.los_sensor import LosSensorParams
    from aff_sensors.navigation import NavigationParams
    from aff_sim.helicopter import HelicopterModel, load_params, trim, WindParams

    noisy = dict(los=LosSensorParams.from_preset('noisy'),
                 navigation=NavigationParams(0.3, 0.1, 0.01), los_seed=7, nav_seed=11)

    def autopilot_step():
        model = HelicopterModel(load_params('rmax'))
        x0 = trim(model).state
        command = TrajectoryCommand((5.0, -3.0, -2.0), (0.0, 0.0, 0.0), heading=0.8)
        autopilot = JkAutopilot(dataclasses.replace(JkParams(), **PAPER_LOOP),
                                JkPlantModel.from_helicopter(model))
        return fly_autopilot(autopilot, model, lambda t: command, 30.0, x0)

    return {
        'pm_60': lambda: fly_formation('point_mass', 60.0),
        'pm_200': lambda: fly_formation('point_mass', 200.0),
        'heli_60': lambda: fly_formation('helicopter', 60.0),
        'heli_200': lambda: fly_formation('helicopter', 200.0),
        'pm_noisy_200': lambda: fly_formation('point_mass', 200.0, **noisy),
        'heli_noisy_60': lambda: fly_formation('helicopter', 60.0, **noisy),
        'pm_prop_60': lambda: fly_formation(
            'point_mass', 60.0, guidance=GuidanceParams(mode='proportional')),
        'pm_accel_60': lambda: fly_formation(
            'point_mass', 60.0, guidance=GuidanceParams(mode='acceleration')),
        'heli_turb_40': lambda: fly_formation(
            'helicopter', 40.0, wind=WindParams(steady_ned=(1.0, -2.0, 0.0), turbulence=True,
                                                seed=3)),
        'heli_autopilot_30': autopilot_step,
        # The noise options (docs/examples/noisy_sensors.yaml), the NN's bounds and LOS inputs.
        'pm_noisy_options_60': lambda: fly_formation(
            'point_mass', 60.0, guidance=GuidanceParams(
                los_filter_bandwidth=1.0, nn_dead_zone=0.15, k_w=0.05,
                velocity_direction='los'), **noisy),
        'pm_nn_bounds_60': lambda: fly_formation(
            'point_mass', 60.0, guidance=GuidanceParams(
                nn_los_inputs=True, nn_rate_lead=0.0, nn_w_max=2.0, nn_v_max=3.0)),
    }


def _cpu_model():
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _openblas_kernel():
    """Return the OpenBLAS kernel numpy's bundled library runs here (or 'unknown')."""
    libs = glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, 'numpy.libs',
                                  'libscipy_openblas*.so*'))
    for path in libs:
        lib = ctypes.CDLL(path)
        for name in ('scipy_openblas_get_corename64_', 'scipy_openblas_get_corename',
                     'openblas_get_corename'):
            func = getattr(lib, name, None)
            if func is not None:
                func.restype = ctypes.c_char_p
                return func().decode()
    return 'unknown'


def machine():
    """Return what decides the bits of a run on this machine (saved beside the runs)."""
    import numba
    import scipy
    blas = np.show_config(mode='dicts')['Build Dependencies']['blas']
    return {'cpu': _cpu_model(), 'openblas_kernel': _openblas_kernel(),
            'OPENBLAS_CORETYPE': os.environ.get('OPENBLAS_CORETYPE', ''),
            'numpy': np.__version__, 'numpy_blas': f"{blas['name']} {blas['version']}",
            'scipy': scipy.__version__, 'numba': numba.__version__,
            'python': platform.python_version()}


def flatten(result):
    """Return {key: ndarray} of every series of a LoopResult (dicts as 'field.key')."""
    out = {}
    for field in dataclasses.fields(result):
        value = getattr(result, field.name)
        if isinstance(value, dict):
            for key, series in value.items():
                out[f'{field.name}.{key}'] = np.asarray(series)
        elif isinstance(value, tuple):
            out[field.name] = np.array(value)
        else:
            out[field.name] = np.asarray(value)
    return out


def compare(saved, new):
    """Return a list of differences (empty if every series is identical)."""
    problems = []
    for key in sorted(set(saved) | set(new)):
        if key not in saved or key not in new:
            problems.append(f'{key}: only in {"new" if key in new else "saved"}')
            continue
        a, b = saved[key], new[key]
        if a.shape != b.shape or a.dtype != b.dtype:
            problems.append(f'{key}: shape/dtype {a.shape} {a.dtype} vs {b.shape} {b.dtype}')
        elif a.tobytes() != b.tobytes():   # bit for bit: also the sign of zeros, NaN payloads
            if np.array_equal(a, b, equal_nan=a.dtype.kind in 'fc'):
                problems.append(f'{key}: equal values, different bits (signed zero or NaN)')
                continue
            d = np.abs(a.astype(float) - b.astype(float))
            first = int(np.argmax(np.any(d.reshape(len(d), -1) != 0, axis=1))) if d.ndim else 0
            problems.append(f'{key}: differs, max |diff| {np.nanmax(d):.3g}, first row {first}')
    return problems


def main():
    """Save or check the reference set."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument('--save', metavar='DIR')
    mode.add_argument('--check', metavar='DIR')
    parser.add_argument('--only', nargs='+', metavar='NAME', help='a subset of the runs')
    args = parser.parse_args()
    runs = _runs()
    names = args.only or list(runs)
    directory = args.save or args.check
    os.makedirs(directory, exist_ok=True)
    here, machine_file = machine(), os.path.join(directory, 'machine.json')
    other_machine = {}
    if args.save:
        with open(machine_file, 'w') as f:
            json.dump(here, f, indent=1)
    elif os.path.exists(machine_file):
        with open(machine_file) as f:
            saved_machine = json.load(f)
        other_machine = {k: (saved_machine.get(k), v) for k, v in here.items()
                         if saved_machine.get(k) != v}
    else:
        other_machine = {'machine.json': ('none (saved before it was recorded)', 'this machine')}
    if other_machine:
        print('saved on another machine (or an unknown one): differences are rounding, '
              'not a regression')
        for key, (saved, now) in other_machine.items():
            print(f'    {key}: saved {saved!r}, here {now!r}')
    failed = 0
    for name in names:
        path = os.path.join(directory, f'{name}.npz')
        if args.check and not os.path.exists(path):
            print(f'{name:<20} not in the saved set (saved before the run was added)')
            continue
        wall = time.perf_counter()
        series = flatten(runs[name]())
        wall = time.perf_counter() - wall
        if args.save:
            np.savez(path, **series)
            print(f'{name:<20} saved {len(series)} series   {wall:6.2f} s wall')
            continue
        with np.load(path) as f:
            saved = {k: f[k] for k in f.files}
        problems = compare(saved, series)
        failed += bool(problems)
        print(f'{name:<20} {"IDENTICAL" if not problems else "DIFFERENT"} '
              f'({len(series)} series)   {wall:6.2f} s wall')
        for line in problems[:20]:
            print('    ' + line)
    if failed and other_machine:
        print(f'{failed} runs differ from a save of another machine (expected); '
              f'save anew here to compare bits')
        return 0
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
