"""
``aff-sitl plot``: the paper's figures (docs/paper-notes.md §6.2) from one or several bags.

Figures (PNG and SVG, feet by default, ``units='si'`` for metres; angles in degrees)::

    fig08_trajectory          the leader's North-East path with each follower's (Fig. 8)
    fig08_formation           a formation bag: every vehicle's path, and each follower's
                              range error to the vehicle it tracks (then a panel page per
                              follower, and compare_panels overlays them)
    fig09_panels_<label>      range R, R_c, R_com; LOS and heading; bank; pitch; yaw
    fig10_panels_<label>      against time, one page per bag, numbered after the paper by
    fig12_panels_<label>      the bag's guidance mode (proportional 9, adaptive 10,
                              acceleration 12; other modes: panels_<label>)
    fig11_nn_output           the NN output V_ad with the leader's velocity along the LOS
                              (velocity-law bags; the acceleration law's V_ad is an
                              acceleration and is left out)
    compare_panels            several bags: range, range error, heading and attitudes
                              overlaid with a legend (the three guidance modes on a page)
    height_profile            three-dimensional runs (a leader that climbs, or the 3-D law:
                              docs/guidance-3d.md): leader and follower height against time,
                              and the 3-D range error S - S_com

The data come from :func:`aff_recording.summary.load_series`. :func:`make_figures` returns what
was drawn, read back from the figures' lines, so tests check the plotted numbers.
"""

import json
import os
from pathlib import Path

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402 -- the backend must be chosen first
import numpy as np  # noqa: E402

from aff_common.topics import (FOLLOWER_NS, GUIDANCE_STATE, in_namespace, LEADER_NS,  # noqa: E402
                               odom_topic, SECONDARY)
from aff_common.units import FT  # noqa: E402
from aff_guidance.params import GuidanceParams  # noqa: E402

from . import baginput, summary  # noqa: E402

NEEDED_TOPICS = (odom_topic(LEADER_NS), odom_topic(FOLLOWER_NS), GUIDANCE_STATE)
"""Topics every figure needs (truth of both vehicles and the guidance's signals)."""
UNITS = {'ft': (FT, 'ft', 'ft/s'), 'si': (1.0, 'm', 'm/s')}
"""``units`` -> (metres per length unit, length label, speed label)."""
PAPER_FIGURE = {'proportional': 'fig09', 'adaptive': 'fig10', 'acceleration': 'fig12'}
MODE_TITLE = {'proportional': 'proportional guidance, no NN (paper Fig. 9)',
              'adaptive': 'adaptive guidance with NN (paper Fig. 10)',
              'acceleration': 'acceleration-command guidance (paper Fig. 12)'}
FORMATS = ('png', 'svg')
_COLORS = ('tab:blue', 'tab:red', 'tab:green', 'tab:purple', 'tab:orange', 'tab:brown')


class Run:
    """
    The plotted data of one follower of a bag: its label, guidance mode and series (SI).

    A formation bag gives a Run per follower; ``target`` is the vehicle its series'
    ``leader_*`` are (``/leader``, or the follower ahead in a string), ``formation`` the
    bag's path (None for a one-follower bag); ``slant_cmd`` is the commanded slant range [m]
    (docs/guidance-3d.md §2).
    """

    def __init__(self, path, label, mode, series, slant_cmd=None, target=LEADER_NS,
                 formation=None):
        self.path = path
        self.label = label
        self.mode = mode
        self.series = series
        self.slant_cmd = slant_cmd
        self.target = target
        self.formation = formation


def _guidance_mode(config, key):
    try:  # a recorded guidance configuration without 'mode' ran the default law
        return json.loads(config[key]).get('mode', GuidanceParams.mode)
    except (KeyError, ValueError):
        return None


def _slant_command(series, config, key):
    """Return the commanded slant range [m] of a run whose guidance config is ``config[key]``."""
    try:
        guidance = json.loads(config.get(key, '{}'))
    except ValueError:
        guidance = {}
    return float(np.hypot(*summary.formation_command_3d(series, {'guidance': guidance})))


def _formation_runs(opened, path, label, several):
    """Return a Run per follower of the formation bag ``opened``."""
    from .formation_summary import formation_info
    info = formation_info(opened)
    config = opened.mcap_metadata().get('config', {})
    topics = [odom_topic(LEADER_NS)]
    for ns in info['namespaces']:
        topics += [odom_topic(ns), in_namespace(GUIDANCE_STATE, ns)]
    baginput.require_topics(opened, topics, path, 'plot')
    runs = []
    for ns, target in zip(info['namespaces'], info['targets']):
        try:
            series = summary.load_series(opened, ns, target)
        except ValueError as exc:
            raise baginput.BadInput(str(exc)) from None
        name, key = ns.strip('/'), f'{ns}/{SECONDARY}/guidance'
        runs.append(Run(str(path), f'{label}{name}' if several else name,
                        _guidance_mode(config, key), series, _slant_command(series, config, key),
                        target=target, formation=str(path)))
    return runs


def load_runs(paths, labels=None, stream=None):
    """
    Open and read every bag; return a list of :class:`Run`.

    Raises :class:`aff_recording.baginput.BadInput` before anything is drawn if one bag is
    unusable. Labels default to the bag directory's name, made unique.

    """
    runs = []
    for i, path in enumerate(paths):
        kwargs = {} if stream is None else {'stream': stream}
        opened = baginput.open_input(path, (), 'plot', **kwargs)
        p = Path(path)
        label = labels[i] if labels else (p.name if p.is_dir() else p.stem)
        if 'formation' in opened.mcap_metadata():
            runs += _formation_runs(opened, path, label + '/', len(paths) > 1)
            continue
        baginput.require_topics(opened, NEEDED_TOPICS, path, 'plot')
        try:
            series = summary.load_series(opened)
        except ValueError as exc:
            raise baginput.BadInput(str(exc)) from None
        config = opened.mcap_metadata().get('config', {})
        runs.append(Run(str(path), label, _guidance_mode(config, 'guidance'), series,
                        _slant_command(series, config, 'guidance')))
    seen = {}
    for run in runs:  # 'adaptive', 'adaptive' -> 'adaptive', 'adaptive-2'
        seen[run.label] = seen.get(run.label, 0) + 1
        if seen[run.label] > 1:
            run.label = f'{run.label}-{seen[run.label]}'
    return runs


def _deg_unwrapped(angle):
    return np.degrees(np.unwrap(angle))


def _save(fig, out_dir, name, formats):
    paths = []
    for ext in formats:
        path = os.path.join(out_dir, f'{name}.{ext}')
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths


def _read_back(fig):
    """Return ``{panel y-label: {line label: (x, y)}}`` of a drawn figure."""
    panels = {}
    for ax in fig.axes:
        lines = {}
        for line in ax.get_lines():
            if not line.get_label().startswith('_'):
                lines[line.get_label()] = (np.asarray(line.get_xdata(), dtype=float),
                                           np.asarray(line.get_ydata(), dtype=float))
        panels[ax.get_ylabel()] = lines
    return panels


def _finish_axes(ax, ylabel, legend=True):
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.35)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(loc='best', fontsize=8, framealpha=0.85)


def fig_trajectory(runs, units):
    """Fig. 8: the leader's North-East path and each follower's."""
    scale, length, _ = UNITS[units]
    fig, ax = plt.subplots(figsize=(7.5, 7.0), layout='constrained')
    first = runs[0].series['leader_ne']
    ax.plot(first[:, 1] / scale, first[:, 0] / scale, color='black', lw=2.2, label='leader')
    for i, run in enumerate(runs[1:], 1):  # a different leader path gets its own line
        other = run.series['leader_ne']
        if other.shape != first.shape or not np.allclose(other, first):
            ax.plot(other[:, 1] / scale, other[:, 0] / scale, color='black', lw=1.2,
                    ls=(0, (4, 2 + i)), label=f'leader ({run.label})')
    for i, run in enumerate(runs):
        ne = run.series['follower_ne']
        ax.plot(ne[:, 1] / scale, ne[:, 0] / scale, color=_COLORS[i % len(_COLORS)],
                lw=1.3, label=f'follower ({run.label})')
        ax.plot(ne[0, 1] / scale, ne[0, 0] / scale, 'o', color=_COLORS[i % len(_COLORS)],
                ms=5, label='_start')
    ax.plot(first[0, 1] / scale, first[0, 0] / scale, 's', color='black', ms=6,
            label='_leader start')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel(f'East [{length}]')
    ax.set_title('Fig. 8: leader and follower trajectories (North-East; start: o, \u25a0)')
    _finish_axes(ax, f'North [{length}]')
    return fig


def fig_formation(runs, units):
    """Fig. 8 of a formation: the leader's path and every follower's, with the range errors."""
    scale, length, _ = UNITS[units]
    fig, (ax, ax_err) = plt.subplots(1, 2, figsize=(13.0, 6.5), layout='constrained',
                                     gridspec_kw={'width_ratios': [1.1, 1.0]})
    leader = next((r.series['leader_ne'] for r in runs if r.target == LEADER_NS), None)
    if leader is not None:
        ax.plot(leader[:, 1] / scale, leader[:, 0] / scale, color='black', lw=2.2,
                label='leader')
        ax.plot(leader[0, 1] / scale, leader[0, 0] / scale, 's', color='black', ms=6,
                label='_leader start')
    for i, run in enumerate(runs):
        color = _COLORS[i % len(_COLORS)]
        ne = run.series['follower_ne']
        ax.plot(ne[:, 1] / scale, ne[:, 0] / scale, color=color, lw=1.3,
                label=f'{run.label} (tracks {run.target.strip("/")})')
        ax.plot(ne[0, 1] / scale, ne[0, 0] / scale, 'o', color=color, ms=5, label='_start')
        s = run.series
        ax_err.plot(s['t'], (s['R'] - s['sig_R_com']) / scale, color=color, lw=1.1,
                    label=run.label)
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel(f'East [{length}]')
    ax.set_title('Fig. 8, formation: every vehicle (North-East; start: o, \u25a0)')
    _finish_axes(ax, f'North [{length}]')
    ax_err.set_xlabel('t [s]')
    ax_err.set_title('range error to the tracked vehicle, per follower')
    _finish_axes(ax_err, f'R - R_com [{length}]')
    return fig


def _panel_rows(ax_range, ax_los, ax_bank, ax_pitch, ax_yaw, run, scale, color=None,
                tag=''):
    s, t = run.series, run.series['t']
    suffix = f' ({tag})' if tag else ''
    ax_range.plot(t, s['R'] / scale, color=color or 'tab:blue', lw=1.4, label='R' + suffix)
    if not tag:
        if 'sig_R_c' in s:
            ax_range.plot(t, s['sig_R_c'] / scale, color='tab:orange', lw=1.1, ls='--',
                          label='R_c (filtered command)')
        if 'sig_R_com' in s:
            ax_range.plot(t, s['sig_R_com'] / scale, color='black', lw=1.0, ls=':',
                          label='R_com (commanded)')
        ax_los.plot(t, _deg_unwrapped(s['lambda']), color='tab:green', lw=1.3,
                    label='\u03bb LOS angle')
    ax_los.plot(t, _deg_unwrapped(s['follower_heading']), color=color or 'tab:blue', lw=1.1,
                ls='-' if tag else '--', label='\u03c8_F heading' + suffix)
    ax_bank.plot(t, np.degrees(s['follower_roll']), color=color or 'tab:blue', lw=1.1,
                 label='\u03c6 bank' + suffix)
    ax_pitch.plot(t, np.degrees(s['follower_pitch']), color=color or 'tab:blue', lw=1.1,
                  label='\u03b8 pitch' + suffix)
    ax_yaw.plot(t, _deg_unwrapped(s['follower_heading']), color=color or 'tab:blue', lw=1.1,
                label='\u03c8 yaw' + suffix)


def _attitude_axes(ax_bank, ax_pitch):
    # The paper's axes (bank +-10 deg, pitch +-20 deg), wider if the data need it; a
    # level plant (the point-mass model has no attitude) says so instead of showing noise.
    for ax, half in ((ax_bank, 10.0), (ax_pitch, 20.0)):
        peak = max((float(np.nanmax(np.abs(line.get_ydata()))) for line in ax.get_lines()
                    if len(line.get_ydata())), default=0.0)
        ax.set_ylim(-max(half, 1.1 * peak), max(half, 1.1 * peak))
        if peak < 1e-9:
            ax.text(0.01, 0.06, 'level throughout (the point-mass plant has no attitude '
                    'dynamics)', transform=ax.transAxes, fontsize=8, color='0.35')


def fig_panels(run, units):
    """Figs. 9/10/12: range, LOS/heading, bank, pitch and yaw of one run against time."""
    scale, length, _ = UNITS[units]
    fig, axes = plt.subplots(5, 1, figsize=(8.5, 11.0), sharex=True, layout='constrained',
                             height_ratios=(1.6, 1.3, 1, 1, 1))
    _panel_rows(*axes, run, scale)
    for ax, ylabel in zip(axes, (f'range [{length}]', 'LOS, heading [deg]', 'bank [deg]',
                                 'pitch [deg]', 'yaw [deg]')):
        _finish_axes(ax, ylabel)
    _attitude_axes(axes[2], axes[3])
    axes[-1].set_xlabel('time [s]')
    what = MODE_TITLE.get(run.mode, f'guidance mode {run.mode}')
    fig.suptitle(f'{run.label}: {what}\nrange, LOS and heading angles, attitude')
    return fig


def fig_compare(runs, units):
    """Several runs overlaid: range, range error, heading, bank, pitch and yaw."""
    scale, length, _ = UNITS[units]
    fig, axes = plt.subplots(6, 1, figsize=(8.5, 12.5), sharex=True, layout='constrained',
                             height_ratios=(1.5, 1.3, 1.2, 1, 1, 1))
    for i, run in enumerate(runs):
        color = _COLORS[i % len(_COLORS)]
        s, t = run.series, run.series['t']
        _panel_rows(axes[0], axes[2], axes[3], axes[4], axes[5], run, scale, color, run.label)
        if 'sig_R_com' in s:
            axes[1].plot(t, (s['R'] - s['sig_R_com']) / scale, color=color, lw=1.2,
                         label=f'R - R_com ({run.label})')
    first = runs[0].series
    if 'sig_R_com' in first:
        axes[0].plot(first['t'], first['sig_R_com'] / scale, color='black', lw=1.0, ls=':',
                     label='R_com (commanded)')
    axes[2].plot(first['t'], _deg_unwrapped(first['lambda']), color='black', lw=1.0, ls=':',
                 label=f'\u03bb LOS angle ({runs[0].label})')
    axes[1].axhline(0.0, color='black', lw=0.8)
    for ax, ylabel in zip(axes, (f'range [{length}]', f'range error [{length}]',
                                 'LOS, heading [deg]', 'bank [deg]', 'pitch [deg]',
                                 'yaw [deg]')):
        _finish_axes(ax, ylabel)
    _attitude_axes(axes[3], axes[4])
    axes[-1].set_xlabel('time [s]')
    fig.suptitle('Guidance compared: ' + ', '.join(r.label for r in runs)
                 + '\nrange, range error R - R_com, heading and attitude')
    return fig


def fig_nn_output(runs, units):
    """Fig. 11: the NN output V_ad and the leader's velocity along the LOS."""
    _, _, speed = UNITS[units]
    scale = UNITS[units][0]
    fig, ax = plt.subplots(figsize=(8.5, 4.8), layout='constrained')
    drawn = []
    for i, run in enumerate(runs):
        s = run.series
        if 'sig_V_ad' not in s or run.mode == 'acceleration':
            continue  # the acceleration law's V_ad is an acceleration [m/s^2]: not Fig. 11
        color = _COLORS[i % len(_COLORS)]
        ax.plot(s['t'], s['sig_V_ad'] / scale, color=color, lw=1.4,
                label=f'V_ad NN output ({run.label})')
        drawn.append(run)
    if drawn:
        s = drawn[0].series
        ax.plot(s['t'], s['leader_los_velocity'] / scale, color='black', lw=1.1, ls='--',
                label='V_L cos(\u03c8_L - \u03bb) leader velocity along the LOS')
    ax.set_xlabel('time [s]')
    ax.set_title("Fig. 11: NN output and the leader's velocity along the LOS")
    _finish_axes(ax, f'velocity [{speed}]')
    return fig, bool(drawn)


def fig_heights(runs, units):
    """Height profile: leader and follower height, and the 3-D range error, against time."""
    scale, length, _ = UNITS[units]
    fig, (ax_h, ax_e) = plt.subplots(2, 1, figsize=(8.5, 6.4), sharex=True,
                                     layout='constrained', height_ratios=(1.6, 1))
    first = runs[0].series
    ax_h.plot(first['t'], first['leader_up'] / scale, color='black', lw=2.0, label='leader')
    for i, run in enumerate(runs):
        s, color = run.series, _COLORS[i % len(_COLORS)]
        slant, _ = summary.three_d_heights(s)
        ax_h.plot(s['t'], s['follower_up'] / scale, color=color, lw=1.3,
                  label=f'follower ({run.label})')
        ax_e.plot(s['t'], (slant - run.slant_cmd) / scale, color=color, lw=1.2,
                  label=f'S - S_com ({run.label})')
    ax_e.axhline(0.0, color='black', lw=0.8, label='_zero')
    ax_h.set_title('Height profile: leader and follower height; 3-D range error')
    ax_e.set_xlabel('time [s]')
    _finish_axes(ax_h, f'height [{length}]')
    _finish_axes(ax_e, f'3-D range error [{length}]')
    return fig


def make_figures(paths, out_dir, units='ft', labels=None, formats=FORMATS, stream=None):
    """
    Draw the figures of the bags ``paths`` into ``out_dir``.

    Returns ``{'files': [path, ...], 'figures': {name: {panel: {line: (x, y)}}}}``, the
    lines read back from the drawn figures (x in [s] or the length unit, y in the
    figure's units). Raises BadInput (nothing written) if a bag is unusable, ValueError
    for unknown ``units``.

    """
    if units not in UNITS:
        raise ValueError(f'units: {units!r} is not allowed; choose one of: ft, si')
    runs = load_runs(paths, labels, stream)
    os.makedirs(out_dir, exist_ok=True)
    drawn = {'files': [], 'figures': {}}

    def keep(name, fig):
        drawn['figures'][name] = _read_back(fig)
        drawn['files'] += _save(fig, out_dir, name, formats)
        plt.close(fig)

    formation = [r for r in runs if r.formation]
    if formation:  # a formation: every vehicle, and the range error of each follower
        keep('fig08_formation', fig_formation(formation, units))
    if len(formation) < len(runs):
        keep('fig08_trajectory', fig_trajectory([r for r in runs if not r.formation], units))
    for run in runs:
        safe = ''.join(c if c.isalnum() or c in '-_' else '_' for c in run.label)
        prefix = PAPER_FIGURE.get(run.mode)
        keep(f'{prefix}_panels_{safe}' if prefix else f'panels_{safe}', fig_panels(run, units))
    fig, any_nn = fig_nn_output(runs, units)
    if any_nn:
        keep('fig11_nn_output', fig)
    else:
        plt.close(fig)
    if len(runs) > 1:
        keep('compare_panels', fig_compare(runs, units))
    three_d = [run for run in runs if summary.is_three_d(run.series)]
    if three_d:
        keep('height_profile', fig_heights(three_d, units))
    return drawn
