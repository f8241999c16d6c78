"""Parameter files and the ``aff-sitl trim`` CLI of the helicopter model."""

import json
import math

import pytest
import yaml

from aff_common.config import ConfigError
from aff_sim.helicopter import available_params, HelicopterParams, load_params
from aff_bringup.trim_cli import trim_main
from aff_sim.helicopter.params import PARAMS_DIR


def _raw(name='rmax'):
    with open(f'{PARAMS_DIR}/{name}.yaml', encoding='utf-8') as stream:
        return yaml.safe_load(stream)


def test_shipped_sets_load_by_name_and_by_path():
    assert available_params() == ['rmax', 'xcell']
    rmax = load_params('rmax')
    assert isinstance(rmax, HelicopterParams) and rmax.name == 'rmax'
    assert rmax.main_rotor.solidity == pytest.approx(0.0613, abs=1e-4)     # §5.7
    assert rmax.tail_rotor.solidity == pytest.approx(0.187, abs=1e-3)
    assert load_params() == rmax                                          # the default
    assert load_params(f'{PARAMS_DIR}/xcell.yaml') == load_params('xcell')
    xcell = load_params('xcell')
    # Table 15.1 values carried over (docs/paper-notes.md §5.6/§5.9).
    assert (xcell.body.mass, xcell.main_rotor.radius, xcell.main_rotor.omega) == (8.2, 0.775,
                                                                                  167.0)
    assert xcell.main_rotor.flap_time_constant == pytest.approx(16 / (0.8 * 167), rel=1e-3)


def test_unknown_name_lists_the_choices():
    with pytest.raises(ConfigError, match="unknown parameter set 'gtmax'.*rmax, xcell"):
        load_params('gtmax')


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match='cannot read'):
        load_params(str(tmp_path / 'none.yaml'))


def _write(tmp_path, data):
    path = tmp_path / 'heli.yaml'
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_missing_key_is_named(tmp_path):
    data = _raw()
    del data['main_rotor']['hub_stiffness']
    with pytest.raises(ConfigError, match=r"main_rotor: missing key 'hub_stiffness'"):
        load_params(_write(tmp_path, data))
    data = _raw()
    del data['tail_rotor']
    with pytest.raises(ConfigError, match="missing key 'tail_rotor'"):
        load_params(_write(tmp_path, data))


def test_unknown_key_is_named(tmp_path):
    data = _raw()
    data['main_rotor']['flybar_gain'] = 0.3
    with pytest.raises(ConfigError, match="main_rotor: unknown key 'flybar_gain'"):
        load_params(_write(tmp_path, data))


@pytest.mark.parametrize('section,key,value,match', [
    ('body', 'mass', -80.0, 'body.mass: must be > 0'),
    ('main_rotor', 'rotation', 'clockwise', "'clockwise' is not allowed; choose one of: cw"),
    ('main_rotor', 'blades', 2.5, 'whole number'),
    ('main_rotor', 'chord', 'wide', 'expected a number'),
    ('vertical_fin', 'wash_fraction', 1.5, 'must be <= 1.0'),
    ('actuators', 'collective_min', 0.5, 'collective_min: must be <'),
    ('body', 'ixx', 100.0, 'triangle inequality'),
])
def test_bad_values_are_named(tmp_path, section, key, value, match):
    data = _raw()
    data[section][key] = value
    with pytest.raises(ConfigError, match=match):
        load_params(_write(tmp_path, data))


def test_not_a_mapping(tmp_path):
    path = tmp_path / 'list.yaml'
    path.write_text('- 1\n- 2\n')
    with pytest.raises(ConfigError, match='expected a mapping'):
        load_params(str(path))


# ------------------------------------------------------------------ CLI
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
