"""
The campaign file: factors, their levels, the runs they make (ROS-free parsing).

A campaign file is YAML::

    name: modes_seeds          # campaigns/<name>/ (default: the file's name without .yaml)
    duration: 20               # simulated time of every run [s] (default 200)
    config: base.yaml          # optional ROS 2 parameter file every run starts from
    sample: grid               # every combination (default), or {random: N, seed: S}
    factors:
      seed: 3                  # a count (seeds 0, 1, 2) or a list of seeds [0, 7, 9]
      guidance: [adaptive, proportional]
      plant: [helicopter]      # plant fidelity (default point_mass)
      scenario: [paper_box, my_leader.yaml]
      navigation: [truth, ekf]                 # the run flags of aff-sitl run, each a factor
      sensors: [gtmax, degraded]               # (--navigation ekf: the sensor set)
      datalink: [ideal, default, outage]
      formation: [string3.yaml]                # a formation file: several followers
      los_preset: [ideal, noisy]
      wind_speed: [0.0, 5.0]   # steady wind [m/s] blowing to the North (plant.wind.steady_ned)
      turbulence: [false, true]                # Dryden turbulence (plant.wind.turbulence)
      guidance.alpha: [0.2, 0.25, 0.3]         # any node parameter as node.param
      downlink.loss_probability: [0.0, 0.05]   # of every node of the graph: the datalink,
      sensors.gps_position_std_h: [0.5, 2.0]   # the sensors (and the EKF matched to them)

Relative paths (``config``, scenario and formation files) are taken from the campaign file's
directory.
Wind and turbulence act on the helicopter plant only: the point mass has no wind model, so a
wind or turbulence level on a point-mass run is a ConfigError (:func:`validate`). A factor
that is not given keeps the run's default (seed 0, the paper scenario, ...).

:func:`load` parses and checks the file's form; :func:`validate` then resolves every run with
:func:`aff_bringup.runconfig.resolve`, the checks of ``aff-sitl run --config``, so a bad
``node.param`` or level is one ConfigError line before any run starts.
"""

import dataclasses
import hashlib
import itertools
import json
import math
import os

import numpy as np

from aff_common.config import ConfigError

SHORTHANDS = {
    # factor -> (node, parameter) it sets; FLAGS are aff-sitl run's flags.
    'los_preset': ('los_sensor', 'preset'),
    'wind_speed': ('plant', 'wind.steady_ned'),
    'turbulence': ('plant', 'wind.turbulence'),
}
FLAGS = ('seed', 'plant', 'guidance', 'scenario', 'navigation', 'sensors', 'datalink',
         'formation')
FILE_FLAGS = ('scenario', 'formation')
"""Flags whose level may be a file, relative to the campaign file."""
TOP_KEYS = ('name', 'duration', 'config', 'sample', 'factors')


def _node_names():
    from .. import graph
    names = [n.name for n in graph.NODES]
    return tuple(names + [n.name for n in graph.OPTIONAL_NODES if n.name not in names])


NODES = _node_names()
"""Every node of the graph: each one's parameters are ``node.param`` factors."""


@dataclasses.dataclass(frozen=True)
class Run:
    """
    One run of a campaign.

    Attributes
    ----------
    run_id : str
        Stable name of the run, from its factor levels, the duration and the base parameter
        file's values (a resumed campaign finds its row; a changed run gets a new one).
    factors : dict
        ``{factor: level}`` of this run, in the file's factor order.
    seed : int
        Seed of every noise source (``aff-sitl run --seed``).
    plant, guidance, scenario, navigation, sensors, datalink, formation : str or None
        The run flags (None: the default); ``formation`` is a formation file's path.
    overrides : dict
        ``{node: {param: value}}``: the base config file's values and the ``node.param``
        factors, the parameter file the run starts from.
    duration : float
        Simulated time [s].

    """

    run_id: str
    factors: dict
    seed: int
    plant: object
    guidance: object
    scenario: object
    overrides: dict
    duration: float
    navigation: object = None
    sensors: object = None
    datalink: object = None
    formation: object = None

    def resolve(self):
        """Return the run's :class:`aff_bringup.runconfig.RunConfig` (ConfigError if bad)."""
        from .. import formation, runconfig
        return runconfig.resolve(
            scenario=self.scenario, plant=self.plant, guidance=self.guidance,
            duration=self.duration, seed=self.seed, overrides=self.overrides,
            navigation=self.navigation or 'truth', sensors=self.sensors,
            datalink=self.datalink,
            formation=formation.load_formation(self.formation) if self.formation else None)


@dataclasses.dataclass(frozen=True)
class Campaign:
    """A parsed campaign file: its name, factors and the runs they make."""

    name: str
    path: str
    duration: float
    factors: dict
    runs: tuple


def _level_ok(level):
    scalar = (str, int, float, bool)
    if isinstance(level, float) and not math.isfinite(level):
        return False
    if isinstance(level, (list, tuple)):
        return all(isinstance(x, (int, float)) and not isinstance(x, bool)
                   and math.isfinite(x) for x in level)
    return isinstance(level, scalar)


def _levels(name, value, where):
    """Return the list of levels of factor ``name`` (ConfigError for a bad form)."""
    if name in ('seed', 'seeds') and isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise ConfigError(f'{where}: factors.{name}: a seed count must be >= 1, got '
                              f'{value}: the grid is empty')
        return list(range(value))
    if not isinstance(value, list):
        raise ConfigError(f'{where}: factors.{name}: expected a list of levels, got {value!r}')
    if not value:
        raise ConfigError(f'{where}: factors.{name}: no levels: the grid is empty')
    for level in value:
        if not _level_ok(level):
            raise ConfigError(f'{where}: factors.{name}: level {level!r} is not a number, '
                              f'string, boolean or list of numbers')
    if len({json.dumps(v) for v in value}) != len(value):
        raise ConfigError(f'{where}: factors.{name}: a level is given twice')
    if name in ('seed', 'seeds') and not all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value):
        raise ConfigError(f'{where}: factors.{name}: seeds are whole numbers >= 0, got '
                          f'{value!r}')
    if name == 'wind_speed' and not all(
            isinstance(s, (int, float)) and not isinstance(s, bool) for s in value):
        raise ConfigError(f'{where}: factors.wind_speed: levels are speeds [m/s], got '
                          f'{value!r}')
    return value


def _target(name, where):
    """Return what factor ``name`` sets: a flag name or a (node, parameter) pair."""
    if name == 'seeds':
        return 'seed'
    if name in FLAGS:
        return name
    if name in SHORTHANDS:
        return SHORTHANDS[name]
    node, dot, param = name.partition('.')
    if dot and param:
        if node not in NODES:
            raise ConfigError(f'{where}: factors.{name}: unknown node {node!r}; choose one '
                              f'of: {", ".join(NODES)}')
        return node, param
    raise ConfigError(f'{where}: factors.{name}: unknown factor; choose one of: '
                      f'{", ".join(FLAGS + tuple(SHORTHANDS))} or node.param')


def _file_level(flag, level, base_dir):
    """Return a scenario or formation level: a named scenario, or its file's path."""
    from aff_sim.leader import SCENARIOS
    if (flag == 'scenario' and level in SCENARIOS) or os.path.isabs(level):
        return level
    return os.path.normpath(os.path.join(base_dir, level))


def _run(factors, targets, base, duration, base_dir):
    """Return the Run of one grid point ``factors`` ({factor: level})."""
    flags = dict.fromkeys(FLAGS)
    flags['seed'] = 0
    overrides = {node: dict(values) for node, values in base.items()}
    for name, level in factors.items():
        target = targets[name]
        if name == 'wind_speed':
            level = (float(level), 0.0, 0.0)
        if isinstance(level, list):
            level = tuple(level)
        if isinstance(target, str):
            flags[target] = _file_level(target, level, base_dir) if target in FILE_FLAGS \
                and isinstance(level, str) else level
        else:
            overrides.setdefault(target[0], {})[target[1]] = level
    # The id covers everything that makes the run: a changed duration or base file is a new run.
    key = json.dumps({'factors': factors, 'duration': duration, 'base': base}, sort_keys=True,
                     default=list)
    run_id = 'r' + hashlib.sha1(key.encode()).hexdigest()[:10]
    return Run(run_id, dict(factors), flags['seed'], flags['plant'], flags['guidance'],
               flags['scenario'], overrides, duration, flags['navigation'], flags['sensors'],
               flags['datalink'], flags['formation'])


def _sample(grid, sample, where):
    if sample in (None, 'grid'):
        return grid
    if not (isinstance(sample, dict) and set(sample) <= {'random', 'seed'}
            and 'random' in sample):
        raise ConfigError(f'{where}: sample: expected grid or {{random: N, seed: S}}, got '
                          f'{sample!r}')
    n, seed = sample['random'], sample.get('seed', 0)
    for key, value in (('random', n), ('seed', seed)):
        if isinstance(value, bool) or not isinstance(value, int) or value < (key == 'random'):
            raise ConfigError(f'{where}: sample.{key}: expected a whole number '
                              f'>= {int(key == "random")}, got {value!r}')
    if n > len(grid):
        raise ConfigError(f'{where}: sample.random: {n} runs asked of a grid of {len(grid)}')
    picked = np.random.default_rng(seed).choice(len(grid), size=n, replace=False)
    return [grid[i] for i in sorted(picked)]


def load(path):
    """
    Read and check a campaign file; return its :class:`Campaign`.

    Raises ConfigError (one line naming the key, the value and what is allowed) for a missing
    or unreadable file, an unknown top-level key or factor, two factors that set the same
    thing, a factor without levels, a bad level, or a bad sample. The runs' parameters are
    not checked yet: :func:`validate` does that.
    """
    from .. import runconfig
    content = runconfig.read_yaml(path, 'campaign')
    where = f'campaign {path}'
    if not isinstance(content, dict):
        raise ConfigError(f'{where}: expected a mapping with {", ".join(TOP_KEYS)}')
    unknown = sorted(set(map(str, content)) - set(TOP_KEYS))
    if unknown:
        raise ConfigError(f'{where}: unknown key {unknown[0]!r}; allowed keys: '
                          f'{", ".join(TOP_KEYS)}')
    base_dir = os.path.dirname(os.path.abspath(path))
    name = content.get('name', os.path.splitext(os.path.basename(path))[0])
    if not isinstance(name, str) or not name or '/' in name or name.startswith('.'):
        raise ConfigError(f'{where}: name: expected a directory name, got {name!r}')
    duration = content.get('duration', 200.0)
    if isinstance(duration, bool) or not isinstance(duration, (int, float)) or \
            not 0 < duration < math.inf:
        raise ConfigError(f'{where}: duration: expected seconds > 0, got {duration!r}')
    base = {}
    if content.get('config') is not None:
        config = content['config']
        if not isinstance(config, str):
            raise ConfigError(f'{where}: config: expected a file name, got {config!r}')
        base = runconfig.load_parameter_file(os.path.join(base_dir, config))
    factors = content.get('factors')
    if not isinstance(factors, dict) or not factors:
        raise ConfigError(f'{where}: factors: expected a mapping of factors to their levels')
    levels, targets, seen = {}, {}, {}
    for key, value in factors.items():
        factor = str(key)
        target = _target(factor, where)
        if target in seen or (target == ('guidance', 'mode') and 'guidance' in seen) or (
                target == 'guidance' and ('guidance', 'mode') in seen):
            raise ConfigError(f'{where}: factors.{factor}: sets what factors.'
                              f'{seen.get(target, "guidance")} sets already')
        seen[target] = factor
        targets[factor] = target
        levels[factor] = _levels(factor, value, where)
    grid = [dict(zip(levels, combo)) for combo in itertools.product(*levels.values())]
    grid = _sample(grid, content.get('sample'), where)
    runs = tuple(_run(f, targets, base, float(duration), base_dir) for f in grid)
    return Campaign(name, os.path.abspath(path), float(duration), levels, runs)


def validate(campaign):
    """
    Resolve every run's configuration (as ``aff-sitl run`` does); ConfigError if one fails.

    The message names the campaign file and the run's factor levels before the reason.
    """
    from ..runconfig import NoWindModel
    for run in campaign.runs:
        try:
            run.resolve()
        except NoWindModel as exc:
            # Name the factor that set the wind, if one did (else the base config file).
            setting = tuple(exc.key.split('.', 1))
            factor = next((f for f in run.factors
                           if _target(f, campaign.path) == setting), None)
            if factor is None:
                raise ConfigError(f'campaign {campaign.path}: {exc}') from None
            raise ConfigError(
                f'campaign {campaign.path}: factors.{factor}: level '
                f'{run.factors[factor]!r} on the point_mass plant: the point mass has no wind '
                'model (it flies in still air); wind and turbulence act on the helicopter '
                'only: give these levels to runs with plant: [helicopter]') from None
        except ConfigError as exc:
            levels = ', '.join(f'{k}={v}' for k, v in run.factors.items())
            raise ConfigError(f'campaign {campaign.path}: run {levels}: {exc}') from None
