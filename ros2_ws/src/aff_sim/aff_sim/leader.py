"""
Scripted ground-vehicle leader: scenarios and their exact trajectory (ROS-free).

The leader is the kinematic unicycle of docs/paper-notes.md §5.8
(dx/dt = V cos psi, dy/dt = V sin psi) driven by a list of segments whose speed and turn rate
are piecewise constant or linear. Every segment has a closed-form solution (polynomials for
straight and accelerate, a circular arc for a constant-speed turn), so
:meth:`LeaderTrajectory.state` is exact and does not depend on how often or in what order it is
called. A moving segment may also climb or descend at a constant vertical rate
(``climb_rate``, docs/guidance-3d.md §1), and a scenario may start the leader above the
origin (``altitude``): the height is then linear per segment, exact as well. Without either
(the paper's box) the leader stays on the ground plane, as in the paper.

Frames and units: world NED (x North, y East, z Down) [m], speeds [m/s], headings
[rad, from North, clockwise]; a positive turn rate turns right (clockwise seen from above).
"""

import bisect
import dataclasses
import math
import os

import numpy as np
import yaml

from aff_common.config import ConfigError, check_choice, check_keys, check_number
from aff_common.frames import quat_from_euler, wrap_angle
from aff_common.lockstep import NS_PER_S
from aff_common.state import VehicleState
from aff_common.units import FT

KINDS = ('rest', 'accelerate', 'straight', 'turn')
"""Segment kinds accepted in a scenario."""

# Keys each kind must / may have besides 'kind' (a turn takes exactly one of the rate keys).
_REQUIRED = {'rest': ('duration',), 'accelerate': ('duration', 'accel'),
             'straight': ('duration',), 'turn': ('duration',)}
_RATE_KEYS = ('rate', 'rate_deg_s')
_CLIMB_KEY = 'climb_rate'
"""Optional on the moving kinds: vertical rate [m/s, up positive]; a rest has none."""

MAX_CLIMB_RATE = 20.0
"""Largest vertical rate a segment may have [m/s] (about 4000 ft/min: a typo guard)."""

_SPEED_TOL = 1e-6
"""Speeds below this [m/s] count as stopped (absorbs round-off of accelerate/decelerate pairs)."""


@dataclasses.dataclass(frozen=True)
class Segment:
    """
    One piece of a leader scenario.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    duration : float
        Length of the segment [s], > 0.
    accel : float
        Longitudinal acceleration [m/s^2] ('accelerate' only; negative decelerates).
    rate : float
        Turn rate [rad/s] ('turn' only; positive = clockwise seen from above = right turn).
    climb_rate : float
        Vertical rate [m/s, up positive] (any kind but 'rest'; 0 = level, the paper's).

    """

    kind: str
    duration: float
    accel: float = 0.0
    rate: float = 0.0
    climb_rate: float = 0.0

    @property
    def phase(self):
        """Name of the segment for summaries: the kind, or 'decelerate' for accel < 0."""
        return 'decelerate' if self.kind == 'accelerate' and self.accel < 0.0 else self.kind


@dataclasses.dataclass(frozen=True)
class Scenario:
    """
    An ordered list of :class:`Segment`, starting from rest at t = 0.

    Use :meth:`from_config` to build one from user input: it checks that the speed never
    becomes negative and that a 'rest' segment only starts when the leader has stopped.

    Attributes
    ----------
    segments : tuple of Segment
        The pieces, in order.
    altitude : float
        Height of the leader's start above its initial position [m, up]; 0 (the paper's
        ground vehicle) unless the scenario file says ``altitude:``.

    """

    segments: tuple
    altitude: float = 0.0

    @classmethod
    def from_config(cls, config, section='scenario'):
        """
        Build and validate a scenario.

        Parameters
        ----------
        config : list of dict, or dict with a ``segments`` list
            Each dict has ``kind`` and ``duration`` [s] plus ``accel`` [m/s^2] for
            'accelerate' and ``rate`` [rad/s] or ``rate_deg_s`` [deg/s] for 'turn', and
            optionally ``climb_rate`` [m/s, up] on every kind but 'rest'. The dict form may
            also give ``altitude`` [m, up], the leader's start height (default 0).
        section : str
            Name used in error messages.

        Raises
        ------
        ConfigError
            Naming the segment index, the key and the problem.

        """
        altitude = 0.0
        if isinstance(config, dict):
            check_keys(section, config, ('segments', 'description', 'altitude'))
            if 'segments' not in config:
                raise ConfigError(f"{section}: missing key 'segments' (a list of segments)")
            if 'altitude' in config:
                altitude = check_number(section, 'altitude', config['altitude'], -1.0e4, 1.0e4)
            config = config['segments']
        if not isinstance(config, (list, tuple)) or not config:
            raise ConfigError(f'{section}.segments: expected a non-empty list, got {config!r}')
        segments = []
        speed = 0.0
        for i, item in enumerate(config):
            where = f'{section}.segments[{i}]'
            if not isinstance(item, dict):
                raise ConfigError(f"{where}: expected a mapping with a 'kind', got {item!r}")
            if 'kind' not in item:
                raise ConfigError(f'{where}: missing key \'kind\' (one of: {", ".join(KINDS)})')
            kind = check_choice(where, 'kind', item['kind'], KINDS)
            allowed = ('kind',) + _REQUIRED[kind] + (_RATE_KEYS if kind == 'turn' else ())
            if kind != 'rest':
                allowed += (_CLIMB_KEY,)
            check_keys(f'{where} ({kind})', item, allowed)
            for key in _REQUIRED[kind]:
                if key not in item:
                    raise ConfigError(f'{where} ({kind}): missing key {key!r}')
            duration = check_number(where, 'duration', item['duration'], 0.0, low_open=True)
            accel = rate = 0.0
            if kind == 'accelerate':
                accel = check_number(where, 'accel', item['accel'])
                end_speed = speed + accel * duration
                if end_speed < -_SPEED_TOL:
                    raise ConfigError(
                        f'{where}.accel: speed would become negative ({end_speed:.6g} m/s at the '
                        f'end, from {speed:.6g} m/s); the leader cannot reverse')
                speed = max(end_speed, 0.0)
            elif kind == 'turn':
                given = [key for key in _RATE_KEYS if key in item]
                if len(given) != 1:
                    raise ConfigError(
                        f"{where} (turn): give exactly one of 'rate' [rad/s] or "
                        f'\'rate_deg_s\' [deg/s], got {given or "neither"}')
                rate = check_number(where, given[0], item[given[0]])
                if given[0] == 'rate_deg_s':
                    rate = math.radians(rate)
            elif kind == 'rest' and speed > _SPEED_TOL:
                raise ConfigError(
                    f'{where} (rest): the leader is still moving at {speed:.6g} m/s; add an '
                    f'accelerate segment with a negative accel to stop it first')
            if speed <= _SPEED_TOL:
                speed = 0.0
            climb = 0.0
            if _CLIMB_KEY in item:
                climb = check_number(where, _CLIMB_KEY, item[_CLIMB_KEY], -MAX_CLIMB_RATE,
                                     MAX_CLIMB_RATE)
            segments.append(Segment(kind, duration, accel, rate, climb))
        return cls(tuple(segments), altitude)

    @property
    def duration(self):
        """Total length of the scenario [s]."""
        return float(sum(s.duration for s in self.segments))


def paper_box():
    """
    Return the paper's box scenario (docs/paper-notes.md §6.1).

    Rest 0-5 s, accelerate at 2 ft/s^2 to 30 ft/s (5-20 s), then straight 20 s / right turn 90 deg
    in 9 s (10 deg/s), three times, a last straight 107-127 s, decelerate at 2 ft/s^2 (127-142 s)
    and rest until 200 s.

    """
    accel = 2.0 * FT
    turn = ('turn', 9.0, 0.0, math.radians(10.0))
    straight = ('straight', 20.0)
    table = [('rest', 5.0), ('accelerate', 15.0, accel), straight, turn, straight, turn,
             straight, turn, straight, ('accelerate', 15.0, -accel), ('rest', 58.0)]
    return Scenario(tuple(Segment(*row) for row in table))


def climb_box():
    """
    Return the three-dimensional box (docs/guidance-3d.md §1): the paper's, climbing.

    The paper's box timing (:func:`paper_box`) with a flying leader: it starts at the
    follower's hover height (20 m), climbs 100 ft at 5 ft/s on the second straight (49-69 s)
    and descends the 100 ft at 5 ft/s on the third (78-98 s), level elsewhere. The same
    segments are in ``aff_sim/scenarios/climb_box.yaml``, the file form of a scenario.

    """
    return load_scenario(CLIMB_BOX_FILE)


CLIMB_BOX_FILE = os.path.join(os.path.dirname(__file__), 'scenarios', 'climb_box.yaml')
"""The YAML file of :func:`climb_box` (a scenario file beside the built-in paper box)."""

SCENARIOS = {'paper_box': paper_box, 'climb_box': climb_box}
"""Built-in scenarios by name: name -> function returning a :class:`Scenario`."""


def load_scenario(name_or_path):
    """
    Return a built-in scenario by name, or load one from a YAML file.

    Parameters
    ----------
    name_or_path : str
        A key of :data:`SCENARIOS`, or the path of a YAML file with a ``segments:`` list
        (see :meth:`Scenario.from_config`).

    Raises
    ------
    ConfigError
        Unknown name, missing or unreadable file, or invalid content.

    """
    if name_or_path in SCENARIOS:
        return SCENARIOS[name_or_path]()
    path = os.fspath(name_or_path)
    if not (path.endswith(('.yaml', '.yml')) or os.sep in path or os.path.exists(path)):
        raise ConfigError(
            f'scenario: {path!r} is not a built-in scenario ({", ".join(SCENARIOS)}) '
            f'nor a .yaml file')
    if not os.path.isfile(path):
        raise ConfigError(f'scenario: file not found: {path}')
    try:
        with open(path, encoding='utf-8') as f:
            content = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f'scenario: cannot read {path}: {exc}') from None
    if not isinstance(content, dict):
        raise ConfigError(f"scenario {path}: expected a mapping with a 'segments:' list")
    return Scenario.from_config(content, section=f'scenario {path}')


@dataclasses.dataclass(frozen=True)
class LeaderState:
    """
    Leader truth at one instant.

    Attributes
    ----------
    position_ned : numpy.ndarray, shape (3,)
        Position [m; NED].
    velocity_ned : numpy.ndarray, shape (3,)
        Velocity [m/s; NED] (Down = minus the segment's climb rate).
    accel_ned : numpy.ndarray, shape (3,)
        Acceleration [m/s^2; NED] (tangential plus centripetal; the climb rate is piecewise
        constant, so its steps between segments are left out).
    speed : float
        Ground speed [m/s], >= 0.
    heading : float
        Heading [rad, from North, clockwise, in [-pi, pi)].
    yaw_rate : float
        Heading rate [rad/s, positive clockwise seen from above].

    """

    position_ned: np.ndarray
    velocity_ned: np.ndarray
    accel_ned: np.ndarray
    speed: float
    heading: float
    yaw_rate: float


def _advance(segment, tau, north, east, speed, heading):
    """
    Return the exact unicycle state ``tau`` [s] into ``segment`` from the given start state.

    Returns ``(north, east, speed, heading, accel_along, yaw_rate)`` (heading not wrapped).

    """
    if segment.kind == 'rest':
        return north, east, 0.0, heading, 0.0, 0.0
    if segment.kind == 'turn':
        half = 0.5 * segment.rate * tau
        # Chord of the arc: V tau sinc(r tau / 2) along the mean heading; exact, and r = 0 safe.
        chord = speed * tau * float(np.sinc(half / math.pi))
        mid = heading + half
        return (north + chord * math.cos(mid), east + chord * math.sin(mid), speed,
                heading + segment.rate * tau, 0.0, segment.rate)
    accel = segment.accel if segment.kind == 'accelerate' else 0.0
    dist = speed * tau + 0.5 * accel * tau * tau
    return (north + dist * math.cos(heading), east + dist * math.sin(heading),
            max(speed + accel * tau, 0.0), heading, accel, 0.0)


class LeaderTrajectory:
    """
    Exact leader trajectory of a :class:`Scenario`.

    Parameters
    ----------
    scenario : Scenario
        The segments; the leader starts at rest at t = 0.
    position_ned : array_like, shape (3,)
        Initial position [m; NED]; the scenario's ``altitude`` [m, up] is added to it, and
        its segments' ``climb_rate`` moves it (constant without: the paper's ground vehicle).
    heading : float
        Initial heading [rad, from North, clockwise].

    Notes
    -----
    Before t = 0 and after :attr:`duration` the leader rests (at its initial and final
    position). A scenario that ends while moving therefore stops abruptly at the end.

    """

    def __init__(self, scenario, position_ned=(0.0, 0.0, 0.0), heading=0.0):
        self.scenario = scenario
        self.position_ned = np.array(position_ned, dtype=float).reshape(3)
        self.heading = float(heading)
        # Start time and start state (north, east, speed, heading) of every segment.
        self._starts = []
        self._start_states = []
        t, state = 0.0, (self.position_ned[0], self.position_ned[1], 0.0, self.heading)
        height = float(scenario.altitude)   # above position_ned [m, up]
        self._start_heights = []
        for seg in scenario.segments:
            self._starts.append(t)
            self._start_states.append(state)
            self._start_heights.append(height)
            state = _advance(seg, seg.duration, *state)[:4]
            height += seg.climb_rate * seg.duration
            t += seg.duration
        self._end_state = state
        self._end_height = height
        self.duration = t
        """Total scenario length [s]."""

    def _locate(self, t):
        """Return the index of the segment active at t, or None outside [0, duration)."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f'time must be finite, got {t!r}')
        if t < 0.0 or t >= self.duration:
            return None
        return bisect.bisect_right(self._starts, t) - 1

    def state(self, t):
        """
        Return the :class:`LeaderState` at time ``t`` [s].

        Raises
        ------
        ValueError
            If ``t`` is not finite.

        """
        i = self._locate(t)
        climb = 0.0
        if i is None:
            north, east, _, heading = self._start_states[0] if t < 0.0 else self._end_state
            height = self._start_heights[0] if t < 0.0 else self._end_height
            speed = accel = rate = 0.0
        else:
            seg, tau = self.scenario.segments[i], float(t) - self._starts[i]
            north, east, speed, heading, accel, rate = _advance(seg, tau,
                                                                *self._start_states[i])
            climb = seg.climb_rate
            height = self._start_heights[i] + climb * tau
        c, s = math.cos(heading), math.sin(heading)
        # A level scenario gives exactly the paper's values (no -0.0, no rounding).
        down = self.position_ned[2] - height if height else self.position_ned[2]
        return LeaderState(
            position_ned=np.array([north, east, down]),
            velocity_ned=np.array([speed * c, speed * s, -climb if climb else 0.0]),
            accel_ned=np.array([accel * c - speed * rate * s, accel * s + speed * rate * c, 0.0]),
            speed=speed,
            heading=float(wrap_angle(heading)),
            yaw_rate=rate,
        )

    def phase(self, t):
        """Return the phase at ``t`` [s]: rest, accelerate, decelerate, straight or turn."""
        i = self._locate(t)
        return 'rest' if i is None else self.scenario.segments[i].phase

    def climb_rate(self, t):
        """Return the vertical rate at ``t`` [s]: [m/s, up positive] (0 outside the segments)."""
        i = self._locate(t)
        return 0.0 if i is None else self.scenario.segments[i].climb_rate

    def segments_table(self):
        """Return ``[(start [s], end [s], phase name), ...]`` for summaries."""
        return [(start, start + seg.duration, seg.phase)
                for start, seg in zip(self._starts, self.scenario.segments)]


class LeaderTick:
    """
    The leader node's tick: the leader's exact truth at the tick's time.

    ``tick(t_ns, clock)``: ``clock`` is the ``/clock`` sample of tick ``t_ns`` [ns] (only its
    stamp matters: it paces the tick). Returns ``{'odom': VehicleState}``: the state of
    :meth:`LeaderTrajectory.state` at ``t_ns / 1e9`` s (NED, level, heading from North;
    body rates FRD: the yaw rate only).
    """

    def __init__(self, trajectory):
        self.trajectory = trajectory

    def tick(self, t_ns, clock):
        """Return the leader's state at tick ``t_ns`` [ns] (see the class)."""
        s = self.trajectory.state(t_ns / NS_PER_S)
        return {'odom': VehicleState(s.position_ned, s.velocity_ned,
                                     quat_from_euler(0.0, 0.0, s.heading),
                                     (0.0, 0.0, s.yaw_rate))}

    def counters(self):
        """Return the node's counters (none of its own)."""
        return {}
