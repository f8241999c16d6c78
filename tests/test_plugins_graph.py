"""
The example plug-ins flown every way the built-in ones fly (docs/plugins.md).

The law ``pd_range`` and the LOS sensor model ``radar`` (examples/aff_pd_range and
examples/aff_radar_los, installed by ``make venv``; no edit under ros2_ws/src/) fly as a
graph with a process per node and composed, with their own parameter sections in a
``--config`` file: the two bags are payload-identical and equal the in-process engine's byte
for byte; ``aff-sitl resim`` of their nodes gives the recorded outputs; the run's figures and
``aff-sitl plot``'s draw its range. Their numbers against theory, a campaign factor of the
law's parameter and the rclpy node are in tests/test_plugins.py (in process).
"""

import os
import re
import sys

import numpy as np
import pytest

from conftest import aff_sitl, engine_differences, flight, RUN_CONTROL

from aff_recording import plot, summary

pytestmark = pytest.mark.graph

DURATION = 20.0
PARAMS = """guidance:
  ros__parameters:
    pd_range.kp: 0.25
los_sensor:
  ros__parameters:
    model: radar
    radar.range_noise_fraction: 0.01
"""


def _arguments(tmp, processes):
    (tmp / 'pd.yaml').write_text(PARAMS)
    return ['run', '--guidance', 'pd_range', '--config', tmp / 'pd.yaml', '--duration',
            str(DURATION), '--processes', processes]


FLOWN = {processes: flight(f'pd_range_{processes}', lambda tmp, p=processes: _arguments(
    tmp, p) + ['--out', tmp / 'run'] + (['--no-plot'] if p == 'one' else []))
    for processes in ('per-node', 'one')}


def test_per_node_composed_and_in_process_give_the_same_bytes(tmp_path):
    per_node, _ = FLOWN['per-node']()
    composed, _ = FLOWN['one']()
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'tools'))
    from compare_bags import compare, payloads
    ignore = set(RUN_CONTROL)
    assert compare(payloads(str(per_node / 'run'), ignore),
                   payloads(str(composed / 'run'), ignore)) == []
    differences, flown = engine_differences(per_node / 'run', _arguments(tmp_path, 'one'),
                                            tmp_path)
    assert differences == []
    # The law flew with its own parameter: the guidance state is pd_range's (no NN); the
    # radar's range error is about its 1 % of the range.
    s = summary.load_series(flown.bag)
    assert 'sig_W_norm' not in s or np.all(s['sig_W_norm'] == 0.0)
    assert 0.008 < np.std((s['sig_R'] - s['R']) / s['R']) < 0.012
    assert flown.counters['guidance']['fallback_ticks'] == 0


def test_resim_of_the_plug_in_nodes_is_bit_identical():
    tmp, _ = FLOWN['per-node']()
    done = aff_sitl('resim', tmp / 'run', '--nodes', 'guidance,los_sensor', timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert 'outputs are bit-identical to the recording' in done.stdout
    ticks = round(DURATION * 50) + 1
    for topic in ('/follower/secondary/guidance/state', '/follower/secondary/los'):
        assert re.search(rf'{topic} +{ticks} +{ticks} +{ticks}\n', done.stdout), done.stdout


def test_the_figures_draw_the_plug_ins_range(tmp_path):
    tmp, _ = FLOWN['per-node']()
    run = tmp / 'run'
    assert os.path.isfile(run / 'figures' / 'panels_run.png')  # drawn by the run itself
    drawn = plot.make_figures([str(run)], str(tmp_path), formats=('png',))
    t, r = drawn['figures']['panels_run']['range [ft]']['R']
    s = summary.load_series(str(run))
    np.testing.assert_allclose(r, s['R'] / 0.3048, rtol=1e-12)
    assert t[-1] == DURATION
