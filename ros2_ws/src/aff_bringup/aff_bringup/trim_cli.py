"""
``aff-sitl trim``: print the trim and the modes of the helicopter model.

``trim_main(argv)`` takes the arguments after ``trim``::

    aff-sitl trim --plant helicopter --params rmax|xcell|PATH --speed M/S [--heading DEG] [--json]

Text output is in degrees, kW and N; ``--json`` prints one JSON object in SI units (angles in rad)
plus ``*_deg`` fields. Errors (bad arguments, bad parameter file, no trim) give one line on
stderr and return 2.
"""

import argparse
import json
import math
import sys

from aff_common.config import ConfigError
from aff_sim.helicopter.model import HelicopterModel
from aff_sim.helicopter.params import available_params, DEFAULT_PARAMS, load_params
from aff_sim.helicopter.trim import linearize, modes, trim, TrimError

PROG = 'aff-sitl trim'


class _ArgumentError(Exception):
    """Raised instead of argparse's print-usage-and-exit."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise _ArgumentError(message)


def _parser():
    parser = _Parser(prog=PROG, description='Trim the helicopter model and print its modes.')
    parser.add_argument('--plant', default='helicopter', choices=['helicopter'],
                        help='plant model (only helicopter has a trim)')
    parser.add_argument('--params', default=DEFAULT_PARAMS,
                        help=f'parameter set: {"|".join(available_params())} or a YAML path '
                             f'(default {DEFAULT_PARAMS})')
    parser.add_argument('--speed', type=float, default=0.0,
                        help='ground speed in level flight [m/s] (default 0: hover)')
    parser.add_argument('--heading', type=float, default=0.0,
                        help='heading [deg from North, clockwise] (default 0)')
    parser.add_argument('--json', action='store_true', help='print JSON (SI units)')
    return parser


def _mode_lines(title, mode_list):
    lines = [title, '  {:>10} {:>10} {:>10} {:>8}  {}'.format(
        'real 1/s', 'imag 1/s', 'wn rad/s', 'zeta', 'dominant states')]
    for mode in mode_list:
        zeta = 'n/a' if math.isnan(mode.damping) else f'{mode.damping:.3f}'
        lines.append('  {:>10.4f} {:>10.4f} {:>10.4f} {:>8}  {}'.format(
            mode.eigenvalue.real, mode.eigenvalue.imag, mode.frequency, zeta,
            ', '.join(mode.dominant)))
    return lines


def _text(params_name, tr, trim_modes, hover_modes):
    deg = math.degrees
    col, lat, lon, ped = tr.controls
    lines = [
        f'trim: {params_name}, speed {tr.speed:.2f} m/s, heading {deg(tr.heading):.1f} deg, '
        f'airspeed {math.sqrt(sum(v * v for v in tr.airspeed_body)):.2f} m/s '
        f'({tr.iterations} Newton iterations, residual {tr.residual:.1e})',
        f'  collective          {deg(col):8.3f} deg',
        f'  lateral cyclic      {lat:8.4f} (normalised)',
        f'  longitudinal cyclic {lon:8.4f} (normalised)',
        f'  tail-rotor pitch    {deg(ped):8.3f} deg',
        f'  roll, pitch         {deg(tr.roll):8.3f}, {deg(tr.pitch):.3f} deg',
        f'  flapping a1, b1     {deg(tr.a1):8.3f}, {deg(tr.b1):.3f} deg',
        f'  main rotor          thrust {tr.thrust_main:.1f} N, torque {tr.torque_main:.2f} N m, '
        f'power {tr.power_main / 1e3:.3f} kW, C_T {tr.ct_main:.5f}',
        f'  tail rotor          thrust {tr.thrust_tail:.1f} N, power {tr.power_tail / 1e3:.3f} kW',
        f'  total power         {tr.power / 1e3:.3f} kW',
    ]
    if not tr.within_limits:
        lines.append('  WARNING: a trim control is outside its actuator range')
    if trim_modes is not None:
        lines += _mode_lines(f'modes at {tr.speed:.2f} m/s:', trim_modes)
    lines += _mode_lines('hover modes:', hover_modes)
    return '\n'.join(lines)


def trim_main(argv=None) -> int:
    """
    Run ``aff-sitl trim`` with ``argv`` (the arguments after ``trim``); return the exit code.

    Returns 0 on success, 2 on any error (one line on stderr).

    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ['trim']:
        argv = argv[1:]
    parser = _parser()
    try:
        if any(a in ('-h', '--help') for a in argv):
            parser.print_help()
            return 0
        args = parser.parse_args(argv)
        if not (math.isfinite(args.speed) and 0.0 <= args.speed <= 60.0):
            raise _ArgumentError(f'--speed must be in [0, 60] m/s, got {args.speed}')
        if not math.isfinite(args.heading):
            raise _ArgumentError(f'--heading must be finite, got {args.heading}')
        model = HelicopterModel(load_params(args.params))
        tr = trim(model, speed=args.speed, heading=math.radians(args.heading))
        hover = tr if args.speed == 0.0 else trim(model, speed=0.0,
                                                   heading=math.radians(args.heading))
        hover_modes = modes(linearize(model, hover)[0])
        trim_modes = None if hover is tr else modes(linearize(model, tr)[0])
    except _ArgumentError as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    except (ConfigError, TrimError, ValueError) as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    if args.json:
        out = tr.as_dict()
        out.pop('state')
        out['params'] = model.params.name
        out['controls_deg'] = {'collective': math.degrees(tr.controls[0]),
                               'pedal': math.degrees(tr.controls[3])}
        out.update(roll_deg=math.degrees(tr.roll), pitch_deg=math.degrees(tr.pitch),
                   a1_deg=math.degrees(tr.a1), b1_deg=math.degrees(tr.b1))
        out['hover_modes'] = [m.as_dict() for m in hover_modes]
        if trim_modes is not None:
            out['modes'] = [m.as_dict() for m in trim_modes]
        print(json.dumps(out, indent=2, allow_nan=False))
    else:
        print(_text(model.params.name, tr, trim_modes, hover_modes))
    return 0
