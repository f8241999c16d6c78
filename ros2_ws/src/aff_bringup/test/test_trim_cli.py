"""The ``aff-sitl trim`` command: trim and hover modes of the helicopter model."""

import json
import math

import pytest

from aff_bringup.trim_cli import trim_main


def test_cli_text(capsys):
    assert trim_main(['--plant', 'helicopter', '--params', 'rmax', '--speed', '0']) == 0
    out = capsys.readouterr().out
    assert 'collective' in out and 'deg' in out and 'kW' in out and 'hover modes' in out
    line = next(s for s in out.splitlines() if s.strip().startswith('collective'))
    assert float(line.split()[1]) == pytest.approx(8.52, abs=0.05)


def test_cli_json_forward_flight(capsys):
    assert trim_main(['--params', 'xcell', '--speed', '5', '--heading', '90', '--json']) == 0
    text = capsys.readouterr().out
    assert 'NaN' not in text and 'Infinity' not in text       # strict JSON
    out = json.loads(text)
    assert out['params'] == 'xcell' and out['speed'] == 5.0
    assert out['heading'] == pytest.approx(math.pi / 2)
    assert set(out['controls']) == {'collective', 'lateral_cyclic', 'longitudinal_cyclic',
                                    'pedal'}
    assert out['hover_modes'] and out['modes']
    flap = max(out['hover_modes'], key=lambda m: m['frequency'])
    assert flap['frequency'] == pytest.approx(20.2, abs=0.3)     # X-Cell sqrt(L_b = 405)


@pytest.mark.parametrize('argv,match', [
    (['--params', 'nope'], "unknown parameter set 'nope'"),
    (['--speed', 'fast'], "invalid float value: 'fast'"),
    (['--speed', '-3'], '--speed must be in'),
    (['--plant', 'point_mass'], "invalid choice: 'point_mass'"),
    (['--bogus'], 'unrecognized arguments'),
    (['--speed', '60'], 'trim: no convergence at speed 60.0 m/s'),   # beyond the R-Max's power
])
def test_cli_errors_are_one_line_and_return_2(capsys, argv, match):
    assert trim_main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('aff-sitl trim: error:')
    assert match in lines[0]


def test_cli_accepts_the_subcommand_word(capsys):
    assert trim_main(['trim', '--speed', '0', '--json']) == 0
    assert json.loads(capsys.readouterr().out)['speed'] == 0.0
