"""
The graph's closed loop in one process, from the ROS-free cores alone (no nodes, no messages).

Used by the closed-loop tests, the autopilot studies and as the speed floor of the benchmark.
The schedule is derived from the graph table (:data:`aff_bringup.graph.NODES`) and the nodes'
rates, so it cannot drift from the ROS lockstep graph:

* every node ticks at ``t = k * period`` (integer nanoseconds; the cores see ``t_ns / 1e9``, as
  the nodes do) and reads each input at the stamp its rule in the table names: ``'same'``
  (exactly t), ``'latest'`` (the producer's newest tick at or before t) or ``'previous'``
  (strictly before t: the autopilot flies the guidance command of an earlier tick and holds
  before the first one);
* the plant (the node that publishes ``/clock``) integrates from t to t + period with the
  actuator command of tick t, so its outputs are stamped one period later; within one instant
  the other nodes run in the order of their same-tick inputs.

The cores are the nodes' own: leader trajectory, LOS sensor, navigation, guidance law, the
datalink (ideal only: every sample handed on in its own tick), autopilot (point-mass tracker
or Johnson-Kannan) and the plant backends of :mod:`aff_sim.plant_backends`. What the graph
adds on top is the message conversion (ENU/FLU,
a LOS sample as a relative position), which can change the last digits (checked: 20 s of the
point-mass graph and of this loop agree bit for bit; the helicopter's navigation node rebuilds
the attitude from Euler angles).

Two entry points: :func:`fly_formation`, the paper's loop (leader, LOS sensor, navigation,
guidance, autopilot, plant) for both fidelities, and :func:`fly_autopilot`, an autopilot flying
the helicopter on a command source in place of the guidance chain. Both return a
:class:`LoopResult`. Frames and units: NED [m], [m/s], headings [rad, from North, clockwise].
"""

import dataclasses
import math
import types

import numpy as np

from aff_common.command import TrajectoryCommand
from aff_common.frames import quat_from_euler, quat_multiply, wrap_angle
from aff_common.lockstep import needed_stamp, NS_PER_S, period_ns
from aff_common.los import leader_los_velocity
from aff_common.state import VehicleState
from aff_common.units import FT

from . import graph

CLOCK, LEADER, ODOM = '/clock', '/leader/odom', '/follower/odom'
LOS, ACTUATORS = '/follower/secondary/los', '/follower/actuators'
NAV, NAV_LINKED = '/follower/primary/nav/odom', '/follower/secondary/nav/odom'
COMMAND_SENT = '/follower/secondary/guidance/command'
COMMAND = '/follower/primary/guidance/command'
# The datalink is ideal here: each direction hands its sample on in its own tick.


@dataclasses.dataclass(frozen=True)
class _Topics:
    """A follower's topics in the graph (its namespace's), and its target's odometry."""

    odom: str
    los: str
    actuators: str
    nav: str
    nav_linked: str
    command_sent: str
    command: str
    target: str

    @classmethod
    def of(cls, namespace, target=graph.LEADER_NS):
        """Return the topics of the follower in ``namespace`` that tracks ``target``."""
        return cls(*(namespace + t[len(graph.FOLLOWER_NS):]
                     for t in (ODOM, LOS, ACTUATORS, NAV, NAV_LINKED, COMMAND_SENT, COMMAND)),
                   target + '/odom')


_TOPICS = _Topics.of(graph.FOLLOWER_NS)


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
        The trajectory command the autopilot flew at t [m], [m/s; NED].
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
        Leader speed [m/s] and heading [rad].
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
        Guidance output [m], [m/s], [m/s^2; North, East].
    guidance_heading_cmd : numpy.ndarray, shape (M,)
        Guidance heading command (unwrapped lambda_A) [rad].
    guidance : dict of str to numpy.ndarray, shape (M,)
        Every signal of the guidance law (NaN where a tick did not report it), SI.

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


class _Stage:
    """One node of the schedule: its period, its inputs and the core step it runs."""

    def __init__(self, spec, period, step, shift=0):
        self.name = spec.key
        self.period = period
        self.step = step             # step(t_ns, {topic: value}) -> {topic: value}; the
        # inputs dict is the stage's own, refilled at every tick: read it during the call only
        self.shift = shift           # output stamp = tick + shift [ns]
        self.inputs = []             # (topic, rule, producer period [ns])
        self.spec = spec


def _schedule(stages):
    """Return the stages in the order they run within one instant (same-tick inputs first)."""
    producer = {topic: s for s in stages.values() for topic in s.spec.outputs}
    for s in stages.values():
        s.inputs = [(topic, rule, producer[topic].period)
                    for topic, rule in s.spec.inputs.items() if topic in producer]
    order, placed = [], set()
    while len(order) < len(stages):
        ready = [s for s in stages.values() if s.name not in placed and all(
            rule == 'previous' or producer[topic].shift or producer[topic].name in placed
            for topic, rule, _ in s.inputs)]
        if not ready:
            raise ValueError('the graph has a same-tick cycle')
        order.append(ready[0])
        placed.add(ready[0].name)
    return order


def _run(stages, initial, end_ns):
    """
    Tick ``stages`` (name -> _Stage) from 0 to ``end_ns`` (exclusive).

    ``initial`` maps topic to the value stamped 0 that exists before the first tick (the
    plant's state at the start). Every topic keeps its two newest samples, enough for any rule.
    """
    order = _schedule(stages)
    base = math.gcd(*(s.period for s in order))
    cycle = math.lcm(*(s.period for s in order))
    # The schedule repeats every ``cycle``: per phase of it, the stages that tick and, per
    # input, how far back its stamp lies (needed_stamp's answer is t minus a phase constant;
    # a 'previous' input at t = 0 has none). Worked out once here, not at every tick.
    # Every topic's samples (stamp -> value) exist from the start, so that each input can hold
    # its topic's dict itself (no look-up by name per tick).
    store = {topic: {} for s in order for topic in s.spec.outputs}   # topic -> {stamp: value}
    store.update((topic, {0: value}) for topic, value in initial.items())
    # A stage's inputs dict is one dict, refilled at each of its ticks (a step reads it
    # during its call only).
    inputs = {s.name: {} for s in order}
    phases = []
    for phase in range(0, cycle, base):
        ticking = []
        for s in order:
            if phase % s.period:
                continue
            back = [(topic, phase - needed_stamp(rule, phase + cycle, period) + cycle,
                     store[topic]) for topic, rule, period in s.inputs]
            ticking.append((s.step, s.shift, back, inputs[s.name]))
        phases.append(ticking)
    cycle_ticks = cycle // base
    for k, t in enumerate(range(0, end_ns, base)):
        for step, shift, back, given in phases[k % cycle_ticks]:
            for topic, delta, samples in back:
                given[topic] = samples.get(t - delta)
            stamp = t + shift
            for topic, value in step(t, given).items():
                try:
                    samples = store[topic]
                except KeyError:   # an output the table does not list (no stage reads it)
                    samples = store[topic] = {}
                samples[stamp] = value
                if len(samples) > 2:
                    del samples[next(iter(samples))]   # the oldest (dicts keep insertion order)


def _rates(rates):
    """Return {node: period [ns]} from the graph's default rates and ``rates`` (node -> Hz)."""
    merged = {n.name: float(n.default_rate_hz) for n in graph.NODES}
    merged.update(rates or {})
    for link in graph.LINK_NODES:  # at the guidance rate unless given, as in a run
        merged[link] = float((rates or {}).get(link, merged['guidance']))
    problems = graph.rate_conflicts(merged)
    if problems:
        raise ValueError(problems[0])
    return {name: period_ns(rate) for name, rate in merged.items()}


def _navigation_state(truth, estimate):
    """
    Return what navigation reports: the estimate's position, velocity and heading.

    Roll, pitch and rates are the truth's; a heading error turns the attitude about Down
    (none leaves it exactly the truth's).
    """
    roll, pitch, heading = truth.euler
    q = truth.quaternion
    if estimate.heading != heading:
        q = quat_multiply(quat_from_euler(0.0, 0.0, float(wrap_angle(estimate.heading
                                                                       - heading))), q)
    return VehicleState(estimate.position_ned, estimate.velocity_ned, q, truth.rates_frd,
                        (roll, pitch, estimate.heading))


class _Recorder:
    """Collects the exchange-tick series."""

    def __init__(self):
        self.rows = {k: [] for k in ('t', 'p', 'v', 'e', 'w', 'u', 'pc', 'vc', 'hc')}
        self.signals = []
        self.truth = None     # the follower truth of the current instant

    def follower(self, t, truth):
        self.truth = truth
        rows = self.rows
        rows['t'].append(t)
        rows['p'].append(truth.position_ned)
        rows['v'].append(truth.velocity_ned)
        rows['e'].append(truth.euler)
        rows['w'].append(truth.rates_frd)

    def autopilot(self, actuators, command, signals):
        rows = self.rows
        rows['u'].append(actuators)
        rows['pc'].append(command.position_ned)
        rows['vc'].append(command.velocity_ned)
        rows['hc'].append(command.heading)
        if signals is not None:
            self.signals.append(signals)

    def series(self):
        """Return the LoopResult fields of the exchange ticks."""
        a = {k: np.array(v, dtype=float) for k, v in self.rows.items()}
        sig = self.signals
        return dict(
            t=a['t'], follower_position=a['p'], follower_velocity=a['v'],
            follower_euler=a['e'], follower_rates=a['w'], actuators=a['u'],
            position_cmd=a['pc'], velocity_cmd=a['vc'], heading_cmd=a['hc'],
            autopilot={key: np.array([s[key] for s in sig]) for key in (sig[0] if sig else {})})


_NO_GUIDANCE = dict(
    t_guidance=np.zeros(0), leader_position=np.zeros((0, 3)), leader_velocity=np.zeros((0, 3)),
    leader_speed=np.zeros(0), leader_heading=np.zeros(0), range=np.zeros(0),
    true_los_velocity=np.zeros(0), los_range=np.zeros(0), los_azimuth=np.zeros(0),
    range_cmd=np.zeros(0), V_ad=np.zeros(0), guidance_position_cmd=np.zeros((0, 2)),
    guidance_velocity_cmd=np.zeros((0, 2)), guidance_accel_cmd=np.zeros((0, 2)),
    guidance_heading_cmd=np.zeros(0), guidance={})


def _plant_stage(spec, period, backend, topics=None):
    """Return the plant stage: it integrates from t to t + period with the command of tick t."""
    dt = period / NS_PER_S
    actuators, odom = (topics or _TOPICS).actuators, (topics or _TOPICS).odom
    clock = CLOCK in spec.outputs

    def step(t, inputs):
        backend.step(inputs[actuators] or backend.hold_command(), dt)
        if clock:
            return {CLOCK: True, odom: backend.vehicle_state()}
        return {odom: backend.vehicle_state()}

    return _Stage(spec, period, step, shift=period)


def _navigation_stage(spec, period, navigation, recorder, nav_fn=None, topics=None):
    """Navigation: records the truth of tick t and reports the estimate (or ``nav_fn``'s)."""
    odom, nav = (topics or _TOPICS).odom, (topics or _TOPICS).nav

    def step(t, inputs):
        truth = inputs[odom]
        recorder.follower(t / NS_PER_S, truth)
        est = navigation.estimate(truth.position_ned, truth.velocity_ned, truth.heading)
        seen = _navigation_state(truth, est)
        return {nav: seen if nav_fn is None else nav_fn(t / NS_PER_S, seen)}

    return _Stage(spec, period, step)


def _autopilot_stage(spec, period, fidelity, autopilot, recorder, source=None, topics=None):
    """
    Return the autopilot stage: the command of an earlier tick (or ``source(t)``) -> actuators.

    Before the first command it holds as the node does (point mass: zero velocity and the
    current heading; helicopter: the position and heading of its first tick).
    """
    dt = period / NS_PER_S
    hold = []
    names = topics or _TOPICS

    def step(t, inputs):
        nav = inputs[names.nav]
        command = source(t / NS_PER_S) if source is not None else inputs.get(names.command)
        if fidelity == 'helicopter':
            if command is None:
                if not hold:
                    hold.append(TrajectoryCommand(nav.position_ned.copy(), (0.0, 0.0, 0.0),
                                                  heading=nav.heading))
                command = hold[0]
            autopilot.step(t / NS_PER_S, dt, command, nav)
            channels = autopilot.command_dict()
            recorder.autopilot(list(channels.values()), command, autopilot.signal_values)
        else:
            if command is None:
                velocity, heading = (0.0, 0.0), nav.heading
                command = TrajectoryCommand(nav.position_ned, (0.0, 0.0, 0.0), heading=heading)
            else:
                velocity, heading = autopilot.step(
                    command.position_ned[:2], command.velocity_ned[:2], command.heading,
                    nav.position_ned[:2], nav.velocity_ned[:2], nav.heading,
                    getattr(command, 'heading_rate', 0.0))
            channels = {'velocity_north': velocity[0], 'velocity_east': velocity[1],
                        'heading': heading}
            recorder.autopilot(list(channels.values()), command, None)
        return {names.actuators: channels}

    return _Stage(spec, period, step)


def _jk_autopilot(jk, helicopter_params):
    from aff_autopilot.jk_autopilot import JkAutopilot, JkParams, JkPlantModel, PAPER_LOOP
    from aff_sim.helicopter import HelicopterModel, load_params
    jk = jk or dataclasses.replace(JkParams(), **PAPER_LOOP)
    return JkAutopilot(jk, JkPlantModel.from_helicopter(
        HelicopterModel(load_params(helicopter_params))))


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
        Simulated time [s]: the plant's ticks before ``duration``.
    rates : dict of str to float, optional
        Node rates [Hz] by node name (a RunConfig's ``rates``); the graph's defaults otherwise.
    guidance : aff_guidance.params.GuidanceParams, optional
        Guidance law and mode (default: the paper's adaptive law, with the helicopter's
        speed pre-filter, aff_guidance.params.HELICOPTER_LOOP). Its ``rate_hz`` is replaced
        by the guidance node's rate, as the node does. ``vertical_mode='offset'`` flies the
        three-dimensional law (docs/guidance-3d.md); the point mass cannot climb.
    los, navigation : LosSensorParams, NavigationParams, optional
        Sensor noise (default ideal).
    los_seed, nav_seed : int
        Seeds of the sensor streams (the nodes' defaults).
    scenario : aff_sim.leader.Scenario, optional
        Leader scenario (default :func:`aff_sim.leader.paper_box`).
    leader_position_ned : array_like, shape (3,)
        Leader start [m; NED].
    follower_position_ne : array_like, shape (2,)
        Follower start [m; North, East].
    leader_heading, follower_heading : float
        Initial headings [rad, from North, clockwise].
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
        If the rates do not fit the lockstep schedule (:func:`aff_bringup.graph.rate_conflicts`).
    aff_sim.helicopter.DivergenceError
        If the helicopter diverges.

    """
    from aff_sim.leader import LeaderTrajectory, paper_box
    leader = LeaderTrajectory(scenario or paper_box(), leader_position_ned, leader_heading)
    follower = LoopFollower(follower_position_ne, follower_heading, guidance, los_seed,
                            nav_seed)
    return fly_followers([follower], fidelity, duration, rates=rates, los=los,
                         navigation=navigation, leader=leader, point_mass=point_mass,
                         tracker=tracker, helicopter_params=helicopter_params, wind=wind,
                         altitude=altitude, jk=jk)[0]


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
        Its guidance law (range command, bearing offset); default the paper's adaptive law.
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


def fly_followers(followers, fidelity='point_mass', duration=200.0, *, topology='string',
                  rates=None, los=None, navigation=None, leader=None, point_mass=None,
                  tracker=None, helicopter_params='rmax', wind=None, altitude=20.0, jk=None):
    """
    Fly a formation (the graph of :func:`aff_bringup.graph.formation_nodes`) in process.

    ``followers`` is a list of :class:`LoopFollower`, in namespace order; ``topology``
    (``string`` | ``leader``) says whom each LOS sensor measures; ``leader`` is the
    :class:`aff_sim.leader.LeaderTrajectory` (default: the paper box from the origin). The
    other arguments are those of :func:`fly_formation`, shared by every follower. One
    follower is :func:`fly_formation` itself (the same schedule, the same bits).

    Returns
    -------
    list of LoopResult
        One per follower. Its ``leader_*``, ``range`` and ``true_los_velocity`` series are
        those of its *target* (the vehicle its LOS sensor measures: the leader, or in a
        string the follower ahead; a follower's ``leader_speed`` is its horizontal speed).

    """
    from aff_sim.leader import LeaderTrajectory, paper_box

    periods = _rates(rates)
    count = len(followers)
    specs = graph.formation_nodes(count, topology)
    namespaces = graph.follower_namespaces(count)
    targets = graph.formation_targets(count, topology)
    leader = leader or LeaderTrajectory(paper_box(), (0.0, 0.0, 0.0), 0.0)
    last_leader = [None, None]

    def leader_at(t):
        # The guidance record usually wants the leader state of the same instant: compute once.
        if last_leader[0] != t:
            last_leader[:] = t, leader.state(t / NS_PER_S)
        return last_leader[1]

    leader_spec = next(n for n in specs if n.vehicle == graph.LEADER_NS)
    stages = {leader_spec.key: _Stage(leader_spec, periods['leader'],
                                      lambda t, inputs: {LEADER: leader_at(t)})}
    initial = {CLOCK: True}
    finish = []
    shared = dict(los=los, navigation=navigation, point_mass=point_mass, tracker=tracker,
                  helicopter_params=helicopter_params, wind=wind, altitude=altitude, jk=jk)
    for follower, namespace, target in zip(followers, namespaces, targets):
        own = {n.name: n for n in specs if n.vehicle == namespace}
        topics = _Topics.of(namespace, target)
        follower_stages, start, result = _follower(
            follower, own, topics, fidelity, periods, leader_at, **shared)
        stages.update(follower_stages)
        initial[topics.odom] = start
        finish.append(result)
    _run(stages, initial, round(duration * NS_PER_S))
    return [result() for result in finish]


def _follower(follower, specs, topics, fidelity, periods, leader_at, *, los, navigation,
              point_mass, tracker, helicopter_params, wind, altitude, jk):
    """Return one follower's stages, its start state and the function making its result."""
    from aff_autopilot.point_mass_tracker import PointMassTracker, TrackerParams
    from aff_guidance.guidance import GuidanceMeasurement, GuidanceParams, make_guidance
    from aff_sensors.los_sensor import LosSensor, LosSensorParams
    from aff_sensors.navigation import Navigation, NavigationParams
    from aff_sim.helicopter import WindParams
    from aff_sim.plant_backends import HelicopterBackend, PointMassBackend
    from aff_sim.point_mass import PointMassParams

    from aff_guidance.params import HELICOPTER_LOOP
    default = HELICOPTER_LOOP if fidelity == 'helicopter' else {}
    guidance = dataclasses.replace(follower.guidance or GuidanceParams(**default),
                                   rate_hz=NS_PER_S / periods['guidance'])
    law = make_guidance(guidance)
    sensor = LosSensor(los or LosSensorParams(), follower.los_seed)
    nav = Navigation(navigation or NavigationParams(), follower.nav_seed)
    north, east = follower.position_ne
    if fidelity == 'helicopter':
        backend = HelicopterBackend(helicopter_params, wind or WindParams(), north, east,
                                    altitude if follower.altitude is None
                                    else follower.altitude, follower.heading)
        autopilot = _jk_autopilot(jk, helicopter_params)
    elif fidelity == 'point_mass':
        backend = PointMassBackend(point_mass or PointMassParams(), north, east,
                                   follower.heading)
        autopilot = PointMassTracker(tracker or TrackerParams())
    else:
        raise ValueError(f'fidelity: {fidelity!r} is not one of point_mass, helicopter')

    recorder = _Recorder()
    rows, signals = [], []
    seen = [None]   # the target's state the LOS sensor saw at the current instant
    names = topics

    def los_step(t, inputs):
        seen[0] = inputs[names.target]
        m = sensor.measure(seen[0].position_ned, inputs[names.odom].position_ned)
        return {names.los: m}

    dt_g = periods['guidance'] / NS_PER_S
    down = []

    def guidance_step(t, inputs):
        nav_state, m = inputs[names.nav_linked], inputs[names.los]
        t_s = t / NS_PER_S
        p, v = nav_state.position_ned, nav_state.velocity_ned
        out = law.step(t_s, dt_g, GuidanceMeasurement(
            m.range, m.azimuth, p[:2], v[:2], nav_state.heading, m.elevation, float(p[2]),
            float(v[2])))
        if not down:  # hold the initial altitude (docs/paper-notes.md §4.8), as the node does
            down.append(float(p[2]))
        # The three-dimensional law (docs/guidance-3d.md) commands the vertical channel.
        p_down, w_down, a_down = out.vertical or (down[0], 0.0, 0.0)
        # Truth for the record, at the guidance tick: the target's (the leader's, or the
        # follower ahead's) and this follower's. Python floats: the same values as numpy's.
        s = leader_at(t) if names.target == LEADER else _as_target(seen[0])
        target = s.position_ned.tolist()
        own = recorder.truth.position_ned
        dn, de = target[0] - float(own[0]), target[1] - float(own[1])
        position, velocity, accel = (_floats(out.position_cmd_ne), _floats(out.velocity_cmd_ne),
                                     _floats(out.accel_cmd_ne))
        rows.append((t_s, *target, *s.velocity_ned.tolist(), s.speed, s.heading,
                     math.hypot(dn, de),
                     leader_los_velocity(s.speed, s.heading, math.atan2(de, dn)),
                     m.range, m.azimuth, *position, *velocity, *accel, out.heading_cmd))
        signals.append(out.signals)
        # Lists of Python floats (the autopilots take them without a conversion).
        return {names.command_sent: TrajectoryCommand(
            position + [p_down], velocity + [w_down], accel + [a_down], out.heading_cmd,
            out.heading_rate)}

    stages = {
        'plant': _plant_stage(specs['plant'], periods['plant'], backend, topics),
        'los_sensor': _Stage(specs['los_sensor'], periods['los_sensor'], los_step),
        'downlink': _Stage(specs['downlink'], periods['downlink'],
                           lambda t, inputs: {names.nav_linked: inputs[names.nav]}),
        'uplink': _Stage(specs['uplink'], periods['uplink'],
                         lambda t, inputs: {names.command: inputs[names.command_sent]}),
        'navigation': _navigation_stage(specs['navigation'], periods['navigation'], nav,
                                        recorder, topics=topics),
        'guidance': _Stage(specs['guidance'], periods['guidance'], guidance_step),
        'autopilot': _autopilot_stage(specs['autopilot'], periods['autopilot'], fidelity,
                                      autopilot, recorder, topics=topics),
    }

    def result():
        a = np.array(rows, dtype=float).reshape(-1, 20)
        keys = sorted({key for s in signals for key in s})
        sig = {key: np.array([s.get(key, math.nan) for s in signals]) for key in keys}
        return LoopResult(
            channels=backend.channels, **recorder.series(), t_guidance=a[:, 0],
            leader_position=a[:, 1:4], leader_velocity=a[:, 4:7], leader_speed=a[:, 7],
            leader_heading=a[:, 8], range=a[:, 9], true_los_velocity=a[:, 10],
            los_range=a[:, 11], los_azimuth=a[:, 12],
            range_cmd=sig.get('R_com', np.full(len(a), math.nan)),
            V_ad=sig.get('V_ad', np.full(len(a), math.nan)),
            guidance_position_cmd=a[:, 13:15], guidance_velocity_cmd=a[:, 15:17],
            guidance_accel_cmd=a[:, 17:19], guidance_heading_cmd=a[:, 19], guidance=sig)

    return {specs[name].key: stage for name, stage in stages.items()}, \
        backend.vehicle_state(), result


def _floats(vector):
    """Return a guidance output vector as a list of Python floats (the same values)."""
    if type(vector) is np.ndarray:
        return vector.tolist()
    return [float(x) for x in vector]


def _as_target(state):
    """Return a follower's VehicleState as a target record: speed over ground, heading."""
    v = state.velocity_ned
    return types.SimpleNamespace(position_ned=state.position_ned, velocity_ned=v,
                                 speed=math.hypot(v[0], v[1]), heading=state.heading)


def fly_autopilot(autopilot, model, command, duration, x0, *, rate_hz=100.0, nav_fn=None):
    """
    Fly a Johnson-Kannan ``autopilot`` on the helicopter ``model`` with a command source.

    The graph's plant, navigation (ideal) and autopilot on their schedule; ``command(t)``
    takes the place of the guidance chain and is flown at its own tick, without delay.

    Parameters
    ----------
    autopilot : aff_autopilot.jk_autopilot.JkAutopilot
        The autopilot; it is reset to the start state and servo positions first.
    model : aff_sim.helicopter.HelicopterModel
        The plant model (its own parameters and wind).
    command : callable
        ``command(t) -> aff_common.command.TrajectoryCommand`` [t in s].
    duration : float
        Simulated time [s].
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

    """
    from aff_sensors.navigation import Navigation, NavigationParams
    from aff_sim.helicopter import ACT
    from aff_sim.plant_backends import HelicopterBackend

    period = period_ns(rate_hz)
    specs = {n.name: n for n in graph.NODES}
    backend = HelicopterBackend.from_state(model, x0)
    start = backend.vehicle_state()
    # The reference models start at the vehicle, the servo model at the servo positions.
    autopilot.reset(start if nav_fn is None else nav_fn(0.0, start), actuators=backend.x[ACT])
    recorder = _Recorder()
    stages = {
        'plant': _plant_stage(specs['plant'], period, backend),
        'navigation': _navigation_stage(specs['navigation'], period,
                                        Navigation(NavigationParams(), 0), recorder, nav_fn),
        'autopilot': _autopilot_stage(specs['autopilot'], period, 'helicopter', autopilot,
                                      recorder, command),
    }
    _run(stages, {CLOCK: True, ODOM: start}, round(duration * NS_PER_S))
    return LoopResult(channels=backend.channels, **recorder.series(), **_NO_GUIDANCE)
