"""
One run from Python (a notebook, a script): fly it on either engine, get a table and a summary.

:func:`fly` takes what ``aff-sitl run`` takes (its flags as keywords, a parameter file's
``{node: {param: value}}`` as ``overrides``), resolves the run as the command does, flies it
in process (:func:`aff_bringup.engine.fly`) or as the real node graph (``aff-sitl run`` in a
subprocess, its bag kept), and reads the result back with the code the command's summary uses:

>>> from aff_bringup.notebook import fly
>>> run = fly(plant='helicopter', duration=60, datalink='lossy',
...           overrides={'los_sensor': {'preset': 'camera'}})
>>> run.table['t'], run.table['R'] - run.table['sig_R_com']     # [s], [m]
>>> run.table.dtype.names                                        # every column
>>> run.summary['settled_range_error']['ft']                     # the paper's figures

The two engines give the same bits on one machine (tests/test_engines.py), so a study can
screen in process and confirm a case on the graph. Units SI, frames NED (``docs/`` for each
column's definition: :func:`aff_recording.summary.load_series`).
"""

import dataclasses
import os
import tempfile

import numpy as np

ENGINES = ('inprocess', 'graph')


@dataclasses.dataclass
class FlownRun:
    """
    What :func:`fly` returns.

    Attributes
    ----------
    table : numpy.ndarray
        The (first) follower's series on the guidance ticks as a structured array, one named
        column each (``run.table['R']``): ``t`` [s]; ``leader_north``, ``leader_east``,
        ``follower_north``, ``follower_east`` [m]; ``leader_up``, ``follower_up`` [m, up];
        ``leader_speed`` [m/s]; ``leader_heading``, ``follower_heading``, ``follower_roll``,
        ``follower_pitch``, ``lambda`` [rad]; ``R`` [m]; ``leader_los_velocity`` [m/s]; and
        every guidance signal as ``sig_<name>`` (SI). ``pandas.DataFrame(run.table)`` makes
        a data frame of it.
    tables : dict of str to numpy.ndarray
        The same per follower namespace (one entry for a single follower).
    summary : dict
        The run's summary, as ``summary.json`` of ``aff-sitl run`` holds it.
    source : object
        The recording: the bag directory (graph) or the engine's messages in memory
        (:class:`aff_bringup.engine.MemoryBag`), for :mod:`aff_recording` readers.
    counters : dict
        In process: each node's counters (``{node key: {name: count}}``); graph: ``{}``
        (they are in the bag's logs and summary).

    """

    table: np.ndarray
    tables: dict
    summary: dict
    source: object
    counters: dict


def fly(engine='inprocess', *, overrides=None, out=None, processes='one', duration=None,
        seed=0, plant=None, guidance=None, scenario=None, navigation=None, sensors=None,
        datalink=None, formation=None):
    """
    Fly one run on ``engine`` and return its table and summary (:class:`FlownRun`).

    Parameters
    ----------
    engine : {'inprocess', 'graph'}
        ``inprocess``: every node's tick in this process, nothing written; ``graph``:
        ``aff-sitl run`` (real ROS 2 nodes, composed unless ``processes='per-node'``), its bag
        in ``out``.
    overrides : dict, optional
        ``{node: {param: value}}``, as a ``--config`` parameter file's ``ros__parameters``.
    out : str, optional
        Graph: the run's directory (its bag in ``<out>/bag``); default a new temporary
        directory, which is kept (``FlownRun.source`` names it).
    processes : {'one', 'per-node'}
        Graph: the node layout.
    duration, seed, plant, guidance, scenario, navigation, sensors, datalink, formation
        The ``aff-sitl run`` flags (``formation`` a formation file's path); None is the
        command's default. ``duration`` [s] defaults to the scenario's 200 s.

    Raises
    ------
    aff_common.config.ConfigError
        A run ``aff-sitl run`` would refuse (the message names the field and the fix), or an
        unknown engine.
    RuntimeError
        The graph run failed (its last line of error output; its log is in ``out``).

    """
    from aff_common.config import ConfigError, check_choice
    from aff_recording.summary import load_series, summarize

    from . import engine as inprocess
    from .campaign import engines, spec
    check_choice('fly', 'engine', engine, ENGINES)
    run = spec.Run('notebook', {}, seed, plant, guidance, scenario, overrides or {},
                   duration, navigation, sensors, datalink, formation)
    config = run.resolve()  # ConfigError before anything flies
    if run.duration is None:
        run = dataclasses.replace(run, duration=config.duration)
    if engine == 'inprocess':
        flight = inprocess.fly(config)
        source, counters, report = flight.bag, flight.counters, summarize(flight.bag)
    else:
        out = out or tempfile.mkdtemp(prefix='aff-run-')
        try:
            report, _, _ = engines.run_graph(run, out, processes)
        except engines.GraphRunFailed as exc:
            if exc.code == 2:
                raise ConfigError(str(exc)) from None
            raise RuntimeError(f'the graph run failed (exit {exc.code}): {exc}; its log: '
                               f'{os.path.join(out, "run.log")}') from None
        source, counters = os.path.join(out, 'bag'), {}
    targets = config.formation.targets if config.formation else ('/leader',)
    tables = {ns: table(load_series(source, ns, target))
              for ns, target in zip(config.namespaces, targets)}
    return FlownRun(tables[config.namespaces[0]], tables, report, source, counters)


def table(series):
    """
    Return a series dict (:func:`aff_recording.summary.load_series`) as a structured array.

    A (n, 2) North/East series ``x_ne`` becomes the columns ``x_north`` and ``x_east``.
    """
    columns = {}
    for key, values in series.items():
        values = np.asarray(values, dtype=float)
        if values.ndim == 2:
            stem = key[:-3] if key.endswith('_ne') else key
            columns[stem + '_north'], columns[stem + '_east'] = values[:, 0], values[:, 1]
        else:
            columns[key] = values
    rows = len(series['t'])
    out = np.empty(rows, dtype=[(name, float) for name in columns])
    for name, values in columns.items():
        out[name] = values
    return out
