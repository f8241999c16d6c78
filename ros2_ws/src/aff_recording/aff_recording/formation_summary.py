"""
What a formation achieved, read back from its bag: each follower's metrics and the separations.

A formation bag (``aff-sitl run --formation``) carries the MCAP metadata record
``formation`` (topology, the followers' namespaces and the namespace each tracks) and the
configuration of every node under its full name (``/follower_2/secondary/guidance``).
Each follower is summarised as a one-follower run is (:func:`aff_recording.summary.
summarize_series`: range error R - R_com per phase of the leader's manoeuvre, the settled
figures, NN vs LOS velocity), with its *target* (the leader, or the vehicle ahead of it in
a string) in the leader's place, plus the worst range error after 30 and 60 s, the bearing
off the nose and the formation angle against the commanded offset, and its chain (datalink,
LOS availability, navigation error: :mod:`aff_recording.chain_stats`). Over the whole run:
the minimum horizontal separation between any two vehicles (the leader included), when and
between which two.
"""

import json
import math

import numpy as np

from aff_common.frames import wrap_angle
from aff_common.lockstep import NS_PER_S
from aff_common.ros.conversions import odometry_values_cdr, stamp_ns_from_cdr
from aff_common.topics import LEADER_NS, odom_topic
from aff_common.units import FT

from . import chain_stats, summary

AFTER_S = (30.0, 60.0)
"""The worst range and bearing errors are reported after these times [s]."""


def formation_info(source):
    """Return ``{'topology', 'namespaces', 'targets'}`` of a formation bag, or None."""
    record = source.mcap_metadata().get('formation')
    if not record:
        return None
    return {'topology': record['topology'], 'namespaces': json.loads(record['namespaces']),
            'targets': json.loads(record['targets'])}


def follower_config(config, namespace):
    """
    Return ``{node name: parameters}`` of one follower (and the leader) of a formation.

    ``config`` is the recorded configuration by full node name.
    """
    chosen = {}
    for key, values in config.items():
        if key == LEADER_NS + '/leader':
            chosen['leader'] = values
        elif key.startswith(namespace + '/'):
            chosen[key.rsplit('/', 1)[-1]] = values
    return chosen


def vehicle_positions(source, namespaces):
    """
    Return ``(t [s], {namespace: (n, 2) [m; North, East]})`` at the stamps all vehicles share.

    ``namespaces`` includes the leader's (``/leader``).
    """
    tracks = {ns: {} for ns in namespaces}
    topics = {odom_topic(ns): ns for ns in namespaces}
    for topic, _, _, _, data in source.raw_messages(list(topics)):
        east, north = odometry_values_cdr(data)[:2]
        tracks[topics[topic]][stamp_ns_from_cdr(data)] = (north, east)  # ENU -> N, E
    stamps = sorted(set.intersection(*(set(t) for t in tracks.values())))
    return (np.array(stamps) / NS_PER_S,
            {ns: np.array([tracks[ns][t] for t in stamps]).reshape(-1, 2) for ns in namespaces})


def min_separation(t, positions):
    """
    Return the minimum horizontal distance between any two vehicles over ``t``.

    ``positions`` maps a vehicle name to its (n, 2) positions [m; North, East] at ``t``
    [s]. Returns ``{'min_m', 'min_ft', 't_s', 'pair'}`` (None for fewer than two vehicles).
    """
    names = list(positions)
    best = None
    for i, a in enumerate(names):
        for b in names[:i]:
            d = np.hypot(*(positions[a] - positions[b]).T)
            k = int(np.argmin(d))
            if best is None or d[k] < best['min_m']:
                best = {'min_m': float(d[k]), 'min_ft': float(d[k]) / FT, 't_s': float(t[k]),
                        'pair': [b, a]}
    return best


LEG_SETTLE_S = 5.0
"""The bearing is judged on the straight legs from this long after a leg starts [s]."""


def follower_extras(s, bearing_offset, segments):
    """
    Return the formation figures of one follower's series ``s`` (:func:`summary.load_series`).

    ``bearing_offset`` is its commanded offset beta [rad]; ``segments`` the leader's
    ``(start, end, kind)`` table [s]. ``max_abs_range_error_ft_after``: max |R - R_com|
    after each of :data:`AFTER_S` [ft]. ``bearing`` holds two angles against beta
    (docs/formations.md §4.1), each as its worst error after each time, everywhere and on
    the straight legs (from :data:`LEG_SETTLE_S` after a leg starts):

    * ``off_nose``: the bearing of the target off the follower's nose ``lambda - psi_F``
      [deg], what the law commands (its heading command is lambda - beta);
    * ``formation_angle``: ``lambda - psi_target`` [deg], where the follower sits in its
      target's frame (0: straight behind it; beta: at -R (cos beta, sin beta) in the
      target's forward-right axes), what a user sees; plus its mean over the last 5 s of
      each straight leg (``leg_ends_deg``).
    """
    t, err = s['t'], s['R'] - s['sig_R_com']
    angles = {
        'off_nose': np.degrees(wrap_angle(s['lambda'] - s['follower_heading']
                                          - bearing_offset)),
        'formation_angle': np.degrees(wrap_angle(s['lambda'] - s['leader_heading']
                                                 - bearing_offset))}
    legs = np.zeros_like(t, dtype=bool)
    leg_ends = []
    for start, end, kind in segments:
        if kind == 'straight':
            legs |= (t >= start + LEG_SETTLE_S) & (t < end)
            last = (t >= end - 5.0) & (t < end)
            if last.any():
                leg_ends.append(float(np.mean(angles['formation_angle'][last]))
                                + math.degrees(bearing_offset))
    bearing = {name: {'max_abs_error_deg_after': {}, 'max_abs_error_deg_legs_after': {}}
               for name in angles}
    bearing['commanded_deg'] = math.degrees(bearing_offset)
    bearing['formation_angle']['leg_ends_deg'] = leg_ends
    out = {'max_abs_range_error_ft_after': {}, 'bearing': bearing}
    for after in AFTER_S:
        mask = t > after
        key = f'{after:.0f}'
        out['max_abs_range_error_ft_after'][key] = (float(np.max(np.abs(err[mask]))) / FT
                                                    if mask.any() else None)
        for name, error in angles.items():
            bearing[name]['max_abs_error_deg_legs_after'][key] = summary._max_abs_or_none(
                error[mask & legs])
            bearing[name]['max_abs_error_deg_after'][key] = summary._max_abs_or_none(
                error[mask])
    return out


def summarize_followers(series, configs, info):
    """
    Return the per-follower part of a formation report from each follower's series.

    ``series`` and ``configs`` map namespace to :func:`summary.load_series` keys and to
    ``{node: parameters}``; ``info`` is :func:`formation_info`'s record.
    """
    followers = {}
    for namespace, target in zip(info['namespaces'], info['targets']):
        s, cfg = series[namespace], configs[namespace]
        report = summary.summarize_series(s, cfg)
        report['target'] = target
        offset = cfg.get('guidance', {}).get('bearing_offset', 0.0)
        report.update(follower_extras(s, offset, summary._leader_segments(cfg)))
        followers[namespace] = report
    return followers


def summarize_formation(source, config, run_result=None):
    """Return the summary of a formation bag (see :func:`format_formation_table`)."""
    info = formation_info(source)
    series = {ns: summary.load_series(source, ns, target)
              for ns, target in zip(info['namespaces'], info['targets'])}
    configs = {ns: follower_config(config, ns) for ns in info['namespaces']}
    t, positions = vehicle_positions(source, [LEADER_NS] + info['namespaces'])
    report = {
        'formation': info,
        'duration_s': float(max(s['t'][-1] for s in series.values())),
        'followers': summarize_followers(series, configs, info),
        'min_separation': min_separation(t, positions),
    }
    # Each follower's chain, as a one-follower summary has it: its links, its LOS sensor,
    # its navigation against its own truth.
    for ns, r in report['followers'].items():
        r['datalink'] = chain_stats.link_statistics(source, configs[ns], ns)
        r['los_availability'] = chain_stats.los_availability(source, ns)
        r['navigation_error'] = chain_stats.navigation_errors(source, ns)
    if run_result:
        summary.add_run_figures(report, run_result, info['namespaces'][0] + '/plant')
    return report


def _fmt(x, spec='8.1f'):
    return summary._fmt(x, spec)


def format_formation_table(report, label):
    """Return the table of a formation: a column per follower, the separation below."""
    info = report['formation']
    names = info['namespaces']
    f = report['followers']
    lines = [f'--- {label}: formation ({info["topology"]}, {len(names)} followers) ---',
             f'{"":<34}' + ''.join(f'{n:>13}' for n in names),
             f'{"tracks":<34}' + ''.join(f'{f[n]["target"]:>13}' for n in names)]

    def row(title, get, spec='13.1f'):
        lines.append(f'{title:<34}' + ''.join(_fmt(get(f[n]), spec) for n in names))

    phases = f[names[0]]['phases']
    for i, p in enumerate(phases):
        if p['range_error'] is None:
            continue
        row(f'{p["phase"]} {p["start"]:.0f}-{p["end"]:.0f} s max|R-Rc| ft',
            lambda r, i=i: (r['phases'][i]['range_error'] or {}).get('ft', {}).get('max_abs'))
    for after in AFTER_S:
        key = f'{after:.0f}'
        row(f't > {key} s: max |R - R_com| ft', lambda r, k=key: r[
            'max_abs_range_error_ft_after'][k])
    row('t > 30 s: RMS |R - R_com| ft', lambda r: summary._settled(r, 'rms'))
    row('NN vs LOS velocity RMS ft/s', lambda r: r['nn_vs_leader_los_velocity_rms_ftps'])
    row('bearing commanded deg', lambda r: r['bearing']['commanded_deg'])
    for name, title in (('off_nose', 'off-nose'), ('formation_angle', 'formation angle')):
        for where, suffix in (('', 'all'), ('legs_', 'legs')):
            row(f'{title} err >60 s {suffix} deg', lambda r, n=name, w=where: r[
                'bearing'][n][f'max_abs_error_deg_{w}after']['60'])
    row('formation angle, last leg end deg', lambda r: (
        r['bearing']['formation_angle']['leg_ends_deg'] or [None])[-1])
    row('final range ft', lambda r: r['final_range_ft'])
    for n in names:
        chain = chain_stats.format_lines(f[n])
        if chain:
            lines.append(f'{n}:')
            lines += ['  ' + line for line in chain]
    sep = report['min_separation']
    if sep:
        lines.append(f'minimum separation {sep["min_ft"]:.1f} ft ({sep["min_m"]:.2f} m), '
                     f'{sep["pair"][0]} - {sep["pair"][1]} at t = {sep["t_s"]:.2f} s')
    if report.get('real_time_factor'):
        lines.append(f'real-time factor achieved {report["real_time_factor"]:.1f}x '
                     f'({report["loop_wall_time_s"]:.1f} s wall for the loop)')
    return '\n'.join(lines)
