"""
Campaigns with the graph engine: each run the real node graph (aff-sitl run), on Dask.

Two runs of 40 s (seed 1, adaptive law, ideal and noisy LOS sensor) fly as graphs on the
embedded cluster, two at once, each in a ROS domain of its own; their rows must equal the
in-process engine's. With the ideal sensor the two engines agree bit for bit, the settled
window (t > 30 s) included: a bag's stamps [ns] become the loop's tick times exactly. With noise
they agree to the last digits only: the graph carries a LOS sample as a relative position
(PointStamped), and guidance turns it back into range and azimuth (aff_bringup/loop.py).
"""

import pytest

from aff_bringup.campaign import runner, spec

CAMPAIGN = """
name: engines
duration: 40
factors:
  seed: [1]
  guidance: [adaptive]
  los_preset: [ideal, noisy]
"""
SKIP = ('engine', 'wall_time_s', 'domain_id')


@pytest.mark.graph
def test_graph_rows_equal_inprocess_rows(tmp_path):
    path = tmp_path / 'engines.yaml'
    path.write_text(CAMPAIGN)
    c = spec.load(str(path))
    graph_rows, failed = runner.run_campaign(c, str(tmp_path / 'graph'), 'graph',
                                             keep_bags='failed', workers=2, say=print)
    assert failed == 0
    inproc_rows, failed = runner.run_campaign(c, str(tmp_path / 'inproc'), 'inprocess',
                                              workers=1, say=print)
    assert failed == 0
    graph = {r['los_preset']: r for r in graph_rows}
    inproc = {r['los_preset']: r for r in inproc_rows}
    assert graph['ideal']['domain_id'] != graph['noisy']['domain_id']
    assert all(r['engine'] == 'graph' and r['status'] == 'ok' for r in graph.values())
    columns = [k for k in graph['ideal'] if k not in SKIP]
    assert {k: graph['ideal'][k] for k in columns} == {k: inproc['ideal'][k] for k in columns}
    for k in columns:
        if isinstance(graph['noisy'][k], float):
            assert graph['noisy'][k] == pytest.approx(inproc['noisy'][k], rel=1e-9, abs=1e-9)
        else:
            assert graph['noisy'][k] == inproc['noisy'][k]
    # The noise is felt: the two sensors give different errors.
    assert graph['ideal']['phase2_accelerate_rms_ft'] != graph['noisy'][
        'phase2_accelerate_rms_ft']
    # --keep-bags failed: a run that succeeded keeps its trace, not its bag.
    for row in graph_rows:
        run_dir = tmp_path / 'graph' / 'engines' / 'runs' / row['run_id']
        assert (run_dir / 'trace.json').exists() and not (run_dir / 'bag').exists()
        # The graph engine's default layout: the nodes composed (the recorder apart).
        assert '(9 nodes in 2 processes, ' in (run_dir / 'run.log').read_text()
