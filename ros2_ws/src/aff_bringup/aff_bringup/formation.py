"""
The formation file: how many followers, who tracks whom, where each starts (docs/formations.md).

A YAML file (``aff-sitl run --formation FILE.yaml``)::

    topology: string            # string: follower k tracks vehicle k-1; leader: all the leader
    followers:                  # one entry per follower: /follower_1, /follower_2, ...
      - {initial_north: -60.96, initial_east: 0.0}
      - {initial_north: -121.92, initial_east: 0.0, initial_heading_deg: 0.0}

Per follower: ``initial_north``, ``initial_east`` [m, of the map origin] (required),
``initial_heading_deg`` [deg, from North, clockwise], ``initial_altitude`` [m] (helicopter),
``range_cmd`` [m] (its commanded range to its target; default the guidance's), ``tau`` [s]
(its guidance's command-filter time constant, Eq. 26; default the guidance's),
``bearing_offset_deg`` [deg, positive: the target to the right of the nose; default 0].
One follower runs in ``/follower``, as without a formation file. Everything else (plant,
guidance mode, navigation, datalink, seed, ``--config`` overrides) is the run's, the same
for every follower; the seeds of follower k's noise sources are those of the first plus
``SEED_STRIDE * k``, so that no two followers draw the same noise.
"""

import dataclasses
import math

from aff_common.config import check_choice, check_keys, check_number, ConfigError
from aff_common.topics import LEADER_NS
from aff_common.units import FT

from . import graph

SEED_STRIDE = 10_000
"""Follower k's seeds are the first follower's plus ``SEED_STRIDE * k``."""
MAX_FOLLOWERS = 9
"""More followers than this are refused (the graph grows by seven nodes per follower)."""

_FOLLOWER_KEYS = ('initial_north', 'initial_east', 'initial_heading_deg', 'initial_altitude',
                  'range_cmd', 'tau', 'bearing_offset_deg')


@dataclasses.dataclass(frozen=True)
class FollowerEntry:
    """
    One follower of a formation.

    Attributes
    ----------
    initial_north, initial_east : float
        Start position [m, North and East of the map origin].
    initial_heading_deg : float or None
        Start heading [deg, from North, clockwise]; None: the plant's default.
    initial_altitude : float or None
        Helicopter start height [m]; None: the plant's default.
    range_cmd : float or None
        Commanded range to its target [m]; None: the guidance's.
    tau : float or None
        Its guidance's command-filter time constant [s] (Eq. 26); None: the guidance's.
    bearing_offset_deg : float
        Commanded bearing offset [deg, positive: the target to the right of the nose].

    """

    initial_north: float
    initial_east: float
    initial_heading_deg: float = None
    initial_altitude: float = None
    range_cmd: float = None
    tau: float = None
    bearing_offset_deg: float = 0.0


@dataclasses.dataclass(frozen=True)
class Formation:
    """
    A formation: its topology and its followers, in namespace order.

    Attributes
    ----------
    topology : str
        One of :data:`aff_bringup.graph.TOPOLOGIES`.
    followers : tuple of FollowerEntry

    """

    topology: str
    followers: tuple

    @property
    def count(self):
        """Return the number of followers."""
        return len(self.followers)

    @property
    def namespaces(self):
        """Return the followers' vehicle namespaces (``/follower`` for one)."""
        return graph.follower_namespaces(self.count)

    @property
    def targets(self):
        """Return the namespace each follower tracks (``/leader`` or the one ahead)."""
        return graph.formation_targets(self.count, self.topology)

    @classmethod
    def from_config(cls, mapping, source='formation'):
        """Build from a mapping; ConfigError naming the key, the value and what is allowed."""
        if not isinstance(mapping, dict):
            raise ConfigError(f'{source}: expected a mapping with topology and followers')
        check_keys(source, mapping, ('topology', 'followers'))
        topology = check_choice(source, 'topology', mapping.get('topology', 'string'),
                                graph.TOPOLOGIES)
        entries = mapping.get('followers')
        if not isinstance(entries, list) or not 1 <= len(entries) <= MAX_FOLLOWERS:
            raise ConfigError(f'{source}.followers: expected a list of 1 to {MAX_FOLLOWERS} '
                              f'followers, got {entries!r}')
        followers = []
        for k, entry in enumerate(entries):
            where = f'{source}.followers[{k}]'
            if not isinstance(entry, dict):
                raise ConfigError(f'{where}: expected a mapping, got {entry!r}')
            check_keys(where, entry, _FOLLOWER_KEYS)
            for key in ('initial_north', 'initial_east'):
                if key not in entry:
                    raise ConfigError(f'{where}.{key}: missing (the start position [m])')
            values = {key: check_number(where, key, entry[key]) for key in entry}
            for key in ('range_cmd', 'tau'):
                if key in values:
                    check_number(where, key, values[key], 0.0, low_open=True)
            if 'initial_altitude' in values:
                check_number(where, 'initial_altitude', values['initial_altitude'], 0.0)
            check_number(where, 'bearing_offset_deg', values.get('bearing_offset_deg', 0.0),
                         -90.0, 90.0, low_open=True)
            followers.append(FollowerEntry(**{k: float(v) for k, v in values.items()}))
        formation = cls(topology, tuple(followers))
        formation.check_separation(source)
        return formation

    def check_separation(self, source='formation', minimum=1.0):
        """Refuse two vehicles that start within ``minimum`` [m] of each other or the leader."""
        points = [(0.0, 0.0)] + [(f.initial_north, f.initial_east) for f in self.followers]
        names = [LEADER_NS] + self.namespaces
        for i, a in enumerate(points):
            for j in range(i):
                b = points[j]
                if math.hypot(a[0] - b[0], a[1] - b[1]) < minimum:
                    raise ConfigError(f'{source}.followers: {names[i]} starts within '
                                      f'{minimum:g} m of {names[j]} ({a} and {b})')


def load_formation(path):
    """Read and validate a formation file; ConfigError if it is missing or bad."""
    from .runconfig import read_yaml
    return Formation.from_config(read_yaml(path, '--formation'), f'--formation {path}')


NOISE_SEEDS = {'los_sensor': 'seed', 'navigation': 'seed', 'sensors': 'seed', 'ekf': 'seed',
               'downlink': 'seed', 'uplink': 'seed'}
"""The seeded parameter of each node with a noise source."""


def follower_params(base, spec, index, entry, units_ft):
    """
    Return follower ``index``'s parameters of node ``spec`` from the run's ``base`` ones.

    ``entry`` is its FollowerEntry; ``units_ft``: the guidance's lengths are in feet.
    """
    params = dict(base)
    if spec.name in NOISE_SEEDS and index:
        params[NOISE_SEEDS[spec.name]] = base[NOISE_SEEDS[spec.name]] + SEED_STRIDE * index
    if spec.name == 'plant':
        params['initial_north'] = entry.initial_north
        params['initial_east'] = entry.initial_east
        for key in ('initial_heading_deg', 'initial_altitude'):
            if getattr(entry, key) is not None:
                params[key] = getattr(entry, key)
        if index:
            params['publish_clock'] = False
    if spec.name == 'guidance':
        if entry.range_cmd is not None:
            params['range_cmd'] = entry.range_cmd / (FT if units_ft else 1.0)
        if entry.tau is not None:
            params['tau'] = entry.tau  # seconds in either unit system
        if entry.bearing_offset_deg:
            params['bearing_offset'] = math.radians(entry.bearing_offset_deg)
    return params
