"""
Campaigns with the graph engine: each run the real node graph (aff-sitl run), on Dask.

A campaign of navigation x datalink x seed (truth and the EKF on its ideal sensors, the ideal
and the lossy link, two seeds; 20 s, adaptive law, noisy LOS sensor) flies as graphs on
the embedded cluster, two at once, each in a ROS domain of its own; every row must equal the
in-process engine's in every column, bit for bit: both engines run the nodes' own ticks on
the same bytes (tests/test_engines.py).
"""

import pytest

from aff_bringup.campaign import runner, spec

CAMPAIGN = """
name: engines
duration: 20
config: los.yaml
factors:
  navigation: [truth, ekf]
  datalink: [ideal, lossy]
  seed: [1, 2]
"""
NOISY = """los_sensor:
  ros__parameters:
    preset: noisy
"""
FACTORS = ('navigation', 'datalink', 'seed')
SKIP = ('engine', 'wall_time_s', 'domain_id')


@pytest.mark.graph
def test_graph_rows_equal_inprocess_rows(tmp_path):
    path = tmp_path / 'engines.yaml'
    path.write_text(CAMPAIGN)
    (tmp_path / 'los.yaml').write_text(NOISY)
    c = spec.load(str(path))
    graph_rows, failed = runner.run_campaign(c, str(tmp_path / 'graph'), 'graph',
                                             keep_bags='failed', workers=2, say=print)
    assert failed == 0
    inproc_rows, failed = runner.run_campaign(c, str(tmp_path / 'inproc'), 'inprocess',
                                              workers=1, say=print)
    assert failed == 0
    graph = {tuple(r[f] for f in FACTORS): r for r in graph_rows}
    inproc = {tuple(r[f] for f in FACTORS): r for r in inproc_rows}
    assert len(graph) == len(inproc) == 8
    assert len({r['domain_id'] for r in graph_rows}) > 1
    assert all(r['engine'] == 'graph' and r['status'] == 'ok' for r in graph.values())
    columns = [k for k in graph_rows[0] if k not in SKIP]
    for key, row in graph.items():
        assert {k: row[k] for k in columns} == {k: inproc[key][k] for k in columns}, key
    # Each factor is felt: the rows differ with the navigation, the link and the seed.
    final = {key: row['final_range_ft'] for key, row in graph.items()}
    assert len(set(final.values())) == 8, final
    # --keep-bags failed: a run that succeeded keeps its trace, not its bag.
    for row in graph_rows:
        run_dir = tmp_path / 'graph' / 'engines' / 'runs' / row['run_id']
        assert (run_dir / 'trace.json').exists() and not (run_dir / 'bag').exists()
        # The graph engine's default layout: the nodes composed (the recorder apart).
        assert ' nodes in 2 processes, ' in (run_dir / 'run.log').read_text()
