"""
Issue 14, three dimensions, as a node graph: the 3-D law on ``climb_box``, helicopter.

One composed (``--processes one``) lockstep run of ``aff-sitl run --scenario climb_box
--plant helicopter --config docs/examples/guidance_3d.yaml``; every number is read back from
its bag: with an independent reader (rosbags) for the truths and the command, and through
the run's summary (docs/guidance-3d.md). The 2-D law's side of the comparison is the
in-process test (``aff_bringup/test/test_guidance_3d.py``).
"""

import json
import os

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

from aff_common.units import FT

from conftest import flight, processes_of

pytestmark = [pytest.mark.graph, pytest.mark.timeout(1800)]

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(ROOT, 'docs', 'examples', 'guidance_3d.yaml')


CLIMB = flight('run', lambda tmp: [
    'run', '--scenario', 'climb_box', '--plant', 'helicopter', '--processes', 'one',
    '--config', CONFIG, '--out', tmp / 'climb_3d'], timeout=1500)


@pytest.fixture(scope='module')
def run():
    """Fly the run once; return (out dir, completed process, summary)."""
    tmp, done = CLIMB()
    out = tmp / 'climb_3d'
    with open(out / 'summary.json', encoding='utf-8') as f:
        return out, done, json.load(f)


def _read(out):
    """Return {topic: [(stamp [s], message), ...]} of the truths and the sent command."""
    store = get_typestore(Stores.ROS2_JAZZY)
    topics = ('/leader/odom', '/follower/odom', '/follower/secondary/guidance/command')
    series = {topic: [] for topic in topics}
    with Reader(out) as reader:
        connections = [c for c in reader.connections if c.topic in topics]
        for conn, _, raw in reader.messages(connections=connections):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            series[conn.topic].append((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
                                       msg))
    return series


def test_the_3d_law_keeps_the_3d_range_within_10_ft_after_30_s(run):
    out, done, summary = run
    assert processes_of(out) == []
    # Independently of the summary: the slant range from the two truths, on common stamps.
    series = _read(out)
    leader = {round(t, 6): m.pose.pose.position for t, m in series['/leader/odom']}
    follower = {round(t, 6): m.pose.pose.position for t, m in series['/follower/odom']}
    stamps = sorted(set(leader) & set(follower))
    d = np.array([[leader[t].x - follower[t].x, leader[t].y - follower[t].y,
                   leader[t].z - follower[t].z] for t in stamps])
    t = np.array(stamps)
    slant_error_ft = (np.linalg.norm(d, axis=1) - 100.0 * FT) / FT
    settled = t > 30.0
    assert np.max(np.abs(slant_error_ft[settled])) <= 10.0
    # The leader climbed and descended 100 ft; the follower (ENU z up) went with it.
    assert (np.ptp(d[:, 2] + np.array([follower[s].z for s in stamps]))) / FT == \
        pytest.approx(100.0, abs=0.01)
    follower_up = np.array([follower[s].z for s in stamps])[settled]
    assert np.ptp(follower_up) / FT == pytest.approx(100.0, abs=5.0)
    assert np.max(np.abs(d[settled, 2])) / FT <= 10.0      # level with the leader throughout
    # The summary, from the same bag, agrees and names the climbing phases.
    three_d = summary['range_error_3d']
    assert three_d['slant_cmd_ft'] == pytest.approx(100.0)
    assert three_d['settled_max_abs_ft'] <= 10.0
    names = [p['phase'] for p in three_d['phases']]
    assert 'straight (climb)' in names and 'straight (descend)' in names
    assert 'max |S - S_com| (3-D)' in done.stdout


def test_the_command_carries_the_vertical_channel_and_the_height_profile_is_drawn(run):
    out, _, _ = run
    commands = _read(out)['/follower/secondary/guidance/command']
    climb = np.array([(t, m.points[0].velocities[0].linear.z) for t, m in commands
                      if m.points])                       # ENU: up positive
    on_climb = climb[(climb[:, 0] > 55.0) & (climb[:, 0] < 69.0), 1]
    on_descent = climb[(climb[:, 0] > 84.0) & (climb[:, 0] < 98.0), 1]
    assert np.median(on_climb) / FT == pytest.approx(5.0, abs=1.0)
    assert np.median(on_descent) / FT == pytest.approx(-5.0, abs=1.0)
    assert os.path.isfile(out / 'figures' / 'height_profile.png')
