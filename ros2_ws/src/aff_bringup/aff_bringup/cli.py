"""
``aff-sitl``: the command line of the AFF SITL.

``aff-sitl run``    one scenario as a ROS 2 node graph, recorded to MCAP and summarised;
``aff-sitl demo``   the paper scenario in the three guidance modes (``make demo``);
``aff-sitl trim``   helicopter trim and hover modes;
``aff-sitl replay`` republish a bag on its original topics (as ``ros2 bag play``);
``aff-sitl resim``  re-run nodes against a bag and compare their outputs with it;
``aff-sitl plot``   the paper's figures from one or several bags;
``aff-sitl view``   serve a bag to Foxglove or Lichtblick (as ``run --live`` serves a run);
``aff-sitl campaign`` many runs (factors x levels) on Dask, one table, a report.

Exit codes: 0 success, 1 the run failed (a node died, the graph stalled), 2 bad input
(nothing was started), 3 the disk is full (ENOSPC or EDQUOT: the run stopped, its bag kept
up to its last complete chunk), 130 interrupted (the bag is finalised all the same).
"""

import argparse
import datetime
import json
import os
import signal
import sys
import time

from aff_common.choices import guidance_modes, plant_fidelities, TIME_MODES, UNIT_SYSTEMS
from aff_common.config import ConfigError
from aff_common.process import spare_final_collection
from aff_recording.bag import DISK_FULL_EXIT as EXIT_DISK_FULL, DiskFull
from aff_sim.datalink import PRESETS as LINK_PRESETS

from . import timing
from .graph import NAVIGATIONS, PROCESS_LAYOUTS

EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 1, 2, 130
RUN_EXIT_CODES = (
    'exit codes: 0 success; 1 the run failed (a node died, the graph stalled); 2 bad input '
    '(nothing was started); 3 the disk is full (ENOSPC or EDQUOT: the run stopped, its bag '
    'kept up to its last complete chunk); 130 interrupted (the bag is finalised)')


def _version():
    try:
        import importlib.metadata
        return importlib.metadata.version('aff_sim')
    except Exception:  # noqa: BLE001 - the version is informative only
        return 'unknown'


def _command_line():
    # What reproduces this process's run, whether it came from .venv/bin/aff-sitl,
    # python -m aff_bringup.cli, or the demo (which starts one "aff-sitl run" per mode).
    return ' '.join(['aff-sitl'] + sys.argv[1:])


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f'{text!r} is not a whole number >= 1')
    return value


def _add_run_flags(parser, demo=False):
    if not demo:
        parser.add_argument('--scenario', default=None,
                            help='leader scenario: paper_box (the paper, default) or a YAML '
                                 'file with a segments: list')
        parser.add_argument('--guidance', default=None,
                            choices=guidance_modes(),
                            help='guidance law: adaptive (paper, NN + PCH; default), '
                                 'proportional (no NN, Fig. 9), acceleration (Ref. [10], '
                                 'Fig. 12), or an installed plug-in law (docs/plugins.md)')
        from aff_sensors.nav_sensors import SENSOR_PRESETS
        parser.add_argument('--navigation', default='truth', choices=NAVIGATIONS,
                            help='own-ship navigation: truth (the plant state plus the '
                                 "navigation node's noise; default) or ekf (emulated IMU, "
                                 'GPS, magnetometer and altimeter fused by the EKF, '
                                 'docs/navigation.md)')
        parser.add_argument('--sensors', default=None, choices=tuple(SENSOR_PRESETS),
                            help='--navigation ekf: the sensor set (default ideal)')
        parser.add_argument('--formation', default=None, metavar='FILE.yaml',
                            help='several followers: a formation file (topology string or '
                                 "leader, each follower's start, range and bearing offset; "
                                 'docs/formations.md); they run in /follower_1, /follower_2, '
                                 '...')
    # The demo flies the highest fidelity there is; a single run defaults to the fast one.
    default_plant = 'helicopter' if demo else None
    parser.add_argument('--plant', default=default_plant, choices=plant_fidelities(),
                        help="follower fidelity: point_mass (the paper's guidance-design "
                             'model) or helicopter (6-DOF R-Max-class model flown by the '
                             'adaptive Johnson-Kannan autopilot); default: '
                             + ('helicopter' if demo else 'point_mass'))
    parser.add_argument('--mode', default='lockstep', choices=TIME_MODES,
                        help='lockstep: deterministic, as fast as the graph goes (default); '
                             'realtime: paced by the wall clock')
    parser.add_argument('--realtime-factor', type=float, default=None, metavar='X',
                        help='realtime mode: sim seconds per wall second (default 1)')
    parser.add_argument('--duration', type=float, default=None, metavar='SEC',
                        help='simulated time [s] (default: 200, the paper scenario)')
    parser.add_argument('--seed', type=int, default=0, metavar='N',
                        help='seed of every noise source (default 0)')
    parser.add_argument('--datalink', default=None, choices=tuple(LINK_PRESETS),
                        help='the link between the two flight computers, both directions: '
                             'ideal (every message at once, the paper numbers; default), '
                             'default (healthy: 50 Hz, 1-2 ticks, 0.1 %% loss), lossy (30 %% '
                             'loss), outage (nothing from 60 to 63 s)')
    parser.add_argument('--config', metavar='FILE.yaml',
                        help='ROS 2 parameter file of overrides: "<node>: ros__parameters: '
                             '{...}" for nodes plant, leader, navigation, autopilot, '
                             'downlink, uplink, los_sensor, guidance')
    parser.add_argument('--out', metavar='DIR',
                        help='output directory (default runs/<timestamp>)')
    parser.add_argument('--domain-id', type=int, default=None, metavar='ID',
                        help='force this ROS_DOMAIN_ID (default: a free one, 1-101)')
    parser.add_argument('--processes', default='one' if demo else 'per-node',
                        choices=PROCESS_LAYOUTS,
                        help='per-node: each node its own process, as on the flight '
                             'computers' + ('' if demo else ' (default)') + '; one: the same '
                             'nodes in one container process on one executor (faster; the '
                             'recorder stays apart' + ('; the default of the demo, whose '
                                                       'four runs fly at once' if demo
                                                       else '') + '). '
                             'Lockstep bags are identical either way.')
    if not demo:
        parser.add_argument('--live', nargs='?', const='', default=None,
                            metavar='[HOST:]PORT',
                            help='serve the run live to Foxglove or Lichtblick (every topic '
                                 'and a 3-D scene; docs/live.md) on ws://HOST:PORT; alone: '
                                 '127.0.0.1:8765. Another host than loopback only '
                                 'when asked (a warning says so). The run and its bag are '
                                 'the same with or without clients.')
    parser.add_argument('--no-plot', action='store_true',
                        help='do not draw the figures (default: <out>/figures, as aff-sitl '
                             'plot)')
    if demo:
        parser.add_argument('--jobs', type=_positive_int, default=4, metavar='N',
                            help='fly the runs (the three modes; with the helicopter also the '
                                 'Fig. 7 chain) N at a time, each in its own ROS domain '
                                 '(default 4: all at once; 1: one after another, as with '
                                 '--domain-id). Lockstep results are the same either way.')


def build_parser():
    """Return the argument parser of aff-sitl."""
    parser = argparse.ArgumentParser(
        prog='aff-sitl', description=__doc__.split('\n\n')[0].strip('`'),
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=(
            'Each run is a rosbag2 directory: metadata.yaml + MCAP, plus summary.json, '
            'params/ (the parameter file of each node) and logs/.'))
    sub = parser.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run', help='run one scenario as a ROS 2 node graph',
                         description='Run one scenario as a ROS 2 node graph (one process '
                                     'per node), record every topic to MCAP, summarise.',
                         epilog=RUN_EXIT_CODES)
    _add_run_flags(run)
    demo = sub.add_parser('demo', help='the paper scenario in all three guidance modes',
                          description='Run the paper scenario with the adaptive, '
                                      'proportional and acceleration guidance laws.')
    _add_run_flags(demo, demo=True)
    sub.add_parser('trim', help='helicopter trim and hover modes', add_help=False)
    plot = sub.add_parser('plot', help="the paper's figures (Figs. 8-12) from bags",
                          description="Draw the paper's figures (Fig. 8 trajectories, "
                                      'Figs. 9/10/12 panels, Fig. 11 NN output; several '
                                      'bags overlaid) as PNG and SVG.')
    plot.add_argument('bags', nargs='+', metavar='BAG',
                      help='bag directory or .mcap file (several: overlaid)')
    plot.add_argument('--out', metavar='DIR',
                      help='figure directory (default: <first BAG>/figures)')
    plot.add_argument('--units', default='ft', choices=UNIT_SYSTEMS,
                      help='ft: feet, as the paper (default); si: metres')
    plot.add_argument('--labels', metavar='A,B,...',
                      help='legend labels, one per bag (default: the bag names)')
    replay = sub.add_parser('replay', help='republish a bag on its original topics',
                            description='Republish a recorded bag on its original topics '
                                        'and QoS, paced by the recorded times (as ros2 bag '
                                        'play), in the ROS_DOMAIN_ID of the environment.')
    replay.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    replay.add_argument('-r', '--rate', type=float, default=1.0, metavar='X',
                        help='playback speed: recorded time / X (default 1)')
    replay.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='play only these topics (default: all)')
    replay.add_argument('--exclude', '--exclude-topics', nargs='+', metavar='TOPIC',
                        help='do not play these topics')
    replay.add_argument('--start', type=float, metavar='SEC',
                        help='skip messages before this bag time [s]')
    replay.add_argument('--end', type=float, metavar='SEC',
                        help='stop after this bag time [s]')
    replay.add_argument('-l', '--loop', action='store_true', help='play again and again (Ctrl-C)')
    replay.add_argument('--clock', type=float, default=100.0, metavar='HZ',
                        help='if /clock is not played from the bag, publish the bag time '
                             'on /clock at this rate (default 100; 0: off)')
    replay.add_argument('--domain-id', type=int, metavar='ID',
                        help="ROS_DOMAIN_ID (default: the environment's, else a free one "
                             'of its own)')
    replay.add_argument('--wait-for-subscribers', action='store_true',
                        help="start once every played topic (and the player's own /clock) "
                             "has a subscriber")
    view = sub.add_parser('view', help='serve a bag to Foxglove or Lichtblick (live view)',
                          description='Serve a recorded bag over the Foxglove WebSocket '
                                      'protocol as a run with --live is served (every topic, '
                                      'the 3-D scene; docs/live.md), paced by its times, '
                                      'once a client has subscribed.')
    view.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    view.add_argument('--live', default='', metavar='[HOST:]PORT',
                      help='where to serve: ws://HOST:PORT (default 127.0.0.1:8765)')
    view.add_argument('-r', '--rate', type=float, default=1.0, metavar='X',
                      help='playback speed: recorded time / X (default 1)')
    view.add_argument('--start', type=float, default=0.0, metavar='SEC',
                      help='skip messages before this bag time [s]')
    view.add_argument('-l', '--loop', action='store_true', help='play again and again (Ctrl-C)')
    resim = sub.add_parser('resim', help='re-run nodes against a bag, compare outputs',
                           description='Re-run the chosen nodes (real nodes, lockstep) '
                                       'against the inputs recorded in a bag and compare '
                                       'their outputs with the recorded ones. Exit 0: '
                                       'bit-identical; 1: they differ (the first '
                                       'divergence is reported) or the re-run failed; 2: '
                                       'bad input.')
    resim.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    resim.add_argument('--nodes', required=True, metavar='NODE[,NODE...]',
                       help='nodes to re-run: ' + ', '.join(
                           ('plant', 'leader', 'los_sensor', 'navigation', 'guidance',
                            'autopilot')) + '; in a formation bag by full name '
                       '(/follower_2/secondary/guidance)')
    resim.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                       help='override a parameter of a re-run node (repeatable); writes a '
                            'new bag and resim.json')
    resim.add_argument('--out', metavar='DIR',
                       help='write the new bag here (default with --set: '
                            'runs/<timestamp>-resim; without: no bag)')
    from .campaign import cli as campaign_cli
    campaign_cli.add_parser(sub)
    return parser


def resim_main(args):
    """``aff-sitl resim``: 0 identical, 1 divergent or failed, 2 bad input."""
    from aff_recording import baginput

    from . import orchestrator, resim
    try:
        result = resim.resim(args.bag, args.nodes, args.set, args.out,
                             command=_command_line())
    except baginput.BadInput as exc:
        print(f'aff-sitl: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    except orchestrator.RunFailed as exc:
        print(f'aff-sitl: re-run failed: {exc}', file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print('\naff-sitl: resim interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED
    print(resim.format_report(result))
    return 0 if result['identical'] else EXIT_FAILED


def replay_main(args):
    """``aff-sitl replay``: exit 0, 2 on bad input (nothing published), 130 on Ctrl-C."""
    from aff_common.ros.domain import DomainUnavailable
    from aff_recording import baginput, replay

    def stop(*_):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, stop)  # as Ctrl-C: end after the message being sent
    try:
        sent = replay.play(args.bag, rate=args.rate, topics=args.topics, exclude=args.exclude,
                           start=args.start, end=args.end, loop=args.loop,
                           domain_id=args.domain_id, clock_hz=args.clock,
                           wait_for_subscribers=args.wait_for_subscribers)
    except baginput.BadInput as exc:
        print(f'aff-sitl: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    except DomainUnavailable as exc:
        print(f'aff-sitl: replay failed: {exc}', file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print('\naff-sitl: replay interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f'[replay] done: {sent} messages published')
    return 0


def view_main(args):
    """``aff-sitl view``: exit 0 at the end, 2 on bad input (nothing served), 130 on Ctrl-C."""
    from aff_recording import baginput, view
    address = live_address(args.live)
    if address is None:
        return EXIT_USAGE

    def stop(*_):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, stop)
    try:
        sent = view.serve(args.bag, *address, rate=args.rate, start=args.start,
                          loop=args.loop)
    except (baginput.BadInput, ConfigError) as exc:
        print(f'aff-sitl: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print('\naff-sitl: view interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f'[view] done: {sent} messages served')
    return 0


def plot_main(args):
    """``aff-sitl plot``: draw the figures; exit 2 (nothing written) on bad input."""
    from aff_recording import baginput, plot
    labels = args.labels.split(',') if args.labels else None
    if labels and len(labels) != len(args.bags):
        print(f'aff-sitl: error: --labels: {len(labels)} labels for {len(args.bags)} bags',
              file=sys.stderr)
        return EXIT_USAGE
    first = os.path.normpath(args.bags[0])
    out = args.out or os.path.join(first if os.path.isdir(first) else os.path.dirname(first),
                                   'figures')
    try:
        drawn = plot.make_figures(args.bags, out, units=args.units, labels=labels)
    except baginput.BadInput as exc:
        print(f'aff-sitl: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    print(f'figures ({args.units}) in {out}:')
    for path in drawn['files']:
        if path.endswith('.png'):
            print(f'  {os.path.basename(path)}')
    return 0


def _timestamp():
    return datetime.datetime.now().strftime('%Y%m%d-%H%M%S')


def resolve_run(args, scenario, guidance, out_dir):
    """Return the run's configuration, or None after saying (one line) what is wrong."""
    from . import formation, runconfig
    try:
        chosen = (formation.load_formation(args.formation)
                  if getattr(args, 'formation', None) else None)
        config = runconfig.resolve(
            config_file=args.config, scenario=scenario, plant=args.plant, guidance=guidance,
            time_mode=args.mode, duration=args.duration, seed=args.seed,
            realtime_factor=args.realtime_factor,
            navigation=getattr(args, 'navigation', 'truth'),
            sensors=getattr(args, 'sensors', None), datalink=args.datalink,
            formation=chosen)
    except ConfigError as exc:
        print(f'aff-sitl: error: {exc}', file=sys.stderr)
        return None
    if os.path.exists(os.path.join(out_dir, 'metadata.yaml')):
        print(f'aff-sitl: error: {out_dir} already holds a bag; choose another --out',
              file=sys.stderr)
        return None
    return config


def live_address(text):
    """
    Return ``(host, port)`` of ``--live``, free to listen on; None after one line if not.

    A host that is not loopback serves the run to other machines: allowed, with a warning.
    """
    from aff_recording import live
    try:
        host, port = live.parse_address(text)
        live.check_free(host, port)
    except ConfigError as exc:
        print(f'aff-sitl: error: {exc}', file=sys.stderr)
        return None
    if not live.is_loopback(host):
        print(f'aff-sitl: warning: --live {host}:{port} serves the run to every machine that '
              'reaches this one (no authentication)', file=sys.stderr)
    return host, port


def run_one(args, scenario, guidance, out_dir, label, marks=None):
    """
    Resolve, run, summarise one graph; return (exit code, summary or None).

    ``marks`` are the first marks of the run's phases (:mod:`aff_bringup.timing`): when the
    process started and its ``main`` was called; default: now.
    """
    from aff_recording import summary

    from . import orchestrator
    now = time.monotonic()
    marks = dict(marks or {'process': now, 'main': now})
    config = resolve_run(args, scenario, guidance, out_dir)
    if config is None:
        return EXIT_USAGE, None
    metadata = {
        'aff_sitl': {'version': _version(), 'seed': str(args.seed),
                     'command': _command_line(), 'time_mode': args.mode},
        **config.recorded_metadata(),
    }
    live = None
    if getattr(args, 'live', None) is not None:
        live = live_address(args.live)
        if live is None:
            return EXIT_USAGE, None
    code = 0
    try:
        result = orchestrator.run_graph(config, out_dir, label=label, metadata=metadata,
                                        domain_id=args.domain_id,
                                        processes=args.processes, live=live)
    except orchestrator.DiskFull as exc:
        print(f'aff-sitl: run failed: {exc}', file=sys.stderr)
        result, code = None, EXIT_DISK_FULL
    except orchestrator.RunFailed as exc:
        print(f'aff-sitl: run failed: {exc}', file=sys.stderr)
        result, code = None, EXIT_FAILED
    except KeyboardInterrupt:
        print(f'\naff-sitl: interrupted; the bag in {out_dir} is finalised', file=sys.stderr)
        result, code = None, EXIT_INTERRUPTED
    except OSError as exc:  # the run directory or the progress output: a full disk?
        _disk_full_or_raise(exc, out_dir, 'run failed')
        result, code = None, EXIT_DISK_FULL
    if result is None:
        return code, None
    try:
        report = summary.summarize(out_dir, result)
        marks.update(result.get('marks', {}), summarised=time.monotonic())
        report['wall_phases_s'] = timing.phases(marks)
        summary.write(out_dir, report)
        print(summary.format_table(report, label))
        print(timing.format_phases(report['wall_phases_s']))
        if not args.no_plot:
            _draw([out_dir], os.path.join(out_dir, 'figures'))
    except OSError as exc:
        _disk_full_or_raise(exc, out_dir, 'the run finished, but its summary did not fit')
        return EXIT_DISK_FULL, None
    return 0, report


def _disk_full_or_raise(exc, path, what):
    """Say in one line that the disk is full (``exc`` is ENOSPC/EDQUOT); else re-raise."""
    full = DiskFull.from_error(exc, path)
    if full is None:
        raise exc
    print(f'aff-sitl: {what}: {full}', file=sys.stderr)


def _draw(bags, out):
    """Draw the figures of a finished run; a plotting problem only warns."""
    from aff_recording import plot
    try:
        plot.make_figures(bags, out)
    except Exception as exc:  # noqa: B902 -- the run itself succeeded
        if DiskFull.from_error(exc):
            raise  # not a plotting problem: the caller says it
        print(f'aff-sitl: warning: no figures ({exc})', file=sys.stderr)
        return False
    return True


def main(argv=None):
    """Entry point of aff-sitl."""
    spare_final_collection()
    code = _main(argv, {'process': timing.process_start(), 'main': time.monotonic()})
    try:
        sys.stdout.flush()
    except OSError as exc:  # stdout is a file on a full disk: drop what does not fit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        sys.stdout.flush()
        print(f'aff-sitl: the end of the standard output was lost: '
              f'{DiskFull.from_error(exc, "standard output") or exc}', file=sys.stderr)
    return code


def _main(argv, marks):
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == 'trim':
        from .trim_cli import trim_main
        return trim_main(argv[1:])
    args = build_parser().parse_args(argv)
    if args.command == 'campaign':
        from .campaign import cli as campaign_cli
        return campaign_cli.main(args)
    if args.command in ('plot', 'replay', 'resim', 'view'):
        return {'plot': plot_main, 'replay': replay_main, 'resim': resim_main,
                'view': view_main}[args.command](args)
    out = args.out or os.path.join('runs', _timestamp())
    if args.command == 'run':
        label = f'{os.path.basename(os.path.normpath(out))}'
        code, _ = run_one(args, args.scenario, args.guidance, out, label, marks)
        if code == 0:
            print(f'bag, summary and logs: {out}'
                  + ('' if args.no_plot else f'; figures: {out}/figures'))
        return code
    return demo_main(args, out)


def demo_main(args, out):
    """``aff-sitl demo``: the paper scenario in the three modes and the Fig. 7 chain, compared."""
    from aff_recording import summary

    from . import demo
    named = demo.runs(args.plant)
    dirs = {name: os.path.join(out, name) for name in named}
    jobs = 1 if args.domain_id is not None else args.jobs  # one forced domain: one at a time
    if jobs == 1:
        for name, (mode, _) in named.items():
            code, _ = run_one(demo.run_args(name, args), 'paper_box', mode, dirs[name], name)
            if code:
                return code
    else:
        # Bad input is said here, once, before anything starts.
        if any(resolve_run(demo.run_args(name, args), 'paper_box', mode, dirs[name]) is None
               for name, (mode, _) in named.items()):
            return EXIT_USAGE
        try:
            codes = demo.run_in_parallel(
                {name: demo.run_command(name, dirs[name], args) for name in named}, jobs)
        except KeyboardInterrupt:
            codes = {'demo': EXIT_INTERRUPTED}
        failed = [mode for mode, code in codes.items() if code not in (0, EXIT_INTERRUPTED)]
        if failed:
            print(f'aff-sitl: the {failed[0]} run failed (exit {codes[failed[0]]}); the '
                  f'other runs were stopped', file=sys.stderr)
            return codes[failed[0]]
        if any(codes.values()):  # Ctrl-C, to the demo or to one of its runs
            print(f'\naff-sitl: demo interrupted; the bags in {out} are finalised',
                  file=sys.stderr)
            return EXIT_INTERRUPTED
    reports = {}
    for mode, path in dirs.items():
        with open(os.path.join(path, 'summary.json'), encoding='utf-8') as f:
            reports[mode] = json.load(f)
    print(summary.format_comparison(reports))
    print(f'bags, summaries and logs: {out}/{{{",".join(dirs)}}}')
    if not args.no_plot and _draw([os.path.join(out, g) for g in reports],
                                  os.path.join(out, 'figures')):
        print(f'figures (PNG, SVG): {out}/figures (the runs overlaid; Figs. 8-12) and '
              f'{out}/<mode>/figures')
    return 0


if __name__ == '__main__':
    sys.exit(main())
