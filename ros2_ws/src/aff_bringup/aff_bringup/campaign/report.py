"""
The campaign report: percentiles of the key metrics per factor level, and PNG plots.

Everything is drawn from the directory alone (``results.parquet`` and the runs' traces), so
``aff-sitl campaign report DIR`` redraws it at any time:

* ``report.txt``: per factor and level, the number of runs and the 5th/50th/95th percentiles
  and maximum of the worst range error and of its RMS (ft);
* ``cdf_max_range_error.png``: the empirical CDF of max |R - R_com| over the runs;
* ``box_<factor>.png``: box plots of max |R - R_com| per level of each factor;
* ``worst_run.png``: the range trace R(t) and R_com(t) of the run with the largest error.

The worst range error is ``settled_max_abs_ft`` (t > 30 s, the paper's metric) where the runs
are long enough to have it, else ``max_abs_range_error_ft`` (the whole run).
"""

import json
import os

import numpy as np

from aff_common.units import FT

PERCENTILES = (5, 50, 95)
SETTLED, WHOLE = 'settled_max_abs_ft', 'max_abs_range_error_ft'
META = ('run_id', 'engine', 'status', 'exit_code', 'reason', 'wall_time_s', 'domain_id')


def key_metrics(rows):
    """Return ``(worst-error column, RMS column)`` the report uses for these rows."""
    ok = [r for r in rows if r['status'] == 'ok']
    if ok and all(r.get(SETTLED) is not None for r in ok):
        return SETTLED, 'settled_rms_ft'
    return WHOLE, None


def factors_of(rows, names):
    """Return the factor columns among ``names`` that vary over the rows."""
    return [n for n in names if len({json.dumps(r.get(n)) for r in rows}) > 1]


def level_table(rows, factors):
    """
    Return ``{factor: {level: stats}}`` over the rows that succeeded.

    ``stats`` holds ``n``, ``failed`` and, for each key metric, ``p5``, ``p50``, ``p95`` and
    ``max`` [ft].
    """
    worst, rms = key_metrics(rows)
    table = {}
    for factor in factors:
        levels = {}
        for row in rows:
            levels.setdefault(row.get(factor), []).append(row)
        table[factor] = {}
        for level, group in levels.items():
            ok = [r for r in group if r['status'] == 'ok']
            stats = {'n': len(group), 'failed': len(group) - len(ok)}
            for metric in (worst, rms):
                values = np.array([r[metric] for r in ok if metric and r.get(metric) is not None],
                                  dtype=float)
                if metric and values.size:
                    stats[metric] = {**{f'p{p}': float(np.percentile(values, p))
                                        for p in PERCENTILES}, 'max': float(values.max())}
            table[factor][level] = stats
    return table


def format_table(table, rows):
    """Return the text of ``report.txt``."""
    worst, rms = key_metrics(rows)
    failed = sum(r['status'] != 'ok' for r in rows)
    lines = [f'{len(rows)} runs, {failed} failed; worst range error: {worst} (ft)'
             + (f', RMS: {rms}' if rms else '')]
    for factor, levels in table.items():
        lines.append(f'--- {factor} ---')
        lines.append(f'{"level":<22}{"n":>4}{"fail":>5}' + ''.join(
            f'{"p" + str(p):>8}' for p in PERCENTILES) + f'{"max":>8}'
                     + (f'{"rms p50":>9}' if rms else ''))
        for level, s in levels.items():
            w = s.get(worst)
            cells = ''.join(f'{w["p" + str(p)]:8.1f}' for p in PERCENTILES) + \
                f'{w["max"]:8.1f}' if w else f'{"n/a":>32}'
            if rms:
                cells += f'{s[rms]["p50"]:9.1f}' if rms in s else f'{"n/a":>9}'
            lines.append(f'{str(level)[:21]:<22}{s["n"]:>4}{s["failed"]:>5}{cells}')
    return '\n'.join(lines)


def _figure():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def draw(camp_dir, rows, factors):
    """Draw the PNG plots into ``camp_dir``; return their paths."""
    plt = _figure()
    worst, _ = key_metrics(rows)
    ok = [r for r in rows if r['status'] == 'ok' and r.get(worst) is not None]
    files = []
    if not ok:
        return files
    values = np.sort([r[worst] for r in ok])
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.step(values, np.arange(1, values.size + 1) / values.size, where='post')
    ax.set_xlabel(f'max |R - R_com| [ft] ({worst})')
    ax.set_ylabel('fraction of runs')
    ax.set_title(f'CDF of the worst range error, {values.size} runs')
    ax.grid(True, alpha=0.3)
    files.append(_save(fig, os.path.join(camp_dir, 'cdf_max_range_error.png')))
    for factor in factors:
        levels = sorted({json.dumps(r.get(factor)) for r in ok})
        data = [[r[worst] for r in ok if json.dumps(r.get(factor)) == lv] for lv in levels]
        fig, ax = plt.subplots(figsize=(max(4, 1.2 * len(levels) + 2), 4))
        ax.boxplot(data)
        ax.set_xticks(range(1, len(levels) + 1), [json.loads(lv) for lv in levels])
        ax.set_xlabel(factor)
        ax.set_ylabel('max |R - R_com| [ft]')
        ax.grid(True, axis='y', alpha=0.3)
        safe = ''.join(c if c.isalnum() or c in '._-' else '_' for c in factor)
        files.append(_save(fig, os.path.join(camp_dir, f'box_{safe}.png')))
    worst_row = max(ok, key=lambda r: r[worst])
    trace_path = os.path.join(camp_dir, 'runs', worst_row['run_id'], 'trace.json')
    if os.path.exists(trace_path):
        with open(trace_path, encoding='utf-8') as f:
            trace = json.load(f)
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(trace['t'], np.array(trace['R']) / FT, label='R')
        ax.plot(trace['t'], np.array(trace['R_com']) / FT, '--', label='R_com')
        ax.set_xlabel('t [s]')
        ax.set_ylabel('range [ft]')
        levels = ', '.join(f'{f}={worst_row.get(f)}' for f in factors)
        ax.set_title(f'worst run {worst_row["run_id"]} ({levels}): {worst_row[worst]:.1f} ft',
                     fontsize=9)
        ax.legend()
        ax.grid(True, alpha=0.3)
        files.append(_save(fig, os.path.join(camp_dir, 'worst_run.png')))
    return files


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    import matplotlib.pyplot as plt
    plt.close(fig)
    return path


def make_report(camp_dir, factor_names=None):
    """
    Write ``report.txt`` and the plots of the campaign in ``camp_dir``; return the text.

    ``factor_names`` are the factor columns (default: every column that is neither the run's
    bookkeeping nor a metric, read from ``factors.json`` beside the table).
    """
    from .runner import read_rows
    rows = read_rows(camp_dir)
    if not rows:
        raise FileNotFoundError(f'{camp_dir}: no results.parquet with rows')
    if factor_names is None:
        with open(os.path.join(camp_dir, 'factors.json'), encoding='utf-8') as f:
            factor_names = json.load(f)
    factors = factors_of(rows, [n for n in factor_names if n not in ('seed', 'seeds')])
    text = format_table(level_table(rows, factors), rows)
    with open(os.path.join(camp_dir, 'report.txt'), 'w', encoding='utf-8') as f:
        f.write(text + '\n')
    draw(camp_dir, rows, factors)
    return text
