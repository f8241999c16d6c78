"""
The two engines of a campaign run: the in-process loop and the real node graph.

Both return the same thing, the run's summary (:func:`aff_recording.summary.summarize`, one
code path for both) and its range trace, so their rows compare directly:

* ``inprocess`` resolves the run's configuration as ``aff-sitl run`` does and flies it with
  :func:`aff_bringup.engine.fly` (every node's own tick on the graph's schedule, no
  middleware), whose recorded messages the summary reads as it reads a bag;
* ``graph`` starts ``aff-sitl run`` in a subprocess with the run's parameter file and its own
  out directory; the run leases a ROS domain of its own (:class:`aff_common.ros.domain.
  DomainLease`: a flock per id on the machine, so no two runs of any worker share one) and
  the summary is read back from its bag.

Every function here runs on a Dask worker: arguments and results are plain data.
"""

import contextlib
import json
import os
import shutil
import subprocess
import sys
import time

import yaml

ENGINES = ('inprocess', 'graph')
KEEP_BAGS = ('failed', 'all', 'none')
GRAPH_PROCESSES = 'one'
"""The graph engine's default layout: the nodes composed, at about half the CPU of a process
per node and with the same bags (tests/test_composed.py), as ``aff-sitl demo``."""


def _trace(series):
    """Return the range trace kept for the report: t [s], R, R_com [m] on the guidance ticks."""
    return {'t': series['t'].tolist(), 'R': series['R'].tolist(),
            'R_com': series['sig_R_com'].tolist()}


def _trace_of(source, config):
    """Return the range trace of the run's (first) follower from a bag or an engine's record."""
    from aff_recording.summary import load_series
    target = config.formation.targets[0] if config.formation else '/leader'
    return _trace(load_series(source, config.namespaces[0], target))


def run_inprocess(run):
    """Return ``(summary, trace, extra)`` of a :class:`.spec.Run` flown in process."""
    from aff_recording.summary import summarize

    from ..engine import fly
    config = run.resolve()
    flight = fly(config)
    return summarize(flight.bag), _trace_of(flight.bag, config), {}


def parameter_file(run, path):
    """Write the run's ``{node: {param: value}}`` as a ROS 2 parameter file at ``path``."""
    content = {node: {'ros__parameters': {k: list(v) if isinstance(v, tuple) else v
                                          for k, v in values.items()}}
               for node, values in run.overrides.items() if values}
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump(content, f, sort_keys=True)


def graph_command(run, run_dir, processes=GRAPH_PROCESSES):
    """
    Return the ``aff-sitl run`` command line of a run (bag in ``<run_dir>/bag``).

    ``processes`` is its ``--processes`` layout (:data:`aff_bringup.graph.PROCESS_LAYOUTS`).
    """
    params = os.path.join(run_dir, 'params.yaml')
    cmd = [sys.executable, '-m', 'aff_bringup.cli', 'run', '--config', params,
           '--seed', str(run.seed), '--duration', repr(run.duration),
           '--out', os.path.join(run_dir, 'bag'), '--no-plot', '--processes', processes]
    for flag, value in (('--plant', run.plant), ('--guidance', run.guidance),
                        ('--scenario', run.scenario), ('--navigation', run.navigation),
                        ('--sensors', run.sensors), ('--datalink', run.datalink),
                        ('--formation', run.formation)):
        if value is not None:
            cmd += [flag, str(value)]
    return cmd


class GraphRunFailed(Exception):
    """``aff-sitl run`` exited non-zero; the message is its last line of error output."""

    def __init__(self, code, reason):
        super().__init__(reason)
        self.code = code


def run_graph(run, run_dir, processes=GRAPH_PROCESSES):
    """Return ``(summary, trace, extra)`` of a run flown as ``aff-sitl run`` in a subprocess."""
    os.makedirs(run_dir, exist_ok=True)
    bag_dir = os.path.join(run_dir, 'bag')
    if os.path.exists(bag_dir):  # a run interrupted before its row was written: again
        shutil.rmtree(bag_dir)
    parameter_file(run, os.path.join(run_dir, 'params.yaml'))
    log = open(os.path.join(run_dir, 'run.log'), 'w', encoding='utf-8')
    try:
        proc = subprocess.run(graph_command(run, run_dir, processes), stdout=log,
                              stderr=subprocess.PIPE, text=True, check=False)
        with contextlib.suppress(OSError):  # a full disk: the reason is kept all the same
            log.write(proc.stderr)
    finally:
        with contextlib.suppress(OSError):
            log.close()
    if proc.returncode != 0:
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        raise GraphRunFailed(proc.returncode, lines[-1] if lines else
                             f'aff-sitl run exited {proc.returncode}')
    with open(os.path.join(bag_dir, 'summary.json'), encoding='utf-8') as f:
        report = json.load(f)
    return report, _trace_of(bag_dir, run.resolve()), {'domain_id': report.get('domain_id')}


def execute(run, engine, run_dir, keep_bags, processes=GRAPH_PROCESSES):
    """
    Fly one run with ``engine``; return its result row (never raises for a failed run).

    ``keep_bags`` and ``processes`` (the node layout) are the graph engine's.

    Returns
    -------
    dict
        ``row`` (the table row but the factors: status, exit code, reason, wall time,
        metrics) and ``trace`` (None for a failed run).

    """
    from aff_common.config import ConfigError
    from aff_recording.bag import DISK_FULL_EXIT, DiskFull
    start = time.perf_counter()
    trace, report, extra = None, None, {}
    status, code, reason = 'ok', 0, ''
    try:
        report, trace, extra = (run_graph(run, run_dir, processes) if engine == 'graph'
                                else run_inprocess(run))
    except GraphRunFailed as exc:
        status, code, reason = 'failed', exc.code, str(exc)
    except ConfigError as exc:
        status, code, reason = 'failed', 2, str(exc)
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, the campaign goes on
        full = DiskFull.from_error(exc, run_dir)  # its parameter file, its log
        status, code, reason = ('failed', DISK_FULL_EXIT, str(full)) if full else (
            'failed', 1, f'{type(exc).__name__}: {exc}')
    bag_dir = os.path.join(run_dir, 'bag')
    if engine == 'graph' and os.path.isdir(bag_dir) and (
            keep_bags == 'none' or (keep_bags == 'failed' and status == 'ok')):
        shutil.rmtree(bag_dir, ignore_errors=True)
    row = {'status': status, 'exit_code': code, 'reason': reason,
           'wall_time_s': time.perf_counter() - start, 'domain_id': extra.get('domain_id')}
    row.update(metrics(report))
    return {'row': row, 'trace': trace}


def _phase_columns(report):
    columns = {}
    for i, phase in enumerate(report['phases']):
        stats = phase['range_error'] and phase['range_error']['ft']
        for key in ('mean', 'rms', 'max_abs'):
            columns[f'phase{i + 1}_{phase["phase"]}_{key}_ft'] = stats[key] if stats else None
    return columns


def metrics(report):
    """
    Return the table's metric columns of a summary (None: no summary, a failed run).

    Feet, as the paper: per phase of the leader's manoeuvre ``phase<i>_<kind>_{mean,rms,
    max_abs}_ft`` of R - R_com; ``settled_{mean,rms,max_abs}_ft`` for t > 30 s;
    ``max_abs_range_error_ft`` over the whole run; and the summary's scalar metrics. A
    formation's are its first follower's, and ``min_separation_ft`` of any two vehicles.
    """
    if report is None:
        return {}
    extra = {}
    if 'followers' in report:  # a formation: its first follower's figures, the separation
        separation = report['min_separation']
        extra['min_separation_ft'] = separation['min_ft'] if separation else None
        report = {**report['followers'][report['formation']['namespaces'][0]],
                  'duration_s': report['duration_s']}
    settled = report['settled_range_error']
    columns = {f'settled_{k}_ft': settled['ft'][k] if settled else None
               for k in ('mean', 'rms', 'max_abs')}
    maxima = [p['range_error']['ft']['max_abs'] for p in report['phases'] if p['range_error']]
    columns['max_abs_range_error_ft'] = max(maxima) if maxima else None
    columns.update(_phase_columns(report))
    for i, turn in enumerate(report['turn_peak_errors']):
        columns[f'turn{i + 1}_peak_abs_range_error_ft'] = turn['peak_abs_range_error_ft']
    for key in ('legs_mean_range_offset_ft', 'final_window_max_abs_range_error_ft',
                'hedged_error_rms_ft', 'nn_vs_leader_los_velocity_rms_ftps',
                'max_abs_roll_deg_after_15s', 'max_abs_pitch_deg_after_15s',
                'max_heading_error_deg_outside_turn_entries', 'final_range_ft',
                'max_weight_norm', 'duration_s'):
        columns[key] = report.get(key)
    columns.update(extra)
    return columns
