"""
The Python entry point (aff_bringup.notebook.fly): one run on either engine, a table, a summary.

In process it must give what the engine and the summary give (the same table as
``load_series`` of the flight, the summary of ``aff-sitl run``); as a graph the same table and
summary, bit for bit; a bad run is a ConfigError naming the field, before anything flies.
"""

import json

import numpy as np
import pytest

from aff_bringup import engine, runconfig
from aff_bringup.notebook import fly
from aff_common.config import ConfigError
from aff_recording.summary import load_series, summarize

RUN = dict(duration=10.0, seed=3, datalink='lossy', overrides={'los_sensor': {'preset': 'noisy'}})


def test_in_process_the_table_is_the_flights_series_with_named_columns():
    run = fly(**RUN)
    flight = engine.fly(runconfig.resolve(duration=10.0, seed=3, datalink='lossy',
                                          overrides={'los_sensor': {'preset': 'noisy'}}))
    series = load_series(flight.bag)
    t = run.table['t']
    assert t[-1] == 10.0 and 490 < t.size <= 501   # 50 Hz guidance (once the link delivers)
    np.testing.assert_array_equal(run.table['R'], series['R'])
    np.testing.assert_array_equal(run.table['follower_north'], series['follower_ne'][:, 0])
    np.testing.assert_array_equal(run.table['leader_east'], series['leader_ne'][:, 1])
    np.testing.assert_array_equal(run.table['sig_V_ad'], series['sig_V_ad'])
    assert run.summary == summarize(flight.bag)
    assert run.counters['downlink']['dropped'] > 0  # the lossy link flew
    assert list(run.tables) == ['/follower']


def test_a_bad_run_is_refused_naming_the_field():
    with pytest.raises(ConfigError, match='datalink'):
        fly(datalink='perfect', duration=1.0)
    with pytest.raises(ConfigError, match="engine: 'ros'"):
        fly('ros', duration=1.0)


@pytest.mark.graph
def test_the_graph_gives_the_same_table_and_summary(tmp_path):
    graph = fly('graph', out=str(tmp_path / 'run'), **RUN)
    inprocess = fly(**RUN)
    assert graph.table.dtype == inprocess.table.dtype
    for name in graph.table.dtype.names:
        np.testing.assert_array_equal(graph.table[name], inprocess.table[name], err_msg=name)
    with open(tmp_path / 'run' / 'bag' / 'summary.json', encoding='utf-8') as f:
        recorded = json.load(f)
    assert graph.summary == recorded
    assert graph.summary['settled_range_error'] == inprocess.summary['settled_range_error']
