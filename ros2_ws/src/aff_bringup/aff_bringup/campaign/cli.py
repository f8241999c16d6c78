"""
``aff-sitl campaign``: fly a campaign file's runs on Dask, then write its table and report.

``aff-sitl campaign FILE.yaml [--engine inprocess|graph] [--scheduler tcp://HOST:PORT]
[--keep-bags failed|all|none] [--processes one|per-node] [--out DIR] [--workers N]`` and
``aff-sitl campaign report DIR``.

Exit codes: 0 every run succeeded; 2 bad input (a bad campaign file or parameter, an
unreachable scheduler: nothing was started); 3 the disk is full (the campaign started no new
run; with space, the same command resumes, the runs the full disk stopped included); 130
interrupted (the finished rows are kept; the same command resumes); otherwise 10 + the number
of failed runs (capped at 110), so ``$? - 10`` says how many failed.
"""

import os
import sys

from aff_common.config import ConfigError
from aff_recording.bag import DISK_FULL_EXIT, DiskFull

from ..graph import PROCESS_LAYOUTS
from .engines import ENGINES, GRAPH_PROCESSES, KEEP_BAGS

EXIT_USAGE, EXIT_INTERRUPTED, EXIT_FAILED_BASE, MAX_COUNTED = 2, 130, 10, 100


def add_parser(sub):
    """Add the ``campaign`` subcommand to aff-sitl's subparsers."""
    p = sub.add_parser('campaign', help='many runs (factors x levels) on Dask: table, report',
                       description='Fly every run of a campaign file (factors and their '
                                   'levels: seeds, guidance mode, plant, scenario, '
                                   'node.param, wind, sensor preset) on Dask, one row per '
                                   'run in <out>/<name>/results.parquet and .csv, then the '
                                   'report (percentiles per level, PNG plots). "campaign '
                                   'report DIR" redraws the report of a campaign directory.',
                       epilog='exit codes: 0 every run succeeded; 2 bad input (nothing '
                              'started); 3 the disk is full (no new run started; with space '
                              'the same command resumes); 130 interrupted; otherwise 10 + the '
                              'number of failed runs (at most 110)')
    p.add_argument('file', metavar='FILE.yaml|report',
                   help='the campaign file, or "report" followed by a campaign directory')
    p.add_argument('dir', nargs='?', metavar='DIR', help='with "report": the directory')
    p.add_argument('--engine', default='inprocess', choices=ENGINES,
                   help='inprocess: the in-process loop, fast screening (default); graph: '
                        'each run as aff-sitl run, the real node graph, in its own ROS domain')
    p.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                   help='an existing Dask scheduler (default: an embedded LocalCluster, one '
                        'worker process per core)')
    p.add_argument('--workers', type=int, metavar='N',
                   help='workers of the embedded cluster (default: one per core)')
    p.add_argument('--keep-bags', default='failed', choices=KEEP_BAGS,
                   help='graph engine: keep the bags of the failed runs (default), all, none')
    p.add_argument('--processes', choices=PROCESS_LAYOUTS,
                   help=f'graph engine: {GRAPH_PROCESSES}: the nodes of a run composed in one '
                        'container process (default; about half the CPU, the same bags); '
                        'per-node: each node its own process, as on the flight computers')
    p.add_argument('--out', default='campaigns', metavar='DIR',
                   help='campaigns directory (default campaigns/): <DIR>/<name>/')


def _error(text):
    print(f'aff-sitl: error: {text}', file=sys.stderr)
    return EXIT_USAGE


def main(args):
    """Run ``aff-sitl campaign``; return the exit code."""
    from . import report, runner, spec
    if args.file == 'report':
        if not args.dir or not os.path.isdir(args.dir):
            return _error(f'campaign report: expected a campaign directory, got {args.dir!r}')
        try:
            print(report.make_report(args.dir))
        except (FileNotFoundError, OSError, ValueError) as exc:
            return _error(f'campaign report: {exc}')
        return 0
    if args.dir is not None:
        return _error(f'campaign: unexpected argument {args.dir!r}')
    if args.workers is not None and args.workers < 1:
        return _error(f'--workers: expected a whole number >= 1, got {args.workers}')
    if args.processes is not None and args.engine != 'graph':
        return _error(f'--processes {args.processes}: only with --engine graph (the '
                      f'{args.engine} engine runs no processes per node)')
    try:
        campaign = spec.load(args.file)
        spec.validate(campaign)
    except ConfigError as exc:
        return _error(exc)
    try:
        rows, failed = runner.run_campaign(campaign, args.out, args.engine, args.scheduler,
                                           args.keep_bags, args.workers,
                                           processes=args.processes or GRAPH_PROCESSES)
    except (runner.SchedulerUnreachable, runner.CampaignMismatch) as exc:
        return _error(exc)
    except KeyboardInterrupt:
        print(f'\naff-sitl: campaign interrupted; finished runs are in '
              f'{os.path.join(args.out, campaign.name)} and the same command resumes',
              file=sys.stderr)
        return EXIT_INTERRUPTED
    except runner.CampaignDiskFull as exc:
        print(f'aff-sitl: campaign stopped, no new run started: {exc}; {len(exc.rows)} of '
              f'{len(campaign.runs)} runs have a row in '
              f'{os.path.join(args.out, campaign.name)}; with space on the disk the same '
              f'command resumes', file=sys.stderr)
        return DISK_FULL_EXIT
    camp_dir = os.path.join(args.out, campaign.name)
    try:
        print(report.make_report(camp_dir))
    except OSError as exc:
        full = DiskFull.from_error(exc, camp_dir)
        if full is None:
            raise
        print(f'aff-sitl: every run has its row, but the report does not fit: {full}',
              file=sys.stderr)
        return DISK_FULL_EXIT
    all_failed = sum(r['status'] != 'ok' for r in rows)
    print(f'table: {camp_dir}/results.parquet (.csv); report and plots: {camp_dir}/')
    if all_failed:
        print(f'aff-sitl: {all_failed} of {len(rows)} runs failed ({failed} in this '
              f'session); their reasons are in the table', file=sys.stderr)
        return EXIT_FAILED_BASE + min(all_failed, MAX_COUNTED)
    return 0
