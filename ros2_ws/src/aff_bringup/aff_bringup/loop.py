"""
The study API over the in-process engine: the graph's closed loop, flown, as time histories.

:func:`fly_formation` and :func:`fly_followers` turn the cores' parameter objects (a
:class:`~aff_guidance.params.GuidanceParams`, a :class:`~aff_sensors.los_sensor.LosSensorParams`,
...) into the run configuration ``aff-sitl run`` would resolve (every node's parameters, as its
``SCHEMA`` declares them), fly it with :func:`aff_bringup.engine.fly` (every node's own tick on
the lockstep schedule, the same CDR bytes as the graph) and read the flight back as a
:class:`LoopResult`. So nothing of a node's behaviour is written here: the in-process loop flies
what the graph flies, bit for bit (the wire conversions, the camera's field of view, the holds
and fall-backs), and a run of ``duration`` D holds the ticks up to t = D inclusive, as a graph
run's bag does.

The translation of a parameter object is checked: the node's own ``build`` of the values must
give the object back, field by field (ValueError naming the field otherwise), so a study never
flies other values than it passed.

:func:`fly_autopilot` is a study harness outside the graph: a Johnson-Kannan autopilot flying
the helicopter plant on a command source, with the navigation node's tick in between.

Frames and units: NED [m], [m/s], headings [rad, from North, clockwise].
"""

import bisect
import dataclasses
import importlib
import math

import numpy as np

from aff_common.frames import quat_to_euler
from aff_common.lockstep import NS_PER_S, period_ns
from aff_common.los import leader_los_velocity
from aff_common.units import FT

from . import engine, graph


@dataclasses.dataclass
class LoopResult:
    """
    Time histories of one in-process run (SI, NED).

    Series on the exchange ticks ``t`` (plant, navigation and autopilot tick together), then on
    the guidance ticks ``t_guidance`` (empty without guidance).

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Exchange ticks [s].
    follower_position, follower_velocity : numpy.ndarray, shape (N, 3)
        Follower truth at t [m], [m/s; NED].
    follower_euler : numpy.ndarray, shape (N, 3)
        Follower roll, pitch, heading at t [rad; ZYX].
    follower_rates : numpy.ndarray, shape (N, 3)
        Follower body rates at t [rad/s; FRD].
    channels : tuple of str
        The actuator channels of the fidelity.
    actuators : numpy.ndarray, shape (N, len(channels))
        Autopilot output applied over [t, t + period) (point mass: [m/s], [m/s], [rad];
        helicopter: collective [rad], cyclics [-1..1], pedal [rad]).
    position_cmd, velocity_cmd : numpy.ndarray, shape (N, 3)
        The trajectory command the autopilot flew at t [m], [m/s; NED] (after its holds and
        fall-back; as it arrived over the wire).
    heading_cmd : numpy.ndarray, shape (N,)
        Its heading [rad].
    autopilot : dict of str to numpy.ndarray
        The Johnson-Kannan autopilot's ``signals`` stacked over t ((N,) or (N, k); empty for
        the point-mass tracker).
    t_guidance : numpy.ndarray, shape (M,)
        Guidance ticks [s].
    leader_position, leader_velocity : numpy.ndarray, shape (M, 3)
        Leader truth [m], [m/s; NED].
    leader_speed, leader_heading : numpy.ndarray, shape (M,)
        Leader horizontal speed [m/s] and heading [rad].
    range : numpy.ndarray, shape (M,)
        True horizontal range follower to leader [m].
    true_los_velocity : numpy.ndarray, shape (M,)
        The leader's velocity along the true LOS, ``V_L cos(psi_L - lambda_A)`` [m/s] (the
        NN's target, Fig. 11).
    los_range, los_azimuth : numpy.ndarray, shape (M,)
        The LOS measurement guidance used (NaN when dropped) [m], [rad].
    range_cmd : numpy.ndarray, shape (M,)
        Commanded range R_com [m].
    V_ad : numpy.ndarray, shape (M,)
        The guidance NN's output (velocity laws [m/s], acceleration law [m/s^2]).
    guidance_position_cmd, guidance_velocity_cmd, guidance_accel_cmd : numpy.ndarray, (M, 2)
        Guidance output [m], [m/s], [m/s^2; North, East] (NaN where it fell back).
    guidance_heading_cmd : numpy.ndarray, shape (M,)
        Guidance heading command (unwrapped lambda_A) [rad].
    guidance : dict of str to numpy.ndarray, shape (M,)
        Every signal of the guidance node's state (NaN where a tick did not report it), SI.

    """

    t: np.ndarray
    follower_position: np.ndarray
    follower_velocity: np.ndarray
    follower_euler: np.ndarray
    follower_rates: np.ndarray
    channels: tuple
    actuators: np.ndarray
    position_cmd: np.ndarray
    velocity_cmd: np.ndarray
    heading_cmd: np.ndarray
    autopilot: dict
    t_guidance: np.ndarray
    leader_position: np.ndarray
    leader_velocity: np.ndarray
    leader_speed: np.ndarray
    leader_heading: np.ndarray
    range: np.ndarray
    true_los_velocity: np.ndarray
    los_range: np.ndarray
    los_azimuth: np.ndarray
    range_cmd: np.ndarray
    V_ad: np.ndarray
    guidance_position_cmd: np.ndarray
    guidance_velocity_cmd: np.ndarray
    guidance_accel_cmd: np.ndarray
    guidance_heading_cmd: np.ndarray
    guidance: dict

    def window(self, t0, t1=np.inf):
        """Return a boolean mask of the exchange ticks with ``t0 <= t < t1``."""
        return (self.t >= t0) & (self.t < t1)

    def at_guidance_ticks(self, series):
        """Return the rows of an exchange-tick ``series`` at the guidance ticks."""
        return series[np.searchsorted(self.t, self.t_guidance)]


@dataclasses.dataclass(frozen=True)
class LoopFollower:
    """
    One follower of :func:`fly_followers`: its start, its guidance and its seeds.

    Attributes
    ----------
    position_ne : tuple of float
        Start [m; North, East].
    heading : float
        Start heading [rad, from North, clockwise].
    guidance : aff_guidance.params.GuidanceParams or None
        Its guidance law (range command, bearing offset); default the paper's adaptive law
        (with the helicopter's speed pre-filter, aff_autopilot.jk_autopilot.GUIDANCE_LOOP).
    los_seed, nav_seed : int
        Seeds of its LOS sensor and navigation noise.
    altitude : float or None
        Helicopter: its start height [m] (None: the run's ``altitude``).

    """

    position_ne: tuple = (-200.0 * FT, 0.0)
    heading: float = 0.0
    guidance: object = None
    los_seed: int = 1
    nav_seed: int = 2
    altitude: float = None


# --- parameter objects -> node parameters -------------------------------------------------

def dataclass_values(obj, prefix='', skip=()):
    """
    Return ``{prefix + field: value}`` of the dataclass ``obj``, as a parameter file holds them.

    Fields in ``skip`` and fields that are None are left out; a whole number (or a numpy
    scalar) in a field whose default is a float becomes a float, as the node declares it;
    tuples are kept.
    """
    values = {}
    for field in dataclasses.fields(obj):
        value = getattr(obj, field.name)
        if field.name in skip or value is None:
            continue
        if isinstance(value, np.generic):
            value = value.item()
        if (isinstance(field.default, float) and isinstance(value, (int, float))
                and not isinstance(value, bool)):
            value = float(value)
        values[prefix + field.name] = value
    return values


# Which part of each node's build() answer is the object of a parameter section.
_BUILT = {
    ('plant', 'point_mass.'): lambda m, v, rate: m.build(v, rate).point_mass,
    ('plant', 'wind.'): lambda m, v, rate: m.build(v, rate).wind,
    ('autopilot', ''): lambda m, v, rate: m.build(v)[1],
    ('autopilot', 'jk.'): lambda m, v, rate: m.build(v)[2],
    ('guidance', ''): lambda m, v, rate: m.build(v, rate),
    ('los_sensor', ''): lambda m, v, rate: m.build(v)[0],
    ('navigation', ''): lambda m, v, rate: m.build(v)[0],
}


def _module(node):
    """Return the module of the graph's node ``node`` (its SCHEMA, build and bind)."""
    return importlib.import_module(next(n.module for n in graph.NODES if n.name == node))


def _check_flown_as_given(spec, values, rate_hz, prefix, given):
    """
    Raise ValueError if the node's build of ``values`` does not give back ``given``.

    ``given`` is the parameter object of section ``prefix`` of the node ``spec``; ``values``
    its parameters in the run (as the engine hands them to the node). The fields the schema
    skips (the guidance's ``rate_hz``: the node's own rate) are not compared.
    """
    module = importlib.import_module(spec.module)
    schema = module.SCHEMA
    built = _BUILT[spec.name, prefix](module, schema.declared_values(values), rate_hz)
    for field in schema.section_fields(prefix):
        want, got = getattr(given, field.name), getattr(built, field.name)
        if want is not None and not _same(want, got):
            raise ValueError(f'{spec.key}.{prefix}{field.name}: {want!r} would be flown as '
                             f'{got!r} (the node builds its parameters otherwise)')


def _same(a, b):
    """Return whether two parameter values are equal (sequences element-wise, NaN equal)."""
    if isinstance(a, (tuple, list, np.ndarray)) or isinstance(b, (tuple, list, np.ndarray)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b or (a != a and b != b)


def _leader_values(scenario, position_ned, heading):
    """
    Return the leader node's parameters: scenario, start [m; NED] and heading [rad].

    ``scenario`` is a name or a path (the node's own value), an aff_sim.leader.Scenario equal
    to a built-in one (its name is given), or None (the paper box).
    """
    from aff_sim.leader import SCENARIOS
    if scenario is not None and not isinstance(scenario, str):
        name = next((name for name, make in SCENARIOS.items() if make() == scenario), None)
        if name is None:
            raise ValueError(f'scenario: {scenario!r} is none of the built-in scenarios '
                             f'({", ".join(SCENARIOS)}); the leader node takes a name or the '
                             f'path of a scenario file: pass that')
        scenario = name
    north, east, down = (float(x) for x in position_ned)
    if down != 0.0:
        raise ValueError(f'leader_position_ned: Down {down!r} m: the leader node starts at '
                         f"Down 0 (a scenario's altitude sets its height)")
    return {'scenario': scenario or 'paper_box', 'initial_north': north, 'initial_east': east,
            'initial_heading_deg': math.degrees(heading)}


def _shared_sections(los, navigation, point_mass, tracker, wind, jk):
    """Return ``[(node, prefix, object)]`` of the parameter objects every follower shares."""
    return [(node, prefix, obj) for node, prefix, obj in (
        ('plant', 'point_mass.', point_mass), ('plant', 'wind.', wind),
        ('autopilot', '', tracker), ('autopilot', 'jk.', jk), ('los_sensor', '', los),
        ('navigation', '', navigation)) if obj is not None]


def _section_values(node, prefix, obj):
    """Return the parameters of ``obj`` as section ``prefix`` of ``node``'s schema has them."""
    return dataclass_values(obj, prefix, _module(node).SCHEMA.skip)


def _own_values(follower, altitude):
    """Return ``{node: {param: value}}`` of one follower's start, seeds and guidance."""
    north, east = follower.position_ne
    own = {'plant': {'initial_north': float(north), 'initial_east': float(east),
                     'initial_heading_deg': math.degrees(follower.heading),
                     'initial_altitude': float(altitude if follower.altitude is None
                                               else follower.altitude)},
           'los_sensor': {'seed': follower.los_seed},
           'navigation': {'seed': follower.nav_seed},
           'guidance': {'units': 'si'}}
    if follower.guidance is not None:
        own['guidance'].update(_section_values('guidance', '', follower.guidance))
    return own


def _merged(*layers):
    """Return ``{node: {param: value}}`` of the layers, later ones winning."""
    merged = {}
    for layer in layers:
        for node, values in layer.items():
            merged.setdefault(node, {}).update(values)
    return merged


def _formation_config(base, followers, own, topology):
    """
    Return the RunConfig of several followers: ``base`` (resolved) with each one's own values.

    As the graph places a formation (:func:`aff_bringup.runconfig.resolve` with a formation
    file): each follower's chain in its namespace, one clock source, the datalinks' seeds
    spaced by :data:`aff_bringup.formation.SEED_STRIDE`; its start, guidance and sensor seeds
    are its own.
    """
    from . import formation, runconfig
    specs = graph.formation_nodes(len(followers), topology)
    namespaces = graph.follower_namespaces(len(followers))
    placed = []
    for spec in specs:
        values = dict(base.params[spec.name])
        if spec.vehicle != graph.LEADER_NS:
            k = namespaces.index(spec.vehicle)
            values.update(own[k].get(spec.name, {}))
            if spec.name == 'plant' and k:
                values['publish_clock'] = False
            if spec.name in graph.LINK_NODES:
                values['seed'] += formation.SEED_STRIDE * k
        values['expected_subscribers'] = graph.expected_subscribers(spec, specs)
        placed.append((spec, values))
    entries = tuple(formation.FollowerEntry(float(f.position_ne[0]), float(f.position_ne[1]),
                                            math.degrees(f.heading), f.altitude)
                    for f in followers)
    first = {spec.name: values for spec, values in placed
             if spec.vehicle in (graph.LEADER_NS, namespaces[0])}
    return runconfig.RunConfig(first, base.rates, base.time_mode, base.seed, base.nodes,
                               base.navigation, placed,
                               formation.Formation(topology, entries))


# --- the flight, read back ------------------------------------------------------------------

def fly_formation(fidelity='point_mass', duration=200.0, *, rates=None, guidance=None,
                  los=None, navigation=None, los_seed=1, nav_seed=2, scenario=None,
                  leader_position_ned=(0.0, 0.0, 0.0), leader_heading=0.0,
                  follower_position_ne=(-200.0 * FT, 0.0), follower_heading=0.0,
                  point_mass=None, tracker=None, helicopter_params='rmax', wind=None,
                  altitude=20.0, jk=None):
    """
    Fly the paper's formation loop (the graph's nodes and schedule) and return its histories.

    Parameters
    ----------
    fidelity : {'point_mass', 'helicopter'}
        Plant and autopilot: the point mass with its tracker, or the 6-DOF helicopter with the
        Johnson-Kannan autopilot (hover trim at the start).
    duration : float
        Simulated time [s]: the ticks from 0 to ``duration`` inclusive (as a graph run's bag).
    rates : dict of str to float, optional
        Node rates [Hz] by node name (a RunConfig's ``rates``); the graph's defaults otherwise
        (the datalinks at the guidance rate unless given).
    guidance : aff_guidance.params.GuidanceParams, optional
        Guidance law and mode (default: the paper's adaptive law, with the helicopter's
        speed pre-filter, aff_autopilot.jk_autopilot.GUIDANCE_LOOP). Its ``rate_hz`` is replaced
        by the guidance node's rate, as the node does. ``vertical_mode='offset'`` flies the
        three-dimensional law (docs/guidance-3d.md); the point mass cannot climb.
    los, navigation : LosSensorParams, NavigationParams, optional
        Sensor noise (default ideal).
    los_seed, nav_seed : int
        Seeds of the sensor streams (the nodes' defaults).
    scenario : str or aff_sim.leader.Scenario, optional
        Leader scenario: a name of :data:`aff_sim.leader.SCENARIOS`, a scenario file's path or
        a built-in scenario (default :func:`aff_sim.leader.paper_box`).
    leader_position_ned : array_like, shape (3,)
        Leader start [m; NED] (Down 0: the scenario's altitude sets the height).
    follower_position_ne : array_like, shape (2,)
        Follower start [m; North, East].
    leader_heading, follower_heading : float
        Initial headings [rad, from North, clockwise] (the nodes take degrees: the heading
        flown is ``radians(degrees(heading))``, equal to the last digit).
    point_mass, tracker : PointMassParams, TrackerParams, optional
        Point-mass plant (its altitude sets the height) and autopilot.
    helicopter_params : str
        Helicopter parameter set (plant and the autopilot's inversion model).
    wind : aff_sim.helicopter.WindParams, optional
        Helicopter: wind and turbulence (default calm).
    altitude : float
        Helicopter: initial height above the origin [m].
    jk : aff_autopilot.jk_autopilot.JkParams, optional
        Helicopter autopilot (default the graph's: ``JkParams`` with ``PAPER_LOOP``).

    Returns
    -------
    LoopResult

    Raises
    ------
    ValueError
        A parameter the graph refuses (aff_common.config.ConfigError: rates that do not fit
        the lockstep schedule, :func:`aff_bringup.graph.rate_conflicts`; wind on the point
        mass), a scenario the leader node cannot be given, or a parameter object the node
        would build otherwise (naming the field).
    aff_sim.plant_backends.PlantModelDiverged
        If the helicopter diverges.

    """
    follower = LoopFollower(follower_position_ne, follower_heading, guidance, los_seed,
                            nav_seed)
    return _fly([follower], fidelity, duration, 'string',
                _leader_values(scenario, leader_position_ned, leader_heading), rates=rates,
                los=los, navigation=navigation, point_mass=point_mass, tracker=tracker,
                helicopter_params=helicopter_params, wind=wind, altitude=altitude, jk=jk)[0]


def fly_followers(followers, fidelity='point_mass', duration=200.0, *, topology='string',
                  rates=None, los=None, navigation=None, leader=None, point_mass=None,
                  tracker=None, helicopter_params='rmax', wind=None, altitude=20.0, jk=None):
    """
    Fly a formation (the graph of :func:`aff_bringup.graph.formation_nodes`) in process.

    ``followers`` is a list of :class:`LoopFollower`, in namespace order; ``topology``
    (``string`` | ``leader``) says whom each LOS sensor measures; ``leader`` is the
    :class:`aff_sim.leader.LeaderTrajectory` (default: the paper box from the origin). The
    other arguments are those of :func:`fly_formation`, shared by every follower. One
    follower is :func:`fly_formation` itself (the run ``aff-sitl run`` resolves).

    Returns
    -------
    list of LoopResult
        One per follower. Its ``leader_*``, ``range`` and ``true_los_velocity`` series are
        those of its *target* (the vehicle its LOS sensor measures: the leader, or in a
        string the follower ahead; a follower's ``leader_speed`` is its horizontal speed).

    """
    leader = (_leader_values(None, (0.0, 0.0, 0.0), 0.0) if leader is None else
              _leader_values(leader.scenario, leader.position_ned, leader.heading))
    return _fly(followers, fidelity, duration, topology, leader, rates=rates, los=los,
                navigation=navigation, point_mass=point_mass, tracker=tracker,
                helicopter_params=helicopter_params, wind=wind, altitude=altitude, jk=jk)


def _fly(followers, fidelity, duration, topology, leader, *, rates, los, navigation,
         point_mass, tracker, helicopter_params, wind, altitude, jk):
    """Fly ``followers`` behind the leader node's parameters ``leader``; a LoopResult each."""
    from . import runconfig
    shared = _shared_sections(los, navigation, point_mass, tracker, wind, jk)
    overrides = _merged(
        {'leader': leader, 'plant': {'helicopter_params': helicopter_params}},
        *({node: _section_values(node, prefix, obj)} for node, prefix, obj in shared),
        {node: {'rate_hz': float(rate)} for node, rate in (rates or {}).items()})
    own = [_own_values(f, altitude) for f in followers]
    if len(followers) == 1:
        config = runconfig.resolve(plant=fidelity, duration=duration,
                                   overrides=_merged(overrides, own[0]))
    else:
        config = _formation_config(runconfig.resolve(plant=fidelity, duration=duration,
                                                     overrides=overrides),
                                   followers, own, topology)
    placed = {(spec.vehicle, spec.name): (spec, values) for spec, values in config.placed}
    for namespace, follower in zip(config.namespaces, followers):
        given = shared + ([('guidance', '', follower.guidance)] if follower.guidance else [])
        for node, prefix, obj in given:
            spec, values = placed[namespace, node]
            _check_flown_as_given(spec, values, config.rates[node], prefix, obj)

    records = {namespace: _Record() for namespace in config.namespaces}
    observe = {}
    for namespace, record in records.items():
        observe[placed[namespace, 'autopilot'][0].key] = record.autopilot
        observe[placed[namespace, 'guidance'][0].key] = record.guidance
    flight = engine.fly(config, observe=observe)
    targets = graph.formation_targets(len(followers), topology)
    states = _odometry(flight.bag, {f'{v}/odom' for v in config.namespaces + targets})
    return [records[namespace].result(states[namespace + '/odom'], states[target + '/odom'],
                                      fidelity)
            for namespace, target in zip(config.namespaces, targets)]


def _odometry(bag, topics):
    """Return ``{topic: {stamp [ns]: VehicleState}}`` of the odometry ``topics`` in ``bag``."""
    from aff_common.ros.conversions import state_from_odometry_cdr
    states = {topic: {} for topic in topics}
    for topic, stamp, data in bag.messages:
        if topic in states:
            states[topic][stamp] = state_from_odometry_cdr(data)
    return states


class _Record:
    """One follower's observed ticks: its autopilot's and its guidance's outputs."""

    def __init__(self):
        self.exchange = []   # (t [ns], actuators, flown command, JK signals or None)
        self.ticks = []      # (t [ns], state signals, command or None, measurement)

    def autopilot(self, t_ns, outputs):
        if 'actuators' in outputs:
            self.exchange.append((t_ns, outputs['actuators'], outputs['flown'],
                                  outputs.get('signals')))

    def guidance(self, t_ns, outputs):
        self.ticks.append((t_ns, outputs['state'], outputs['command'],
                           outputs['measurement']))

    def result(self, own, target, fidelity):
        """Return the LoopResult of the ticks from the follower's and its target's truths."""
        from aff_common.plugins import PLANTS
        channels = PLANTS.get(fidelity, 'plant.fidelity').channels
        truth = [own[t] for t, _, _, _ in self.exchange]
        flown = [c for _, _, c, _ in self.exchange]
        signals = [s for _, _, _, s in self.exchange if s is not None]
        series = dict(
            t=np.array([t for t, _, _, _ in self.exchange]) / NS_PER_S,
            follower_position=np.array([s.position_ned for s in truth], dtype=float),
            follower_velocity=np.array([s.velocity_ned for s in truth], dtype=float),
            follower_euler=np.array([quat_to_euler(s.quaternion) for s in truth], dtype=float),
            follower_rates=np.array([s.rates_frd for s in truth], dtype=float),
            channels=channels,
            actuators=np.array([[a[c] for c in channels] for _, a, _, _ in self.exchange],
                               dtype=float).reshape(-1, len(channels)),
            position_cmd=np.array([c.position_ned for c in flown], dtype=float),
            velocity_cmd=np.array([c.velocity_ned for c in flown], dtype=float),
            heading_cmd=np.array([c.heading for c in flown], dtype=float),
            autopilot={key: np.array([s[key] for s in signals])
                       for key in (signals[0] if signals else {})})
        return LoopResult(**series, **self._guidance_series(own, target))

    def _guidance_series(self, own, target):
        """Return the guidance-tick fields: the target's truth, the LOS, the law's output."""
        rows = []
        target_stamps = sorted(target)
        for t, _, command, (los_range, los_azimuth, _) in self.ticks:
            lead, follower = _latest(target, target_stamps, t), own[t]
            v = lead.velocity_ned
            speed, heading = math.hypot(v[0], v[1]), quat_to_euler(lead.quaternion)[2]
            dn, de = (lead.position_ned[:2] - follower.position_ned[:2]).tolist()
            rows.append((t / NS_PER_S, *lead.position_ned, *v, speed, heading, math.hypot(dn, de),
                         leader_los_velocity(speed, heading, math.atan2(de, dn)), los_range,
                         los_azimuth, *_command_row(command)))
        a = np.array(rows, dtype=float).reshape(-1, 20)
        keys = sorted({key for _, s, _, _ in self.ticks for key in s})
        sig = {key: np.array([s.get(key, math.nan) for _, s, _, _ in self.ticks], dtype=float)
               for key in keys}
        nan = np.full(len(a), math.nan)
        return dict(
            t_guidance=a[:, 0], leader_position=a[:, 1:4], leader_velocity=a[:, 4:7],
            leader_speed=a[:, 7], leader_heading=a[:, 8], range=a[:, 9],
            true_los_velocity=a[:, 10], los_range=a[:, 11], los_azimuth=a[:, 12],
            range_cmd=sig.get('R_com', nan), V_ad=sig.get('V_ad', nan),
            guidance_position_cmd=a[:, 13:15], guidance_velocity_cmd=a[:, 15:17],
            guidance_accel_cmd=a[:, 17:19], guidance_heading_cmd=a[:, 19], guidance=sig)


def _latest(states, stamps, t_ns):
    """Return the state of ``{stamp [ns]: state}`` stamped last at or before ``t_ns``."""
    if t_ns in states:
        return states[t_ns]
    return states[stamps[bisect.bisect_right(stamps, t_ns) - 1]]  # another rate's ticks


def _command_row(command):
    """Return North, East of position, velocity, acceleration, and the heading (NaN: none)."""
    if command is None:  # the guidance fell back: no command this tick
        return (math.nan,) * 7
    p, v, a = command.position_ned, command.velocity_ned, command.accel_ned
    return p[0], p[1], v[0], v[1], a[0], a[1], command.heading


# --- an autopilot on a command source (a study harness, not the graph) --------------------

def fly_autopilot(autopilot, model, command, duration, x0, *, rate_hz=100.0, nav_fn=None):
    """
    Fly a Johnson-Kannan ``autopilot`` on the helicopter ``model`` with a command source.

    Plant, navigation (the navigation node's tick, ideal) and autopilot at one rate, in the
    graph's order within a tick: ``command(t)`` takes the place of the guidance chain and is
    flown at its own tick, without delay or holds. The plant is
    :class:`aff_sim.plant_backends.HelicopterBackend` on ``model`` from ``x0``.

    Parameters
    ----------
    autopilot : aff_autopilot.jk_autopilot.JkAutopilot
        The autopilot; it is reset to the start state and servo positions first.
    model : aff_sim.helicopter.HelicopterModel
        The plant model (its own parameters and wind).
    command : callable
        ``command(t) -> aff_common.command.TrajectoryCommand`` [t in s].
    duration : float
        Simulated time [s]: the ticks before ``duration``.
    x0 : array_like, shape (19,)
        Initial plant state (:mod:`aff_sim.helicopter.model` layout).
    rate_hz : float
        Rate of plant, navigation and autopilot [Hz].
    nav_fn : callable, optional
        ``nav_fn(t, state) -> VehicleState``: what the autopilot sees instead of the
        navigation state (bias, noise, delay). The recorded follower series stay the truth.

    Returns
    -------
    LoopResult
        Without guidance series.

    Raises
    ------
    aff_sim.helicopter.DivergenceError
        If the helicopter diverges.

    """
    from aff_sensors.navigation import NavigationParams, NavigationTick
    from aff_sim.helicopter import ACT
    from aff_sim.plant_backends import HelicopterBackend

    period = period_ns(rate_hz)
    dt = period / NS_PER_S
    backend = HelicopterBackend.from_state(model, x0)
    navigation = NavigationTick(NavigationParams(), 0)
    start = backend.vehicle_state()
    # The reference models start at the vehicle, the servo model at the servo positions.
    autopilot.reset(start if nav_fn is None else nav_fn(0.0, start), actuators=backend.x[ACT])
    record = _Record()
    truth = {}
    for t in range(0, round(duration * NS_PER_S), period):
        truth[t] = backend.vehicle_state()
        nav = navigation.tick(t, truth[t])['nav']
        if nav_fn is not None:
            nav = nav_fn(t / NS_PER_S, nav)
        flown = command(t / NS_PER_S)
        autopilot.step(t / NS_PER_S, dt, flown, nav)
        actuators = autopilot.command_dict()
        record.autopilot(t, {'actuators': actuators, 'flown': flown,
                             'signals': autopilot.signal_values})
        backend.step(actuators, dt)
    return record.result(truth, {}, 'helicopter')
