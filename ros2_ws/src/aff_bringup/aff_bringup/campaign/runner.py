"""
Run a campaign's runs on Dask and keep its results table.

The tasks go to a ``distributed`` cluster: an embedded ``LocalCluster`` (one single-threaded
worker process per core) by default, or an existing scheduler (``tcp://HOST:PORT``). Dask
schedules, retries the task of a worker that died on another one, and returns each run's row
as it finishes; this module only writes the rows.

The table (``campaigns/<name>/results.parquet`` and ``results.csv``) is rewritten, whole and
atomically, after every finished run, so an interrupted campaign loses no finished run, and a
campaign started again skips every run whose row exists (by ``run_id``, from its factor
levels). Each run's range trace (t, R, R_com) goes to ``runs/<run_id>/trace.json`` for the
report; the graph engine's bags stay in ``runs/<run_id>/bag`` as ``--keep-bags`` says.

Runs are handed to Dask a few at a time (one per worker thread in flight), so that the
campaign can stop starting runs. A full disk (a run that exits 3, or a table that does not
fit) is not a failure of one run: the campaign writes the row with its reason (it holds
``campaigns/<name>/.disk_reserve``, 1 MiB, from its start to be sure it can), starts no new
run, lets those in flight end, and stops (:class:`CampaignDiskFull`). Started again with space
on the disk, it flies the runs stopped by the full disk again, and those never started.
"""

import contextlib
import json
import os
import shutil
import time

from aff_recording.bag import DISK_FULL_EXIT, DiskFull, hold_space

from . import engines

RESULTS = 'results.parquet'
INTERRUPTED = 130
"""Exit code of an ``aff-sitl run`` stopped by Ctrl-C."""
CSV = 'results.csv'
FIRST_COLUMNS = ('run_id', 'engine', 'status', 'exit_code', 'reason', 'wall_time_s',
                 'domain_id')


class SchedulerUnreachable(Exception):
    """``--scheduler`` names no running Dask scheduler."""


class CampaignMismatch(Exception):
    """The campaign directory holds rows that the campaign cannot resume (another engine)."""


class CampaignDiskFull(Exception):
    """The disk filled: the campaign started no new run; its one-line reason, its rows."""

    def __init__(self, reason, rows=(), failed=0):
        super().__init__(reason)
        self.rows, self.failed = list(rows), failed


RESERVE_FILE = '.disk_reserve'
RESERVE_BYTES = 1024 * 1024
"""Space the campaign holds while it runs, freed to write the table when the disk is full."""


def _reserve_size(camp_dir):
    # Room for the table twice over (written beside the old one, then renamed).
    sizes = [os.path.getsize(os.path.join(camp_dir, n)) for n in (RESULTS, CSV)
             if os.path.exists(os.path.join(camp_dir, n))]
    return max(RESERVE_BYTES, 2 * sum(sizes))


def _level(value):
    # A list level (a vector parameter) is one JSON cell; everything else is a plain cell.
    return json.dumps(value) if isinstance(value, (list, tuple)) else value


def read_rows(camp_dir):
    """Return the rows of ``campaigns/<name>/results.parquet`` (empty if there is none)."""
    import pyarrow.parquet as pq
    path = os.path.join(camp_dir, RESULTS)
    return pq.read_table(path).to_pylist() if os.path.exists(path) else []


def write_rows(camp_dir, rows, factors):
    """Write the table (Parquet and CSV, atomically); columns: run, factors, metrics."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq
    names = list(FIRST_COLUMNS) + [f for f in factors if f not in FIRST_COLUMNS]
    if 'seed' not in names:
        names.append('seed')
    for row in rows:
        names += [k for k in row if k not in names]
    table = pa.Table.from_pylist([{k: row.get(k) for k in names} for row in rows])
    for name, write in ((RESULTS, pq.write_table), (CSV, pacsv.write_csv)):
        tmp = os.path.join(camp_dir, f'.{name}.tmp')
        try:
            write(table, tmp)
        except OSError as exc:
            with contextlib.suppress(OSError):  # a full disk: leave no half table behind
                os.remove(tmp)
            full = DiskFull.from_error(exc, os.path.join(camp_dir, name))
            if full is not None:
                raise full from None  # pyarrow's error names no file
            raise
        os.replace(tmp, os.path.join(camp_dir, name))


def _client(scheduler, workers):
    from distributed import Client, LocalCluster
    if scheduler is None:
        # Its HTTP server on a free port: several campaigns (and tests) run side by side.
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, dashboard_address=':0')
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout='5s'), None
    except (OSError, TimeoutError, ValueError) as exc:
        raise SchedulerUnreachable(f'--scheduler {scheduler}: no Dask scheduler there '
                                   f'({type(exc).__name__}: {exc})') from None


def _fmt_eta(seconds):
    seconds = int(round(seconds))
    return f'{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}'


def run_campaign(campaign, out_root, engine='inprocess', scheduler=None, keep_bags='failed',
                 workers=None, say=print, processes=engines.GRAPH_PROCESSES):
    """
    Fly every run of ``campaign`` that has no row yet; return ``(rows, failed this time)``.

    Parameters
    ----------
    campaign : aff_bringup.campaign.spec.Campaign
        The validated campaign.
    out_root : str
        Directory of campaigns; this one goes to ``<out_root>/<name>/``.
    engine : {'inprocess', 'graph'}
        How each run is flown (:mod:`.engines`).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running Dask scheduler; an embedded LocalCluster otherwise.
    keep_bags : {'failed', 'all', 'none'}
        Graph engine: which runs keep their bag.
    workers : int, optional
        Workers of the embedded cluster (default: one per core).
    say : callable
        Where the progress lines go.
    processes : {'one', 'per-node'}
        Graph engine: the nodes of a run composed in one process (default) or each its own.

    Raises
    ------
    SchedulerUnreachable, CampaignMismatch
        Before any run starts.
    CampaignDiskFull
        The disk filled: no new run was started (the rows written are in the table).

    """
    camp_dir = os.path.abspath(os.path.join(out_root, campaign.name))
    rows = read_rows(camp_dir)
    engines_there = {row['engine'] for row in rows} - {engine}
    if engines_there:
        raise CampaignMismatch(f'{camp_dir} holds rows of the {engines_there.pop()} engine; '
                               f'resume it with that engine or choose another --out')
    stopped = [row for row in rows if row['exit_code'] == DISK_FULL_EXIT]
    rows = [row for row in rows if row['exit_code'] != DISK_FULL_EXIT]
    done = {row['run_id'] for row in rows}
    todo = [run for run in campaign.runs if run.run_id not in done]
    total = len(campaign.runs)
    if done or stopped:
        again = f' ({len(stopped)} stopped by a full disk run again)' if stopped else ''
        say(f'[campaign] {campaign.name}: {len(done)} of {total} runs have a row already; '
            f'{len(todo)} to run{again}')
    if not todo:
        return rows, 0
    client, cluster = _client(scheduler, workers)  # before anything is written
    reserve = os.path.join(camp_dir, RESERVE_FILE)
    full = None  # the one line of a full disk: no new run starts
    try:
        try:
            os.makedirs(os.path.join(camp_dir, 'runs'), exist_ok=True)
            with open(os.path.join(camp_dir, 'factors.json'), 'w', encoding='utf-8') as f:
                json.dump(list(campaign.factors), f)  # what the report groups by
            shutil.copyfile(campaign.path, os.path.join(camp_dir, 'campaign.yaml'))
            hold_space(reserve, _reserve_size(camp_dir))
        except OSError as exc:
            full = DiskFull.from_error(exc, reserve)
            if full is None:
                raise
            raise CampaignDiskFull(str(full), rows) from None
        failed = _fly(client, campaign, camp_dir, engine, keep_bags, processes, rows, todo,
                      scheduler, say)
    except _Stopped as stop:
        failed, full = stop.failed, stop.reason
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        with contextlib.suppress(FileNotFoundError):
            os.remove(reserve)
    if full is not None:
        raise CampaignDiskFull(full, rows, failed)
    return rows, failed


class _Stopped(Exception):
    """A full disk stopped the campaign (reason: its one line; failed: this session's)."""

    def __init__(self, reason, failed):
        super().__init__(reason)
        self.reason, self.failed = reason, failed


def _fly(client, campaign, camp_dir, engine, keep_bags, processes, rows, todo, scheduler, say):
    """Hand the runs to Dask, write each row as it comes; return the number that failed."""
    from distributed import as_completed
    total = len(campaign.runs)
    layout = f', --processes {processes}' if engine == 'graph' else ''
    say(f'[campaign] {campaign.name}: {len(todo)} runs ({engine}{layout}) on '
        f'{len(client.scheduler_info()["workers"])} Dask workers '
        f'({scheduler or "embedded LocalCluster"})')
    waiting, by_key, running = list(reversed(todo)), {}, as_completed()
    full = None

    def start_runs():
        # One run in flight per worker thread (a worker that joins gets work at once).
        slots = max(1, sum(client.nthreads().values()))
        while waiting and full is None and running.count() < slots:
            run = waiting.pop()
            future = client.submit(engines.execute, run, engine,
                                   os.path.join(camp_dir, 'runs', run.run_id), keep_bags,
                                   processes, key=f'aff-run-{run.run_id}-{engine}', pure=False)
            by_key[future.key] = run
            running.add(future)

    failed, start = 0, time.monotonic()
    start_runs()
    for finished, future in enumerate(running, 1):
        run = by_key[future.key]
        result = future.result()
        if result['row']['exit_code'] == INTERRUPTED:
            # A graph run that got the terminal's Ctrl-C: not a result; resume runs it.
            say(f'[campaign] {run.run_id} was interrupted; it has no row')
            start_runs()
            continue
        row = {'run_id': run.run_id, 'engine': engine, 'seed': run.seed,
               **{k: _level(v) for k, v in run.factors.items()}, **result['row']}
        if row['exit_code'] == DISK_FULL_EXIT and full is None:
            full = f'run {run.run_id}: ' + row['reason'].removeprefix('aff-sitl: run failed: ')
            _free(camp_dir)
        try:
            _keep(camp_dir, campaign, rows, row, result['trace'])
        except OSError as exc:
            line = DiskFull.from_error(exc, camp_dir)
            if line is None:
                raise
            full = full or str(line)
            _free(camp_dir)
            try:  # the row without its trace would be a run the report cannot draw
                write_rows(camp_dir, rows, campaign.factors)
            except OSError as again:
                if DiskFull.from_error(again) is None:
                    raise
                full = f'{full}; not even the table fits (it keeps the rows before)'
            say(f'[campaign] no room for the row of {run.run_id}: {line}; it runs again '
                'when the campaign is resumed')
            continue
        failed += row['status'] != 'ok'
        left = len(todo) - finished
        eta = (time.monotonic() - start) / finished * left
        levels = ' '.join(f'{k}={v}' for k, v in run.factors.items())
        what = (f'ok, {row["wall_time_s"]:.1f} s' if row['status'] == 'ok'
                else f'FAILED: {row["reason"]}')
        say(f'[campaign] {len(rows)}/{total} done, {failed} failed, {left} left, ETA '
            f'{_fmt_eta(eta)} | {run.run_id} {levels}: {what}')
        if full is not None and running.count():
            say(f'[campaign] the disk is full: no new run starts; waiting for the '
                f'{running.count()} in flight')
        start_runs()
    if full is not None:
        raise _Stopped(full, failed)
    return failed


def _keep(camp_dir, campaign, rows, row, trace):
    """Write a finished run's trace and the table with its row (OSError if it fails)."""
    if trace is not None:
        trace_dir = os.path.join(camp_dir, 'runs', row['run_id'])
        os.makedirs(trace_dir, exist_ok=True)
        path = os.path.join(trace_dir, 'trace.json')
        try:
            with open(path, 'w', encoding='utf-8') as f:
                json.dump(trace, f)
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.remove(path)
            raise DiskFull.from_error(exc, path) or exc from None
    rows.append(row)
    try:
        write_rows(camp_dir, rows, campaign.factors)
    except OSError:
        rows.pop()
        raise


def _free(camp_dir):
    """Give the campaign's reserved space back: the table must still fit."""
    with contextlib.suppress(FileNotFoundError):
        os.remove(os.path.join(camp_dir, RESERVE_FILE))
