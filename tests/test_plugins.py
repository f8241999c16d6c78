"""
Guidance laws as plug-ins (docs/plugins.md): the registry, the parameter section, a flight.

The example plug-in ``pd_range`` (examples/aff_pd_range, installed by ``make venv``) flies in
process (:func:`aff_bringup.engine.fly`, the nodes' own ticks) behind a leader on one long
straight leg, and its range offset is the theory's: a PD law on the range with no leader
feed-forward settles where its speed command ``k_p e`` equals the leader's speed, so
``e_ss = V_L / k_p``. An unknown law and a plug-in that fails to load are one ConfigError each.
"""

import importlib.metadata

import numpy as np
import pytest

from aff_bringup import engine, runconfig
from aff_bringup.campaign import spec
from aff_common import choices, plugins
from aff_common.choices import guidance_modes, PAPER_GUIDANCE_MODES
from aff_common.config import ConfigError
from aff_common.units import FT
from aff_guidance import guidance_node
from aff_pd_range.law import PdRangeParams
from aff_recording.summary import load_series, summarize

V_L = 30.0 * FT  # the leader's speed on the leg [m/s]
STRAIGHT = """segments:
  - {kind: rest, duration: 5}
  - {kind: accelerate, duration: 15, accel: 0.6096}   # 2 ft/s^2 to 30 ft/s at 20 s
  - {kind: straight, duration: 100}
"""
TOLERANCE_M = 0.01
"""How close the settled offset is to V_L / k_p [m]: the ideal sensors and the point mass
leave only the approach's decay, below 1 mm after 50 s on the leg at the default gains."""


@pytest.fixture
def straight(tmp_path):
    path = tmp_path / 'straight.yaml'
    path.write_text(STRAIGHT)
    return str(path)


def test_the_built_in_laws_and_the_example_are_registered():
    assert guidance_modes()[:3] == PAPER_GUIDANCE_MODES
    assert choices.GUIDANCE_MODES == guidance_modes()
    assert 'pd_range' in guidance_modes()
    assert plugins.guidance_law('adaptive').params_type is None
    law = plugins.guidance_law('pd_range')
    assert law.name == 'pd_range' and law.schema_fields == ('kp', 'kd', 'deriv_tau')


@pytest.mark.parametrize('kp, duration', [(None, 80.0), (0.25, 100.0)],
                         ids=['default_kp', 'kp_0.25'])
def test_pd_range_holds_the_theoretical_offset_on_a_straight_leg(straight, kp, duration):
    overrides = {'guidance': {'pd_range.kp': kp}} if kp is not None else None
    config = runconfig.resolve(guidance='pd_range', duration=duration, scenario=straight,
                               overrides=overrides)
    flight = engine.fly(config)
    series = load_series(flight.bag)
    t, err = series['t'], series['R'] - series['sig_R_com']
    gain = kp if kp is not None else 0.5  # PdRangeParams.kp's default
    settled = t >= duration - 10.0  # the last 10 s: 50 s and more on the leg
    assert np.all(np.abs(series['leader_speed'][settled] - V_L) < 1e-9)
    assert abs(float(np.mean(err[settled])) - V_L / gain) < TOLERANCE_M
    assert float(np.ptp(err[settled])) < TOLERANCE_M
    report = summarize(flight.bag)
    assert report['nn_vs_leader_los_velocity_rms_ftps'] is None  # no V_ad signal
    assert abs(report['final_range_m'] - (30.48 + V_L / gain)) < TOLERANCE_M


def test_an_unknown_law_is_a_config_error_naming_the_installed_ones():
    with pytest.raises(ConfigError) as raised:
        runconfig.resolve(guidance='pd_rnage', duration=5.0)
    message = str(raised.value)
    assert "'pd_rnage'" in message
    assert all(name in message for name in ('adaptive', 'proportional', 'acceleration',
                                            'pd_range'))
    with pytest.raises(ConfigError, match="guidance.mode: 'nope' is not allowed; choose one "
                                          'of: adaptive, proportional, acceleration'):
        runconfig.resolve(duration=5.0, overrides={'guidance': {'mode': 'nope'}})
    with pytest.raises(ConfigError, match="unknown guidance law 'nope'; installed: "
                                          'adaptive, proportional, acceleration, pd_range'):
        plugins.guidance_law('nope')


class _Dist:
    """What an entry point says of its distribution (a stand-in for a broken install)."""

    metadata = {'Name': 'aff-broken-law'}
    version = '0.3'


def _add_guidance_entry_points(monkeypatch, extra):
    """Make the guidance group hold ``extra`` entry points too (the others as installed)."""
    real = plugins._entry_points
    monkeypatch.setattr(plugins, '_entry_points', lambda group: real(group) + (
        extra if group == plugins.GROUP else ()))


@pytest.fixture
def broken_plugin(monkeypatch):
    """Install, for this test only, a law whose module does not import."""
    broken = importlib.metadata.EntryPoint('broken', 'aff_no_such_module.law:LAW',
                                           plugins.GROUP)
    broken = broken._for(_Dist())  # what importlib.metadata does for an installed one
    _add_guidance_entry_points(monkeypatch, (broken,))
    plugins.clear_cache()
    yield
    monkeypatch.undo()
    plugins.clear_cache()


def test_a_plugin_that_fails_to_load_is_a_config_error_naming_its_distribution(broken_plugin):
    assert 'broken' in guidance_modes()
    with pytest.raises(ConfigError) as raised:
        runconfig.resolve(guidance='broken', duration=5.0)
    message = str(raised.value)
    assert message.startswith("guidance law 'broken' (entry point aff_no_such_module.law:LAW "
                              'of distribution aff-broken-law 0.3): failed to load: '
                              "ModuleNotFoundError: No module named 'aff_no_such_module'")
    assert 'Traceback' not in message
    # A broken law that is not flown stops nothing.
    assert runconfig.resolve(duration=5.0).params['guidance'].get('mode') is None


class _NoFactory:
    """A law object without make_core (loaded by the entry points below)."""

    name = 'no_factory'
    params_type = None
    schema_fields = ()

    def params_from_config(self, mapping, units):
        return None


NO_FACTORY = _NoFactory()


class _BadField(_NoFactory):
    """A law whose schema names a field its dataclass does not have."""

    name = 'bad_field'
    params_type = PdRangeParams
    schema_fields = ('kp', 'ki')

    def make_core(self, params, guidance):
        raise AssertionError('not reached')


BAD_FIELD = _BadField()


@pytest.mark.parametrize('entries, name, message', [
    ([('no_factory', 'test_plugins:NO_FACTORY')], 'no_factory',
     "guidance law 'no_factory' (entry point test_plugins:NO_FACTORY of distribution "
     'aff-broken-law 0.3): does not provide make_core'),
    ([('bad_field', 'test_plugins:BAD_FIELD')], 'bad_field',
     "schema field 'ki' is not a field with a default of PdRangeParams"),
    ([('twice', 'aff_guidance.laws:ADAPTIVE'), ('twice', 'aff_guidance.laws:PROPORTIONAL')],
     'twice', "guidance law 'twice' is registered more than once (aff_guidance.laws:ADAPTIVE "
              'by distribution aff-broken-law 0.3; aff_guidance.laws:PROPORTIONAL by'),
    ([('other_name', 'aff_guidance.laws:ADAPTIVE')], 'other_name',
     "its name is 'adaptive', not its entry point's"),
], ids=['missing_member', 'unknown_schema_field', 'registered_twice', 'name_mismatch'])
def test_a_malformed_plugin_is_a_config_error(monkeypatch, entries, name, message):
    fakes = tuple(importlib.metadata.EntryPoint(n, v, plugins.GROUP)._for(_Dist())
                  for n, v in entries)
    _add_guidance_entry_points(monkeypatch, fakes)
    plugins.clear_cache()
    try:
        with pytest.raises(ConfigError) as raised:
            plugins.guidance_law(name)
        assert message in str(raised.value)
        assert name not in {p[:-1] for p in plugins.parameter_sections()}
    finally:
        monkeypatch.undo()
        plugins.clear_cache()


def test_the_law_parameters_are_a_section_of_the_guidance_node(tmp_path):
    names = {name: doc for name, _, doc in guidance_node.SCHEMA.declarations()}
    assert names['pd_range.kp'] == 'PD range keeping: gain on the range error [1/s]'
    # A parameter file: nested under the law's name, as rcl reads it.
    path = tmp_path / 'pd.yaml'
    path.write_text('guidance:\n  ros__parameters:\n    mode: pd_range\n    units: ft\n'
                    '    range_cmd: 80.0\n    pd_range:\n      kp: 0.4\n      kd: 0.2\n')
    config = runconfig.resolve(config_file=str(path), duration=5.0)
    params = guidance_node.build(config.params['guidance'], 50.0)
    assert params.mode == 'pd_range' and params.range_cmd == 80.0 * FT
    assert (params.law_params.kp, params.law_params.kd) == (0.4, 0.2)
    with pytest.raises(ConfigError, match=r'guidance.pd_range.kp: must be > 0.0, got -1.0'):
        runconfig.resolve(duration=5.0, overrides={'guidance': {'pd_range.kp': -1.0}})
    with pytest.raises(ConfigError, match="guidance: unknown key 'pd_range.kq'"):
        runconfig.resolve(duration=5.0, overrides={'guidance': {'pd_range.kq': 1.0}})
    with pytest.raises(ConfigError, match="vertical_mode: 'offset' wraps the built-in laws"):
        runconfig.resolve(guidance='pd_range', duration=5.0,
                          overrides={'guidance': {'vertical_mode': 'offset'}})


def test_a_campaign_factor_sets_the_law_parameter(tmp_path):
    path = tmp_path / 'pd.yaml'
    path.write_text('duration: 5\nfactors:\n  guidance: [adaptive, pd_range]\n'
                    '  guidance.pd_range.kp: [0.5, 0.25]\n')
    campaign = spec.load(str(path))
    spec.validate(campaign)
    built = {(run.guidance, run.factors['guidance.pd_range.kp']):
             guidance_node.build(run.resolve().params['guidance'], 50.0)
             for run in campaign.runs}
    assert len(built) == 4
    assert built['pd_range', 0.25].law_params.kp == 0.25
    assert built['adaptive', 0.25].law_params is None  # checked, not flown


def test_the_guidance_node_declares_and_flies_the_plugin_law():
    import rclpy
    from rclpy.parameter import Parameter

    from aff_common.ros.domain import DomainLease
    from aff_guidance.guidance_node import GuidanceNode
    from aff_pd_range.law import PdRangeGuidance

    lease = DomainLease()
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=lease.domain_id)
    try:
        node = GuidanceNode(context=context, namespace='/follower', parameter_overrides=[
            Parameter('mode', value='pd_range'), Parameter('pd_range.kp', value=0.8)])
        try:
            assert isinstance(node.tick.law, PdRangeGuidance)
            assert node.tick.law.pd.kp == 0.8 and node.tick.law.pd.kd == 0.5
            assert node.has_parameter('pd_range.deriv_tau')  # declared, unset: build's default
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        lease.release()


# --- LOS sensor models (aff_sitl.los_sensors): the example radar-like model -------------------

RADAR = {'model': 'radar', 'radar.range_noise_fraction': 0.02, 'radar.azimuth_noise_std': 0.01}


def test_the_radar_models_range_error_is_the_stated_fraction_of_the_range():
    """
    examples/aff_radar_los: (R_m - R) / R has mean 0 and std f, the LOS angle error std sigma.

    3001 guidance ticks of 60 s, each a fresh draw (no dropout): the sample std is within
    3 % of the stated figure (its own relative std is 1 / sqrt(2 n) = 1.3 %), the mean within
    4 standard errors of 0.
    """
    from aff_bringup.notebook import fly
    run = fly(duration=60.0, overrides={'los_sensor': RADAR})
    t = run.table
    relative = (t['sig_R'] - t['R']) / t['R']   # guidance's range against the truth
    angle = np.angle(np.exp(1j * (t['sig_lambda'] - t['lambda'])))
    n = relative.size
    assert n == 3001 and np.all(np.isfinite(relative))
    assert np.std(relative) == pytest.approx(0.02, rel=0.03)
    assert abs(np.mean(relative)) < 4 * 0.02 / np.sqrt(n)
    assert np.std(angle) == pytest.approx(0.01, rel=0.03)
    assert run.counters['los_sensor'] == {}
    # The standard model of the same seed is another sensor: the draws differ.
    standard = fly(duration=60.0, overrides={'los_sensor': {'preset': 'noisy'}})
    assert not np.array_equal(standard.table['sig_R'], t['sig_R'])


def test_los_sensor_models_come_from_the_registry_with_their_parameters():
    assert plugins.LOS_SENSORS.names()[:1] == ('standard',)
    assert 'radar' in plugins.LOS_SENSORS.names()
    with pytest.raises(ConfigError, match="los_sensor.model: unknown LOS sensor model 'sonar'; "
                                          "installed: standard, radar"):
        runconfig.resolve(overrides={'los_sensor': {'model': 'sonar'}})
    with pytest.raises(ConfigError, match='los_sensor.radar.range_noise_fraction'):
        runconfig.resolve(overrides={'los_sensor': {'model': 'radar',
                                                    'radar.range_noise_fraction': -0.1}})
    with pytest.raises(ConfigError, match='radar.nope'):
        runconfig.resolve(overrides={'los_sensor': {'radar.nope': 1.0}})


# --- plant models and autopilots (aff_sitl.plants, aff_sitl.autopilots) ----------------------

@pytest.fixture
def kinematic(monkeypatch):
    """Register, for this test only, tests/plugin_kinematic.py's plant and autopilot."""
    extra = {plugins.PLANT_GROUP: 'plugin_kinematic:PLANT',
             plugins.AUTOPILOT_GROUP: 'plugin_kinematic:AUTOPILOT'}
    real = plugins._entry_points
    monkeypatch.setattr(plugins, '_entry_points', lambda group: real(group) + (
        (importlib.metadata.EntryPoint('kinematic', extra[group], group),)
        if group in extra else ()))
    plugins.clear_cache()
    yield
    monkeypatch.undo()
    plugins.clear_cache()


def test_a_plug_in_plant_and_its_autopilot_fly_in_process(kinematic):
    """
    A plant model and its autopilot, registered as plug-ins, fly with no edit of the packages.

    The ``kinematic`` plant flies the commanded velocity at once: each step moves the follower
    by exactly the actuators' velocity times dt, and its autopilot's own parameter acts.
    """
    from aff_bringup import graph
    from aff_common.ros.conversions import state_from_odometry_cdr
    from aff_common.choices import plant_fidelities
    assert plant_fidelities() == ('point_mass', 'helicopter', 'kinematic')
    config = runconfig.resolve(plant='kinematic', duration=10.0)
    assert '/follower/rotor_state' not in graph.recorded_topics('kinematic')
    flight = engine.fly(config)
    odom = [state_from_odometry_cdr(d) for t, _, d in flight.bag.messages
            if t == '/follower/odom']
    assert len(odom) == 1001
    steps = np.diff([s.position_ned[:2] for s in odom], axis=0)
    velocity = np.array([s.velocity_ned[:2] for s in odom[1:]])
    np.testing.assert_allclose(steps, velocity * 0.01, atol=1e-12)   # no dynamics at all
    report = summarize(flight.bag)
    stiffer = summarize(engine.fly(runconfig.resolve(
        plant='kinematic', duration=10.0,
        overrides={'autopilot': {'kinematic.gain_scale': 3.0}})).bag)
    assert report['final_range_ft'] != stiffer['final_range_ft']
    with pytest.raises(ConfigError, match='autopilot.kinematic.gain_scale'):
        runconfig.resolve(plant='kinematic', overrides={
            'autopilot': {'kinematic.gain_scale': -1.0}})


def test_an_unknown_plant_names_the_installed_ones():
    with pytest.raises(ConfigError, match="--plant.value: 'boat' is not allowed; choose one of: "
                                          "point_mass, helicopter"):
        runconfig.resolve(plant='boat')
