"""
Campaigns on Dask (aff_bringup.campaign): the in-process engine on the embedded cluster.

A small campaign (3 seeds x 2 guidance modes, 20 s, noisy LOS sensor) runs on an embedded
LocalCluster; its table must hold exactly the metrics of the same runs flown one by one,
outside Dask (resolved from the flags and parameters written out here, flown by the engine,
summarised from its recording); started again it runs nothing. A
campaign interrupted by SIGINT resumes: no run twice, none lost.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from aff_bringup import engine, runconfig
from aff_bringup.campaign import engines, report, runner, spec
from aff_recording.summary import summarize

CAMPAIGN = """
name: small
duration: 20
factors:
  seed: 3
  guidance: [adaptive, proportional]
  los_preset: [noisy]
"""


def single_run(seed, mode):
    """One run flown directly: the paper loop, noisy LOS, as ``aff-sitl run`` resolves it."""
    config = runconfig.resolve(guidance=mode, duration=20.0, seed=seed,
                               overrides={'los_sensor': {'preset': 'noisy'}})
    return engines.metrics(summarize(engine.fly(config).bag))


@pytest.fixture(scope='module')
def campaign_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('campaign')
    path = tmp / 'small.yaml'
    path.write_text(CAMPAIGN)
    c = spec.load(str(path))
    spec.validate(c)
    lines = []
    rows, failed = runner.run_campaign(c, str(tmp / 'out'), 'inprocess', workers=2,
                                       say=lines.append)
    return c, str(tmp / 'out'), rows, failed, lines


def test_table_equals_single_runs_with_the_same_seeds(campaign_dir):
    c, out, rows, failed, lines = campaign_dir
    assert failed == 0 and len(rows) == 6
    table = runner.read_rows(os.path.join(out, 'small'))
    assert sorted(r['run_id'] for r in table) == sorted(r.run_id for r in c.runs)
    by_levels = {(r['seed'], r['guidance']): r for r in table}
    assert set(by_levels) == {(s, m) for s in range(3) for m in ('adaptive', 'proportional')}
    for (seed, mode), row in by_levels.items():
        assert row['status'] == 'ok' and row['exit_code'] == 0 and row['reason'] == ''
        assert row['los_preset'] == 'noisy' and row['engine'] == 'inprocess'
        expected = single_run(seed, mode)
        assert {k: row[k] for k in expected} == expected
    # Noise makes the seeds differ, the law makes the modes differ.
    errors = {k: r['phase2_accelerate_rms_ft'] for k, r in by_levels.items()}
    assert len(set(errors.values())) == 6
    assert by_levels[(0, 'adaptive')]['duration_s'] == 20.0
    # One progress line per run, the last with nothing left.
    progress = [line for line in lines if ' done, ' in line]
    assert len(progress) == 6 and '6/6 done, 0 failed, 0 left' in progress[-1]


def test_a_campaign_started_again_runs_nothing(campaign_dir):
    c, out, rows, _, _ = campaign_dir
    lines = []
    again, failed = runner.run_campaign(c, out, 'inprocess', workers=2, say=lines.append)
    assert failed == 0 and again == runner.read_rows(os.path.join(out, 'small'))
    assert len(again) == 6 and lines == [
        '[campaign] small: 6 of 6 runs have a row already; 0 to run']


def test_rows_of_another_engine_are_not_resumed(campaign_dir):
    c, out, _, _, _ = campaign_dir
    with pytest.raises(runner.CampaignMismatch, match='rows of the inprocess engine'):
        runner.run_campaign(c, out, 'graph', workers=1, say=print)


def test_report_has_percentiles_per_level_and_the_plots(campaign_dir):
    _, out, rows, _, _ = campaign_dir
    camp = os.path.join(out, 'small')
    text = report.make_report(camp)
    worst, _ = report.key_metrics(rows)
    assert worst == 'max_abs_range_error_ft'  # 20 s runs: no t > 30 s window
    table = report.level_table(rows, ['guidance'])
    for mode in ('adaptive', 'proportional'):
        values = sorted(r[worst] for r in rows if r['guidance'] == mode)
        stats = table['guidance'][mode]
        assert stats['n'] == 3 and stats['failed'] == 0
        assert stats[worst]['p50'] == values[1] and stats[worst]['max'] == values[2]
    assert '--- guidance ---' in text and 'los_preset' not in text  # one level: not a factor
    for name in ('report.txt', 'cdf_max_range_error.png', 'box_guidance.png',
                 'worst_run.png'):
        assert os.path.getsize(os.path.join(camp, name)) > 1000 or name == 'report.txt'
    with open(os.path.join(camp, 'factors.json'), encoding='utf-8') as f:
        assert json.load(f) == ['seed', 'guidance', 'los_preset']


def test_a_failed_run_is_a_row_with_its_reason(tmp_path):
    bad = spec.Run('rbad', {'guidance.alpha': -1.0}, 0, None, None, None,
                   {'guidance': {'alpha': -1.0}}, 4.0)
    result = engines.execute(bad, 'inprocess', str(tmp_path / 'rbad'), 'failed')
    row = result['row']
    assert result['trace'] is None
    assert (row['status'], row['exit_code']) == ('failed', 2)
    assert row['reason'].startswith('guidance.alpha') and 'settled_rms_ft' not in row


# 100 s runs: rows keep coming for seconds after the second, so the SIGINT below always
# lands mid-campaign (with 20 s runs the eight could all end within one poll of the table).
SEEDS = """
name: resume
duration: 100
factors:
  seed: 8
"""


@pytest.mark.graph
def test_an_interrupted_campaign_resumes_without_running_a_run_twice(tmp_path):
    path = tmp_path / 'resume.yaml'
    path.write_text(SEEDS)
    out = tmp_path / 'out'
    table = out / 'resume' / 'results.parquet'
    cmd = [sys.executable, '-m', 'aff_bringup.cli', 'campaign', str(path), '--out', str(out),
           '--workers', '1']
    # The campaign gets SIGINT's default (Ctrl-C) whatever this suite inherited: a suite
    # started as a background job has SIGINT ignored, and so would the campaign.
    first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             stdin=subprocess.DEVNULL,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    while first.poll() is None and not (table.exists() and
                                        len(runner.read_rows(str(out / 'resume'))) >= 2):
        time.sleep(0.2)
    first.send_signal(signal.SIGINT)
    _, err = first.communicate(timeout=120)
    assert first.returncode == 130, err[-2000:]
    assert 'same command resumes' in err
    done = [r['run_id'] for r in runner.read_rows(str(out / 'resume'))]
    assert 2 <= len(done) < 8 and len(set(done)) == len(done)
    second = subprocess.run(cmd, capture_output=True, text=True, stdin=subprocess.DEVNULL,
                            timeout=600)
    assert second.returncode == 0, second.stderr[-2000:]
    assert f'{len(done)} of 8 runs have a row already; {8 - len(done)} to run' in second.stdout
    ran = [line for line in second.stdout.splitlines() if ' done, ' in line]
    assert len(ran) == 8 - len(done)
    rows = runner.read_rows(str(out / 'resume'))
    assert sorted(r['seed'] for r in rows) == list(range(8))
    assert [r['run_id'] for r in rows[:len(done)]] == done  # the first rows kept as they were
    assert os.path.exists(out / 'resume' / 'worst_run.png')


def _free_port():
    import socket
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.mark.graph
def test_external_cluster_finishes_every_run_when_a_worker_is_killed(tmp_path):
    """``dask scheduler`` and two ``dask worker``: one is killed mid-campaign, none lost."""
    dask = [os.path.join(os.path.dirname(sys.executable), 'dask')]
    address = f'tcp://127.0.0.1:{_free_port()}'
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                 stdin=subprocess.DEVNULL)
    procs = [subprocess.Popen(dask + ['scheduler', '--host', '127.0.0.1', '--port',
                                      address.rsplit(':', 1)[1], '--no-dashboard'], **quiet)]
    try:
        for name in ('a', 'b'):
            procs.append(subprocess.Popen(dask + ['worker', address, '--nthreads', '1',
                                                  '--no-nanny', '--no-dashboard', '--name',
                                                  name], **quiet))
        from distributed import Client
        with Client(address, timeout='60s') as client:
            client.wait_for_workers(2, timeout=120)
        path = tmp_path / 'resume.yaml'
        path.write_text(SEEDS)
        c = spec.load(str(path))
        killed = []

        def say(line):
            if ' done, ' in line and not killed:  # the first run is back: kill worker a
                procs[1].send_signal(signal.SIGKILL)
                killed.append(procs[1].wait(timeout=30))
        rows, failed = runner.run_campaign(c, str(tmp_path / 'out'), 'inprocess',
                                           scheduler=address, say=say)
        assert killed == [-signal.SIGKILL] and procs[2].poll() is None
        assert failed == 0 and sorted(r['seed'] for r in rows) == list(range(8))
        table = runner.read_rows(str(tmp_path / 'out' / 'resume'))
        assert len({r['run_id'] for r in table}) == len(table) == 8
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                proc.terminate()
                proc.wait(timeout=30)


def test_campaign_report_redraws_from_the_directory(campaign_dir, capsys):
    from aff_bringup import cli
    _, out, _, _, _ = campaign_dir
    camp = os.path.join(out, 'small')
    for name in ('report.txt', 'worst_run.png'):
        os.remove(os.path.join(camp, name))
    assert cli.main(['campaign', 'report', camp]) == 0
    printed = capsys.readouterr().out
    with open(os.path.join(camp, 'report.txt'), encoding='utf-8') as f:
        assert f.read() == printed
    assert os.path.exists(os.path.join(camp, 'worst_run.png'))
    assert cli.main(['campaign', 'report', os.path.join(out, 'nothing')]) == 2


WINDY = """
name: windy
duration: 1
factors:
  plant: [helicopter]
  wind_speed: [0.0, 60.0, 100.0]
"""


def test_cli_exit_code_is_10_plus_the_failed_runs(tmp_path, capsys):
    """No hover trim exists in a 60 or 100 m/s wind: two runs fail in flight, exit 10 + 2."""
    from aff_bringup import cli
    path = tmp_path / 'windy.yaml'
    path.write_text(WINDY)
    out = tmp_path / 'out'
    argv = ['campaign', str(path), '--out', str(out), '--workers', '1']
    assert cli.main(argv) == 12
    err = capsys.readouterr().err
    assert 'aff-sitl: 2 of 3 runs failed (2 in this session)' in err
    rows = {r['wind_speed']: r for r in runner.read_rows(str(out / 'windy'))}
    assert sorted(rows) == [0.0, 60.0, 100.0]
    assert (rows[0.0]['status'], rows[0.0]['exit_code'], rows[0.0]['reason']) == ('ok', 0, '')
    for wind in (60.0, 100.0):
        assert (rows[wind]['status'], rows[wind]['exit_code']) == ('failed', 1)
        assert rows[wind]['reason'].startswith('TrimError: trim: no convergence')
    # Started again: nothing to run, the table still counts its failed runs.
    assert cli.main(argv) == 12
    assert 'aff-sitl: 2 of 3 runs failed (0 in this session)' in capsys.readouterr().err


def test_the_graph_engine_composes_the_nodes_unless_told_otherwise(tmp_path, capsys):
    from aff_bringup import cli
    run = spec.Run('r1', {}, 4, 'helicopter', None, None, {}, 20.0)
    composed = engines.graph_command(run, str(tmp_path))
    apart = engines.graph_command(run, str(tmp_path), 'per-node')
    assert composed[composed.index('--processes') + 1] == 'one'
    assert apart[apart.index('--processes') + 1] == 'per-node'
    path = tmp_path / 'seeds.yaml'
    path.write_text('name: seeds\nduration: 1\nfactors:\n  seed: 1\n')
    argv = ['campaign', str(path), '--out', str(tmp_path / 'out'), '--processes', 'per-node']
    assert cli.main(argv) == 2  # the in-process engine has no node processes to lay out
    assert ('--processes per-node: only with --engine graph (the inprocess engine runs no '
            'processes per node)') in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()
