"""
What a run achieved, read back from its bag: range error per phase, the paper's metrics.

Everything is computed from the recorded topics (truth odometry of both vehicles and the
guidance's internal signals), so a summary can be made again from any bag. The paper
works in feet; the table shows feet and metres.
"""

import json
import math
import os

import numpy as np

from aff_common.frames import quat_enu_flu_to_ned_frd, quat_to_euler, wrap_angle
from aff_common.lockstep import NS_PER_S
from aff_common.ros.conversions import joint_state_reader, odometry_values_cdr, stamp_ns_from_cdr
from aff_common.topics import FOLLOWER_NS, GUIDANCE_STATE, in_namespace, LEADER_NS, odom_topic
from aff_common.units import FT

from . import bag, chain_stats

NN_WINDOW_S = (40.0, 140.0)
"""Window of the NN-vs-leader-LOS-velocity comparison (paper Fig. 11)."""
SETTLE_S = 30.0
"""Range-tracking metrics start after the initial transient (docs/paper-notes.md §6.3)."""
FINAL_WINDOW_S = 20.0
"""The last seconds of the run (in paper_box, the leader is at rest then)."""
TURN_TAIL_S = 5.0
"""A turn's error window extends this far past the end of the turn."""
ATTITUDE_AFTER_S = 15.0
"""Bank and pitch limits apply after the initial transient (paper §V: the large initial offset)."""
TURN_ENTRY_S = 5.0
"""The heading may lag lambda_A for this long after a turn starts (docs/paper-notes.md §6.3)."""
OSCILLATION_WINDOW_S = 4.0
"""Width of the centred moving average the attitude oscillation is measured against."""
OSCILLATION_REST_S = 40.0
"""The oscillation at rest is measured over the run's last seconds (leader at rest)."""
LEADER_MOVING_MPS = 1e-3
"""The leader counts as moving above this speed [m/s]."""


def detrended(t, x, window=OSCILLATION_WINDOW_S):
    """
    Return ``x`` minus its centred moving average over ``window`` and the mask where it exists.

    Parameters
    ----------
    t : numpy.ndarray, shape (n,)
        Sample times [s], evenly spaced.
    x : numpy.ndarray, shape (n,)
        The signal (any unit).
    window : float
        Width of the moving average [s]; rounded to an odd number of samples.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``x - mean(x over [t - window/2, t + window/2])`` (NaN within half a window of either
        end, where the average is incomplete) and the boolean mask of the valid samples.

    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    out = np.full(x.shape, np.nan)
    if t.size < 2:
        return out, np.isfinite(out)
    half = int(round(0.5 * window / ((t[-1] - t[0]) / (t.size - 1))))
    n = 2 * half + 1
    if x.size >= n:
        c = np.concatenate(([0.0], np.cumsum(x)))
        out[half:x.size - half] = x[half:x.size - half] - (c[n:] - c[:-n]) / n
    return out, np.isfinite(out)


def attitude_oscillation(t, roll, pitch, leader_speed, settle=SETTLE_S,
                         rest=OSCILLATION_REST_S, window=OSCILLATION_WINDOW_S):
    """
    Return the attitude-oscillation metric of a run (issue 13, docs/flight-quality.md).

    Bank and pitch minus their centred moving average over ``window``; their standard
    deviation and peak absolute value over ``t > settle`` while the leader moves, and over
    the last ``rest`` seconds when the leader is at rest then.

    Parameters
    ----------
    t : numpy.ndarray, shape (n,)
        Sample times [s], evenly spaced.
    roll, pitch : numpy.ndarray, shape (n,)
        Follower bank and pitch [rad; ZYX Euler, NED/FRD].
    leader_speed : numpy.ndarray, shape (n,)
        Leader speed [m/s].
    settle, rest, window : float
        Window limits [s].

    Returns
    -------
    dict
        ``{'moving': {'roll_std_deg', 'pitch_std_deg', 'roll_peak_deg', 'pitch_peak_deg'},
        'rest': {...}}`` [deg]; a window without samples (or without the leader at rest over
        the last ``rest`` seconds) is None.

    """
    t = np.asarray(t, dtype=float)
    leader_speed = np.asarray(leader_speed, dtype=float)
    d_roll, valid = detrended(t, roll, window)
    d_pitch, _ = detrended(t, pitch, window)
    moving = leader_speed > LEADER_MOVING_MPS
    last = t >= t[-1] - rest if t.size else moving
    windows = {'moving': valid & moving & (t > settle),
               'rest': valid & last if t.size and not moving[last].any() else None}
    report = {}
    for name, mask in windows.items():
        if mask is None or not mask.any():
            report[name] = None
            continue
        r, p = np.degrees(d_roll[mask]), np.degrees(d_pitch[mask])
        report[name] = {'roll_std_deg': float(np.std(r)), 'pitch_std_deg': float(np.std(p)),
                        'roll_peak_deg': float(np.max(np.abs(r))),
                        'pitch_peak_deg': float(np.max(np.abs(p)))}
    return report


def _series_key(source, vehicle, target):
    """Return what identifies a complete bag's series (file, inode, size, mtime), or None."""
    if not source.complete or not hasattr(source, 'mcap_path'):  # (an engine's, in memory)
        return None
    st = os.stat(source.mcap_path)
    return (os.path.realpath(source.mcap_path), st.st_ino, st.st_size, st.st_mtime_ns,
            vehicle, target)


_SERIES_CACHE = {}  # the last few bags' series: a run's summary and figures read it once
_SERIES_CACHE_SIZE = 4


def load_series(bag_dir, vehicle=FOLLOWER_NS, target=LEADER_NS):
    """
    Return the run's time series on the guidance ticks, SI, NED.

    ``vehicle`` is the follower's namespace and ``target`` the vehicle its LOS sensor
    measures (in a formation, :mod:`aff_recording.formation_summary`): the ``leader_*``
    series are then the target's.

    ``bag_dir`` is a bag directory, a .mcap file, an open :class:`aff_recording.bag.Bag` or
    what the in-process engine recorded (``aff_bringup.engine.MemoryBag``).
    Keys: ``t`` [s], ``leader_ne``, ``follower_ne`` (n, 2) [m], ``leader_speed`` [m/s],
    ``leader_heading``, ``follower_heading``, ``follower_roll``, ``follower_pitch`` [rad],
    ``R`` (truth) [m], ``lambda`` (truth) [rad, from North, clockwise],
    ``leader_los_velocity`` (the leader's velocity along the LOS, V_L cos(psi_L - lambda),
    paper Fig. 11) [m/s], every guidance signal under ``sig_<name>``, and the heights
    ``leader_up``, ``follower_up`` [m, up] (the 3-D metrics, :func:`summarize_3d`).

    The series of the last few complete bags are kept (keyed by file, inode, size and
    modification time) and handed out again, read-only, so that a summary and its figures
    read a bag once.
    """
    source = bag_dir if hasattr(bag_dir, 'raw_messages') else bag.open_bag(bag_dir)
    key = _series_key(source, vehicle, target)
    if key in _SERIES_CACHE:
        return dict(_SERIES_CACHE[key])
    series = _read_series(source, vehicle, target, bag_dir)
    if key is not None:
        for array in series.values():
            array.flags.writeable = False  # shared: a caller must not change another's data
        while len(_SERIES_CACHE) >= _SERIES_CACHE_SIZE:
            del _SERIES_CACHE[next(iter(_SERIES_CACHE))]
        _SERIES_CACHE[key] = series
    return dict(series)


def _read_series(source, vehicle, target, label):
    leader, follower, signals = {}, {}, {}
    state = in_namespace(GUIDANCE_STATE, vehicle)
    topics = [odom_topic(target), odom_topic(vehicle), state]
    read_signals = joint_state_reader(finite_only=False)
    # The numbers straight from the CDR bytes: the same doubles as the deserialised messages.
    for topic, _, _, _, data in source.raw_messages(topics):
        t = stamp_ns_from_cdr(data)
        if topic == state:
            signals[t] = read_signals(data)
        else:
            px, py, pz, ox, oy, oz, ow, vx, vy = odometry_values_cdr(data)[:9]
            roll, pitch, heading = quat_to_euler(
                quat_enu_flu_to_ned_frd(np.array([ow, ox, oy, oz])))
            # ENU -> N, E; the height (up) last, read by the 3-D metrics only
            record = (py, px, math.hypot(vx, vy), heading, roll, pitch, pz)
            (leader if topic == topics[0] else follower)[t] = record
    # Guidance ticks without signals (before its first input, over a datalink) are left out.
    stamps = sorted(t for t in set(signals) & set(leader) & set(follower)
                    if signals[t] is not None and 'R_com' in signals[t])
    if not stamps:
        raise ValueError(f'{label}: no guidance ticks with both truths recorded')
    names = sorted({k for s in signals.values() if s is not None for k in s})
    lead = np.array([leader[t] for t in stamps])
    foll = np.array([follower[t] for t in stamps])
    series = make_series(np.array(stamps) / NS_PER_S, lead, foll,
                         {name: np.array([signals[t].get(name, np.nan) for t in stamps])
                          for name in names})
    series['leader_up'], series['follower_up'] = lead[:, 6], foll[:, 6]
    return series


def make_series(t, lead, foll, signals):
    """
    Return the series :func:`summarize_series` reads, from the truths on the guidance ticks.

    Parameters
    ----------
    t : numpy.ndarray, shape (n,)
        Guidance ticks [s].
    lead : numpy.ndarray, shape (n, 4)
        Leader north, east [m], speed [m/s], heading [rad, from North, clockwise].
    foll : numpy.ndarray, shape (n, 6)
        Follower north, east [m], speed [m/s], heading, roll, pitch [rad; ZYX].
    signals : dict of str to numpy.ndarray, shape (n,)
        The guidance signals by name (SI; NaN where a tick did not report one).

    Returns
    -------
    dict
        The keys of :func:`load_series`.

    """
    d = lead[:, :2] - foll[:, :2]
    series = {
        't': t,
        'leader_ne': lead[:, :2], 'follower_ne': foll[:, :2],
        'leader_speed': lead[:, 2], 'leader_heading': lead[:, 3],
        'follower_heading': foll[:, 3], 'follower_roll': foll[:, 4],
        'follower_pitch': foll[:, 5],
        'R': np.hypot(d[:, 0], d[:, 1]), 'lambda': np.arctan2(d[:, 1], d[:, 0]),
    }
    series['leader_los_velocity'] = series['leader_speed'] * np.cos(
        series['leader_heading'] - series['lambda'])
    for name, values in signals.items():
        series['sig_' + name] = values
    return series


def _stats(x):
    if x.size == 0:
        return None
    return {'mean': float(np.mean(x)), 'rms': float(np.sqrt(np.mean(x * x))),
            'max_abs': float(np.max(np.abs(x)))}


def _max_abs_or_none(x):
    return float(np.max(np.abs(x))) if x.size else None


def _both_units(stats):
    if stats is None:
        return None
    return {'ft': {k: v / FT for k, v in stats.items()}, 'm': stats}


def recorded_config(source):
    """Return ``{node: parameters}`` of the run, from the (open) bag's MCAP metadata."""
    config = source.mcap_metadata().get('config', {})
    return {node: json.loads(text) for node, text in config.items()}


def _leader_segments(config):
    """Rebuild the leader's segment table from the recorded configuration."""
    from aff_sim.leader_node import build
    return build(config.get('leader', {})).segments_table()


def formation_command_3d(s, config):
    """
    Return ``(R_com, H_com)`` [m] of a run: its range and height-offset commands.

    From the three-dimensional law's signals (docs/guidance-3d.md §2) when it flew; for the
    planar laws the range command and the run's ``height_offset_cmd`` (default 0, level),
    so that both laws are measured against the same slant range ``sqrt(R_com^2 + H_com^2)``.
    """
    r_com = float(np.nanmax(s['sig_R_com']))
    if 'sig_H_com' in s and np.isfinite(s['sig_H_com']).any():
        return r_com, float(np.nanmax(s['sig_H_com']))
    guidance = config.get('guidance', {})
    height = float(guidance.get('height_offset_cmd', 0.0))
    return r_com, height * FT if guidance.get('units') == 'ft' else height


def range_error_3d(t, slant_range, slant_cmd, segments, height_error=None):
    """
    Return the 3-D range error metrics: per phase of the leader and after 30 s.

    Parameters
    ----------
    t : numpy.ndarray, shape (n,)
        Guidance ticks [s].
    slant_range : numpy.ndarray, shape (n,)
        True 3-D distance follower to leader S [m].
    slant_cmd : float
        Commanded slant range S_com [m] (sqrt(R_com^2 + H_com^2)).
    segments : list of (float, float, str)
        The leader's phases ``(start [s], end [s], name)``.
    height_error : numpy.ndarray, shape (n,), optional
        Follower height above the leader minus its command H_com [m].

    Returns
    -------
    dict
        ``slant_cmd_ft``; ``phases``: ``[{start, end, phase, range_error_3d}]`` (mean, RMS,
        max |.| of S - S_com in ft and m, None for an empty phase); ``settled``: the same
        for t > 30 s; ``settled_max_abs_ft``; ``settled_height_error`` (if given).

    """
    err = np.asarray(slant_range, dtype=float) - slant_cmd
    phases = [{'start': start, 'end': end, 'phase': name,
               'range_error_3d': _both_units(_stats(err[(t >= start) & (t < end)]))}
              for start, end, name in segments]
    settled = t > SETTLE_S
    report = {'slant_cmd_ft': slant_cmd / FT, 'phases': phases,
              'settled': _both_units(_stats(err[settled])),
              'settled_max_abs_ft': float(np.max(np.abs(err[settled]))) / FT
              if settled.any() else None}
    if height_error is not None:
        report['settled_height_error'] = _both_units(_stats(
            np.asarray(height_error, dtype=float)[settled]))
    return report


def leader_phases_3d(trajectory):
    """
    Return a :class:`aff_sim.leader.LeaderTrajectory`'s phases, climbs and descents named.

    ``[(start [s], end [s], name), ...]`` as ``segments_table``, with `` (climb)`` or
    `` (descend)`` added to a segment that has a vertical rate.
    """
    rows = []
    for (start, end, name), seg in zip(trajectory.segments_table(),
                                       trajectory.scenario.segments):
        if seg.climb_rate:
            name += ' (climb)' if seg.climb_rate > 0 else ' (descend)'
        rows.append((start, end, name))
    return rows


def three_d_heights(series):
    """
    Return ``(slant range [m], follower height above the leader [m])`` of a series.

    From the truths of :func:`load_series` (``leader_ne``, ``follower_ne``, ``leader_up``,
    ``follower_up``): the true 3-D distance S of docs/guidance-3d.md §2.
    """
    above = series['follower_up'] - series['leader_up']
    d = series['leader_ne'] - series['follower_ne']
    return np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + above ** 2), above


HEIGHT_CHANGE_M = 2.0
"""A run counts as three-dimensional when the tracked vehicle's height varies by more [m]
(a helicopter ahead in a string holds its height to about 0.5 m)."""


def is_three_d(series):
    """
    Return True if the 3-D law flew or the tracked vehicle (``leader_*``) changed height.

    The follower's own height does not count: a planar run holds it only to within its
    navigation's noise (the EKF's, say), and its slant range to a ground leader is no error.
    """
    return bool('sig_S_com' in series or np.ptp(series['leader_up']) > HEIGHT_CHANGE_M)


def summarize_3d(series, config):
    """
    Return :func:`range_error_3d` of a bag's series, its commanded slant range from the run.

    ``series`` is the bag's :func:`load_series`. The height error is the follower's height
    above the leader minus the commanded ``height_offset_cmd`` (0 for the planar laws unless
    set). ``three_d`` tells whether the run was three-dimensional (:func:`is_three_d`): only
    then is the line printed.
    """
    from aff_sim.leader_node import build
    slant, above = three_d_heights(series)
    r_com, h_com = formation_command_3d(series, config)
    report = range_error_3d(series['t'], slant, math.hypot(r_com, h_com),
                            leader_phases_3d(build(config.get('leader', {}))), above - h_com)
    report['three_d'] = is_three_d(series)
    return report


def summarize(bag_dir, run_result=None):
    """Return the summary dict of a run (see :func:`format_table` for what it holds)."""
    source = (bag_dir if hasattr(bag_dir, 'raw_messages')
              else bag.open_bag(bag_dir, in_memory=True))
    config = recorded_config(source)
    if 'formation' in source.mcap_metadata():
        from .formation_summary import summarize_formation
        return summarize_formation(source, config, run_result)
    series = load_series(source)
    report = summarize_series(series, config)
    report['range_error_3d'] = summarize_3d(series, config)
    # What only a bag holds: the datalink, the LOS sensor, the navigation against truth.
    report['datalink'] = chain_stats.link_statistics(source, config)
    report['los_availability'] = chain_stats.los_availability(source)
    report['navigation_error'] = chain_stats.navigation_errors(source)
    if run_result:
        add_run_figures(report, run_result)
    return report


def add_run_figures(report, run_result, plant='plant'):
    """Add the run's wall time, real-time factor, exit codes and rejections to ``report``."""
    wall = run_result.get('wall_time') or 0.0
    counters = run_result.get('counters', {}).get(plant) or {}
    # The loop's own figure: from the start to the last step, without the plant's final
    # wait for delivery (which a short run would otherwise count against the loop).
    loop_wall = counters.get('loop_wall_s') or wall
    report['wall_time_s'] = wall
    report['loop_wall_time_s'] = loop_wall
    report['drain_s'] = counters.get('drain_s')
    report['real_time_factor'] = report['duration_s'] / loop_wall if loop_wall > 0 else None
    report['domain_id'] = run_result.get('domain_id')
    report['exit_codes'] = run_result.get('exit_codes', {})
    report['rejected_inputs'] = {
        name: c.get('rejected', {}) for name, c in run_result.get('counters', {}).items()
        if c and c.get('rejected')}


def summarize_series(s, config):
    """
    Return the metrics of a run from its series on the guidance ticks.

    The one computation behind every summary: :func:`summarize` feeds it a bag's
    :func:`load_series`, the in-process campaign engine the same keys built from
    :class:`aff_bringup.loop.LoopResult`, so both engines report with one code path.

    Parameters
    ----------
    s : dict of str to numpy.ndarray
        The keys of :func:`load_series` (SI, NED); ``t``, ``R``, ``lambda``,
        ``leader_los_velocity``, ``follower_heading``, ``follower_roll``, ``follower_pitch``
        and the guidance signals ``sig_R_com`` (required), ``sig_R_c``, ``sig_V_ad``,
        ``sig_W_norm`` are read.
    config : dict
        ``{node: parameters}`` of the run; ``leader`` (the scenario, for the phases) and
        ``guidance.mode`` are read.

    Returns
    -------
    dict
        The summary without the wall-time fields (see :func:`format_table`).

    """
    t, err = s['t'], s['R'] - s['sig_R_com']
    segments = _leader_segments(config)
    # The acceleration law's V_ad is an acceleration: no comparison with a velocity.
    velocity_law = config.get('guidance', {}).get('mode') != 'acceleration'
    phases = []
    for start, end, kind in segments:
        mask = (t >= start) & (t < end)
        phases.append({'start': start, 'end': end, 'phase': kind,
                       'range_error': _both_units(_stats(err[mask]))})
    moving_legs = np.zeros_like(t, dtype=bool)
    for start, end, kind in segments:
        if kind == 'straight':
            moving_legs |= (t >= start) & (t < end)
    turns = []
    for start, end, kind in segments:
        mask = (t >= start) & (t < end + TURN_TAIL_S)
        if kind == 'turn' and mask.any():
            turns.append({'start': start, 'end': end,
                          'peak_abs_range_error_ft': float(np.max(np.abs(err[mask]))) / FT})
    los_velocity = s['leader_los_velocity']
    nn_mask = (t >= NN_WINDOW_S[0]) & (t <= NN_WINDOW_S[1])
    settled = t > SETTLE_S
    final = t >= t[-1] - FINAL_WINDOW_S
    late = t > ATTITUDE_AFTER_S
    entering = np.zeros_like(t, dtype=bool)
    for start, _, kind in segments:
        if kind == 'turn':
            entering |= (t >= start) & (t < start + TURN_ENTRY_S)
    heading_error = np.degrees(np.abs(wrap_angle(s['follower_heading'] - s['lambda'])))
    # A metric is None when the run is too short to have its window (aff-sitl run --duration 4).
    report = {
        'duration_s': float(t[-1]),
        'guidance_ticks': int(t.size),
        'phases': phases,
        'legs_mean_range_offset_ft': float(np.mean(err[moving_legs])) / FT
        if moving_legs.any() else None,
        'settled_range_error': _both_units(_stats(err[settled])),
        'final_window_max_abs_range_error_ft': float(np.max(np.abs(err[final]))) / FT,
        'hedged_error_rms_ft': float(np.sqrt(np.mean(
            (s['R'][settled] - s['sig_R_c'][settled]) ** 2))) / FT
        if 'sig_R_c' in s and settled.any() else None,
        'nn_vs_leader_los_velocity_rms_ftps': float(np.sqrt(np.mean(
            (s['sig_V_ad'][nn_mask] - los_velocity[nn_mask]) ** 2))) / FT
        if 'sig_V_ad' in s and nn_mask.any() and velocity_law else None,
        'turn_peak_errors': turns,
        'max_abs_roll_deg_after_15s': _max_abs_or_none(np.degrees(s['follower_roll'][late])),
        'max_abs_pitch_deg_after_15s': _max_abs_or_none(np.degrees(
            s['follower_pitch'][late])),
        'max_heading_error_deg_outside_turn_entries': _max_abs_or_none(heading_error[
            late & ~entering]),
        'final_range_ft': float(s['R'][-1]) / FT,
        'final_range_m': float(s['R'][-1]),
        'max_weight_norm': float(np.nanmax(s['sig_W_norm'])) if 'sig_W_norm' in s else None,
        'attitude_oscillation': attitude_oscillation(t, s['follower_roll'], s['follower_pitch'],
                                                     s['leader_speed']),
    }
    return report


def write(out_dir, report):
    """Write ``summary.json`` into the run directory."""
    with open(os.path.join(out_dir, 'summary.json'), 'w', encoding='utf-8') as f:
        json.dump(report, f, indent=2)


def _fmt(x, spec='7.1f'):
    return format(x, spec) if x is not None else format('n/a', '>' + spec.split('.')[0])


def _settled(report, key):
    return report['settled_range_error']['ft'][key] if report['settled_range_error'] else None


def format_table(report, label):
    """Return the short human-readable table of one run."""
    if 'followers' in report:
        from .formation_summary import format_formation_table
        return format_formation_table(report, label)
    lines = [f'--- {label}: range error R - R_com per phase (ft | m) ---',
             f'{"phase":<11}{"t [s]":>13}{"mean ft":>9}{"rms ft":>8}{"max ft":>8}'
             f'{"mean m":>8}{"max m":>7}']
    for p in report['phases']:
        e = p['range_error']
        if e is None:
            continue
        lines.append(f'{p["phase"]:<11}{p["start"]:6.0f}-{p["end"]:<6.0f}'
                     f'{e["ft"]["mean"]:9.1f}{e["ft"]["rms"]:8.1f}{e["ft"]["max_abs"]:8.1f}'
                     f'{e["m"]["mean"]:8.2f}{e["m"]["max_abs"]:7.2f}')
    lines += [
        f'mean offset on the straight legs   {_fmt(report["legs_mean_range_offset_ft"])} ft',
        f't > {SETTLE_S:.0f} s: max |R - R_com|          {_fmt(_settled(report, "max_abs"))} '
        f'ft, RMS {_fmt(_settled(report, "rms"), ".1f")} ft',
        f'last {FINAL_WINDOW_S:.0f} s: max |R - R_com|         '
        f'{report["final_window_max_abs_range_error_ft"]:7.1f} ft',
        f'NN vs leader LOS velocity RMS      '
        f'{_fmt(report["nn_vs_leader_los_velocity_rms_ftps"])} ft/s '
        f'({NN_WINDOW_S[0]:.0f}-{NN_WINDOW_S[1]:.0f} s)',
        f'final range                        {report["final_range_ft"]:7.1f} ft '
        f'({report["final_range_m"]:.2f} m)',
    ]
    for name, when in (('moving', f't > {SETTLE_S:.0f} s, leader moving'),
                       ('rest', f'last {OSCILLATION_REST_S:.0f} s, leader at rest')):
        o = (report.get('attitude_oscillation') or {}).get(name)
        if o:
            lines.append(f'bank/pitch oscillation std     {o["roll_std_deg"]:5.2f} /'
                         f'{o["pitch_std_deg"]:5.2f} deg, peak {o["roll_peak_deg"]:4.1f} / '
                         f'{o["pitch_peak_deg"]:4.1f} deg ({when})')
    three_d = report.get('range_error_3d')
    if three_d and three_d['three_d'] and three_d['settled_max_abs_ft'] is not None:
        lines.append(f't > {SETTLE_S:.0f} s: max |S - S_com| (3-D)    '
                     f'{three_d["settled_max_abs_ft"]:7.1f} ft, RMS '
                     f'{three_d["settled"]["ft"]["rms"]:.1f} ft (S_com '
                     f'{three_d["slant_cmd_ft"]:.1f} ft; docs/guidance-3d.md)')
    lines += chain_stats.format_lines(report)
    if report.get('real_time_factor'):
        drain = (f', then {report["drain_s"]:.1f} s delivery wait'
                 if (report.get('drain_s') or 0.0) >= 0.05 else '')
        lines.append(f'real-time factor achieved          {report["real_time_factor"]:7.1f}x '
                     f'({report["loop_wall_time_s"]:.1f} s wall for the loop{drain})')
    return '\n'.join(lines)


def format_comparison(reports):
    """Return the side-by-side table of the guidance modes (paper Figs. 9, 10, 12)."""
    modes = list(reports)
    lines = ['=== paper scenario: guidance modes compared (ft) ===',
             f'{"metric":<34}' + ''.join(f'{m:>14}' for m in modes)]

    def row(name, get):
        lines.append(f'{name:<34}' + ''.join(f'{_fmt(get(reports[m]), "14.1f")}'
                                             for m in modes))
    row('mean offset, straight legs', lambda r: r['legs_mean_range_offset_ft'])
    row('max |R-R_com|, t > 30 s', lambda r: _settled(r, 'max_abs'))
    row('RMS |R-R_com|, t > 30 s', lambda r: _settled(r, 'rms'))
    n_turns = len(reports[modes[0]]['turn_peak_errors'])
    for i in range(n_turns):
        row(f'turn {i + 1} peak |R-R_com|',
            lambda r, i=i: r['turn_peak_errors'][i]['peak_abs_range_error_ft'])
    row('final range', lambda r: r['final_range_ft'])
    for name, when in (('moving', 'moving'), ('rest', 'at rest')):
        for axis in ('roll', 'pitch'):
            row(f'{axis} oscillation std {when} [deg]',
                lambda r, n=name, a=axis: ((r.get('attitude_oscillation') or {}).get(n) or {})
                .get(f'{a}_std_deg'))
    row('real-time factor', lambda r: r.get('real_time_factor'))
    return '\n'.join(lines)
