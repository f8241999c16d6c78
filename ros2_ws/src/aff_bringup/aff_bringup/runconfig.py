"""
Resolve and validate the configuration of a run before anything starts.

Layers, later ones winning: the schema defaults of each node, the user's ROS 2 parameter
file (``--config``: ``node: ros__parameters: {...}``, nested keys flattened with dots),
then the command-line flags. Every node's parameters are checked with the node's own
schema and ``build`` function, the same code the node runs, so a bad value is reported
here as one line naming the key, and the run never starts.
"""

import copy
import json
import os

import yaml

from aff_common.choices import guidance_modes, plant_fidelities, TIME_MODES
from aff_common.config import check_choice, ConfigError
from aff_common.plugins import AUTOPILOTS, PLANTS
from aff_common.ros.simnode import period_ns
from aff_common.topics import FOLLOWER_NS, GUIDANCE_COMMAND, LEADER_NS
from aff_sim.datalink import PRESETS as LINK_PRESETS

from . import graph

LINKS = graph.LINK_NODES


def _schemas():
    # Imported here: the node modules pull in rclpy and the message packages.
    from aff_autopilot import autopilot_node
    from aff_guidance import guidance_node
    from aff_sensors import ekf_node, los_sensor_node, navigation_node, sensors_node
    from aff_sim import downlink_node, leader_node, plant_node, uplink_node
    return {
        'downlink': (downlink_node.SCHEMA, lambda v, r: downlink_node.build(v)),
        'uplink': (uplink_node.SCHEMA, lambda v, r: uplink_node.build(v)),
        'plant': (plant_node.SCHEMA, lambda v, r: plant_node.build(v, r)),
        'leader': (leader_node.SCHEMA, lambda v, r: leader_node.build(v)),
        'los_sensor': (los_sensor_node.SCHEMA, lambda v, r: los_sensor_node.build(v)),
        'navigation': (navigation_node.SCHEMA, lambda v, r: navigation_node.build(v)),
        'sensors': (sensors_node.SCHEMA, lambda v, r: sensors_node.build(v)),
        'ekf': (ekf_node.SCHEMA, lambda v, r: ekf_node.build(v)),
        'guidance': (guidance_node.SCHEMA, lambda v, r: guidance_node.build(v, r)),
        'autopilot': (autopilot_node.SCHEMA, lambda v, r: autopilot_node.build(v)),
    }


def _flatten(mapping, prefix=''):
    flat = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = tuple(value) if isinstance(value, list) else value
    return flat


def read_yaml(path, what):
    """Return the content of the YAML file ``path``; ConfigError (naming ``what``) if bad."""
    if not os.path.isfile(path):
        raise ConfigError(f'{what}: no such file: {path}')
    try:
        with open(path, encoding='utf-8') as f:
            return yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f'{what} {path}: not a readable YAML file ({exc})') from None


def load_parameter_file(path):
    """
    Read a ROS 2 parameter file of overrides; return ``{node: {param: value}}``.

    A node is keyed by its name (``guidance``) or by its full name in the graph
    (``/follower/guidance``, as in the run's own ``params/`` files). Raises ConfigError for
    a missing or unreadable file, an unknown node name, a node given twice, or a node
    entry without ``ros__parameters``.
    """
    content = read_yaml(path, '--config') or {}
    if not isinstance(content, dict):
        raise ConfigError(f'--config {path}: expected a mapping of node names')
    specs = graph.NODES + graph.OPTIONAL_NODES
    full_names = {n.fqn.lstrip('/'): n.name for n in specs}
    overrides = {}
    for key, entry in content.items():
        node = str(key).lstrip('/')
        node = full_names.get(node, node)
        check_choice('--config', 'node name', node, [n.name for n in specs])
        if node in overrides:
            raise ConfigError(f'--config {path}: {key}: {node} is given twice')
        if not isinstance(entry, dict) or not isinstance(entry.get('ros__parameters'), dict):
            raise ConfigError(f'--config {path}: {node}: expected "ros__parameters:" mapping')
        if set(entry) != {'ros__parameters'}:
            raise ConfigError(f'--config {path}: {node}: only "ros__parameters" is allowed')
        overrides[node] = _flatten(entry['ros__parameters'])
    return overrides


class NoWindModel(ConfigError):
    """
    A wind or turbulence setting on the point-mass plant, which has no wind model.

    ``key`` is the parameter (``plant.wind.steady_ned`` or ``plant.wind.turbulence``) and
    ``value`` its value, so that a campaign can name the factor that set it.
    """

    def __init__(self, key, value):
        self.key, self.value = key, value
        super().__init__(
            f'{key} = {_shown(value)} on the point_mass plant: the point mass has no wind '
            'model (it flies in still air, aff_sim/point_mass.py); wind and turbulence act '
            'on the helicopter only (--plant helicopter)')


def _shown(value):
    return list(value) if isinstance(value, tuple) else value


def check_no_wind(plant):
    """
    Raise :class:`NoWindModel` if the point-mass plant's parameters ask for wind.

    A steady wind other than zero or turbulence switched on would be ignored by the point
    mass; calm settings (``[0, 0, 0]``, ``false``) are accepted.
    """
    steady = plant.get('wind.steady_ned', (0.0, 0.0, 0.0))
    if any(float(v) != 0.0 for v in steady):
        raise NoWindModel('plant.wind.steady_ned', steady)
    if plant.get('wind.turbulence', False):
        raise NoWindModel('plant.wind.turbulence', plant['wind.turbulence'])


class RunConfig:
    """
    The resolved parameters of every node of a run.

    Attributes
    ----------
    params : dict
        ``{node: {param: value}}``, exactly what goes into each node's parameter file.
    rates : dict
        ``{node: rate [Hz]}``.
    nodes : list of graph.NodeSpec
        The graph of this run (:func:`aff_bringup.graph.navigation_nodes`).
    navigation : str
        ``truth`` or ``ekf``.
    duration : float
        Simulated time [s].
    placed : list of (graph.NodeSpec, dict)
        Every node of the run's graph with its parameters: the nodes of ``nodes`` with
        ``params`` by name, or, in a formation, each follower's chain with its own
        (:mod:`aff_bringup.formation`; ``params`` is then the first follower's).
    formation : aff_bringup.formation.Formation or None
    namespaces : list of str
        The followers' vehicle namespaces (``['/follower']`` without a formation).

    """

    def __init__(self, params, rates, time_mode, seed, nodes=None, navigation='truth',
                 placed=None, formation=None):
        self.params = params
        self.nodes = list(graph.NODES if nodes is None else nodes)
        self.placed = placed or [(node, params[node.name]) for node in self.nodes]
        self.formation = formation
        self.namespaces = formation.namespaces if formation else [FOLLOWER_NS]
        self.navigation = navigation
        self.fidelity = params['plant'].get('fidelity', 'point_mass')
        self.rates = rates
        self.time_mode = time_mode
        self.seed = seed
        self.duration = params['plant'].get('duration', 200.0)

    def recorded_metadata(self):
        """
        Return the MCAP metadata records a run's bag keeps of its configuration.

        ``config``: every node's parameters (JSON, by node key); ``formation``, for several
        followers: topology, namespaces and targets. The summary reads them back.
        """
        metadata = {'config': {node.key: json.dumps(values) for node, values in self.placed}}
        if self.formation:
            f = self.formation
            metadata['formation'] = {'topology': f.topology,
                                     'namespaces': json.dumps(f.namespaces),
                                     'targets': json.dumps(f.targets)}
        return metadata


def resolve(config_file=None, scenario=None, plant=None, guidance=None, time_mode='lockstep',
            duration=None, seed=0, realtime_factor=None, navigation='truth', sensors=None,
            datalink=None, overrides=None, formation=None):
    """
    Build and validate a RunConfig; raises ConfigError with a one-line message.

    ``navigation`` (``truth`` | ``ekf``) chooses the navigation chain; ``sensors`` is the
    sensor preset of ``ekf`` (default ``ideal``), given to both the sensors and the filter,
    and so is every sensor figure a parameter file gives the sensors node. ``datalink`` is
    the link preset of both directions (default ``ideal``). ``overrides`` (``{node: {param:
    value}}``, flattened keys as in a parameter file) applies over ``config_file`` and under
    the flags: the campaign's ``node.param`` factors. ``formation`` (a
    :class:`aff_bringup.formation.Formation`) makes each of its followers a chain of these
    nodes with these parameters, but for its start, commanded range, range filter (``tau``),
    bearing offset, seeds and one clock source.
    """
    check_choice('--mode', 'value', time_mode, TIME_MODES)
    check_choice('--navigation', 'value', navigation, graph.NAVIGATIONS)
    nodes = graph.navigation_nodes(navigation)
    names = [n.name for n in nodes]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f'--seed: expected a whole number >= 0, got {seed!r}')
    given = load_parameter_file(config_file) if config_file else {}
    for name in given:
        if name not in names:
            raise ConfigError(f'--config: node {name!r} is not in the graph of --navigation '
                              f'{navigation}: {", ".join(names)}')
    for node, values in (overrides or {}).items():  # a campaign's, over the file's
        check_choice('campaign', 'node name', node, names)
        given[node] = {**given.get(node, {}), **values}
    params = {name: copy.deepcopy(given.get(name, {})) for name in names}
    if scenario is not None:
        params['leader']['scenario'] = scenario
    if plant is not None:
        params['plant']['fidelity'] = check_choice('--plant', 'value', plant,
                                                   plant_fidelities())
    if guidance is not None:
        params['guidance']['mode'] = check_choice('--guidance', 'value', guidance,
                                                  guidance_modes())
    if datalink is not None:  # both directions; a parameter file can still set either
        check_choice('--datalink', 'value', datalink, tuple(LINK_PRESETS))
        for link in LINKS:
            params[link].setdefault('preset', datalink)
    for link in LINKS:  # a link's rate is the guidance rate unless set (ideal: today's timing)
        params[link].setdefault('rate_hz', params['guidance'].get(
            'rate_hz', graph.producer_of(GUIDANCE_COMMAND).default_rate_hz))
    if duration is not None:
        params['plant']['duration'] = float(duration)
    if realtime_factor is not None:
        params['plant']['realtime_factor'] = float(realtime_factor)
    # The autopilot's law and inversion model follow the plant unless the file says more.
    fidelity = params['plant'].get('fidelity', 'point_mass')
    params['autopilot'].setdefault('fidelity', fidelity)
    if 'helicopter_params' in params['plant']:
        params['autopilot'].setdefault('helicopter_params', params['plant']['helicopter_params'])
    if params['autopilot']['fidelity'] != fidelity:
        raise ConfigError(f'autopilot.fidelity: {params["autopilot"]["fidelity"]!r} cannot fly '
                          f'the {fidelity!r} plant; leave it unset or set {fidelity!r}')
    # What a run of this plant starts from (the helicopter: the paper's JK loop gains and
    # guidance's speed pre-filter); a parameter file can override them.
    check_choice('plant', 'fidelity', fidelity, plant_fidelities())
    for node, defaults in AUTOPILOTS.get(fidelity, 'plant.fidelity').run_defaults.items():
        for key, value in defaults.items():
            params[node].setdefault(key, value)
    params['los_sensor'].setdefault('seed', 2 * seed + 1)
    if navigation == 'truth':
        params['navigation'].setdefault('seed', 2 * seed + 2)
    else:
        if sensors is not None:
            params['sensors']['preset'] = sensors
        params['sensors'].setdefault('seed', 2 * seed + 2)
        params['ekf'].setdefault('seed', 2 * seed + 2 + 1_000_000)
        # The filter is matched to its sensors: the same preset and figures.
        for key, value in params['sensors'].items():
            if key not in ('seed', 'rate_hz', 'time_mode', 'expected_subscribers',
                           'use_sim_time'):
                params['ekf'].setdefault('sensors.' + key, value)
    params['downlink'].setdefault('seed', 2 * seed + 1001)
    params['uplink'].setdefault('seed', 2 * seed + 1002)

    rates = {}
    for node in nodes:
        rate = params[node.name].get('rate_hz', node.default_rate_hz)
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not rate > 0:
            raise ConfigError(f'{node.name}.rate_hz: must be a number > 0, got {rate!r}')
        period_ns(rate)
        rates[node.name] = float(rate)
    for problem in graph.rate_conflicts(rates, nodes):
        raise ConfigError(problem)
    if navigation == 'ekf' and rates['ekf'] != rates['sensors']:
        raise ConfigError(f'ekf.rate_hz = {rates["ekf"]:g} Hz: the filter integrates every '
                          f'IMU sample, so it must be the sensors rate, {rates["sensors"]:g} Hz')

    for node in nodes:
        p = params[node.name]
        p['rate_hz'] = rates[node.name]
        p['time_mode'] = time_mode
        p['use_sim_time'] = time_mode == 'realtime'
        p['expected_subscribers'] = graph.expected_subscribers(node, nodes)
    params['guidance']['los_rate_hz'] = rates['los_sensor']
    params['los_sensor']['nav_rate_hz'] = rates['downlink']
    params['uplink']['tx_rate_hz'] = rates['guidance']
    params['downlink']['tx_rate_hz'] = rates['navigation' if navigation == 'truth' else 'ekf']
    params['downlink']['rate_command_rate_hz'] = rates['autopilot']
    params['autopilot']['command_rate_hz'] = rates['uplink']

    schemas = _schemas()
    for name, values in params.items():
        schema, build = schemas[name]
        schema.check_keys(values)
        build(values, rates[name])
    if not PLANTS.get(fidelity, 'plant.fidelity').wind:  # after the checks: well-formed values
        check_no_wind(params['plant'])
    if formation is None:
        return RunConfig(params, rates, time_mode, seed, nodes, navigation)
    return _formation_config(params, rates, time_mode, seed, nodes, navigation, formation,
                             schemas)


def _formation_config(params, rates, time_mode, seed, nodes, navigation, formation, schemas):
    """Return the RunConfig of ``formation``: the validated ``params`` per follower."""
    from .formation import follower_params
    specs = graph.formation_nodes(formation.count, formation.topology, navigation)
    units_ft = params['guidance'].get('units') == 'ft'
    placed = []
    for spec in specs:
        if spec.vehicle == LEADER_NS:
            index, values = None, dict(params[spec.name])
        else:
            index = formation.namespaces.index(spec.vehicle)
            values = follower_params(params[spec.name], spec, index,
                                     formation.followers[index], units_ft)
        values['expected_subscribers'] = graph.expected_subscribers(spec, specs)
        if index is not None:
            schema, build = schemas[spec.name]
            schema.check_keys(values)
            try:
                build(values, rates[spec.name])
            except ConfigError as exc:
                raise ConfigError(f'--formation {spec.vehicle}: {exc}') from None
        placed.append((spec, values))
    first = {spec.name: values for spec, values in placed
             if spec.vehicle in (LEADER_NS, formation.namespaces[0])}
    return RunConfig(first, rates, time_mode, seed, nodes, navigation, placed, formation)
