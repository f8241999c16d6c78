"""
One flight, two engines: the in-process engine gives the graph's bag, byte for byte.

Each case flies composed as ``aff-sitl run`` (a lockstep graph of real nodes) and again in
process (:func:`aff_bringup.engine.fly`, the same configuration resolved the same way): every
recorded message's CDR bytes agree, and so do the campaign rows of the two (the summary's
metrics). On each plant the cases fly each LOS preset (ideal, noisy, camera), each navigation
(truth, ekf) and the datalink presets default, lossy and outage; the ideal link is flown by
both engines in tests/test_campaign_graph.py (point mass, navigation x datalink x seed) and
tests/test_formation_graph.py (three helicopters). The durations cross the box's first turn
(40 s) and, with the outage preset, the outage (60-63 s).
"""

import json

import pytest

from aff_bringup.campaign import engines
from aff_recording.summary import summarize

from conftest import engine_differences, flight

pytestmark = pytest.mark.graph

NOISY = """los_sensor:
  ros__parameters:
    preset: noisy
    dropout_probability: 0.05
"""
CAMERA = """los_sensor:
  ros__parameters:
    preset: camera
"""
CASES = {
    # name: (arguments, LOS configuration or None)
    'pm_noisy_ekf_outage': (['--navigation', 'ekf', '--sensors', 'gtmax', '--datalink',
                             'outage', '--seed', '3', '--duration', '64'], NOISY),
    'pm_ekf_default': (['--navigation', 'ekf', '--datalink', 'default', '--duration', '45'],
                       None),
    'heli_camera_lossy': (['--plant', 'helicopter', '--datalink', 'lossy', '--seed', '1',
                           '--duration', '45'], CAMERA),
    'heli_noisy_ekf_outage': (['--plant', 'helicopter', '--navigation', 'ekf', '--sensors',
                               'degraded', '--datalink', 'outage', '--seed', '2',
                               '--duration', '64'], NOISY),
    'pm_camera_lossy': (['--datalink', 'lossy', '--seed', '4', '--duration', '45'], CAMERA),
    'heli_ideal_default': (['--plant', 'helicopter', '--datalink', 'default', '--seed', '5',
                            '--duration', '45'], None),
}


def _arguments(name, tmp):
    extra, los = CASES[name]
    args = ['run', *extra, '--processes', 'one', '--no-plot']
    if los:
        (tmp / 'los.yaml').write_text(los)
        args += ['--config', tmp / 'los.yaml']
    return args


FLOWN = {name: flight(name, lambda tmp, name=name: _arguments(name, tmp) + [
    '--out', tmp / 'run'], timeout=1200) for name in CASES}


@pytest.mark.parametrize('name', sorted(CASES))
def test_the_in_process_engine_gives_the_graphs_bag_and_row(name, tmp_path):
    tmp, _ = FLOWN[name]()
    bag_dir = tmp / 'run'
    differences, flown = engine_differences(bag_dir, _arguments(name, tmp), tmp_path)
    assert differences == []
    # The same campaign row from either engine (what campaigns compare).
    with open(bag_dir / 'summary.json', encoding='utf-8') as f:
        graph_row = engines.metrics(json.load(f))
    assert engines.metrics(summarize(flown.bag)) == graph_row
    # What each case is for happened (a case that flew nothing would agree trivially).
    duration = float(CASES[name][0][CASES[name][0].index('--duration') + 1])
    counts = flown.bag.topics()
    assert counts['/follower/odom'] == round(duration * 100) + 1
    if 'outage' in name:
        assert flown.counters['guidance']['fallback_ticks'] > 100   # 3 s at 50 Hz, less
    if 'noisy' in name or 'camera' in name:
        assert flown.counters['guidance']['los_missing'] > 0
    if 'lossy' in name:  # 30 % of the frames lost each way
        for link in ('downlink', 'uplink'):
            c = flown.counters[link]
            assert 0.25 < c['dropped'] / c['sent'] < 0.35, (link, c)
    if 'ekf' in name:
        assert counts['/follower/imu'] == counts['/follower/odom']
