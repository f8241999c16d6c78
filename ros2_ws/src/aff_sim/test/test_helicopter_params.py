"""The helicopter model's parameter files (the trim CLI is tested in aff_bringup)."""

import pytest
import yaml

from aff_common.config import ConfigError
from aff_sim.helicopter import available_params, HelicopterParams, load_params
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

