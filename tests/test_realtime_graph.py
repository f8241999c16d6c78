"""
The graph in realtime mode, tested as launch_testing would: ready, topics, shutdown.

Realtime: the plant paces /clock against the wall clock; every other node runs on
sim-time timers with whatever inputs it has, as on real flight computers.
"""

import json
import math
import os

from nav_msgs.msg import Odometry
import pytest
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import MultiDOFJointTrajectory

from aff_common.ros.conversions import stamp_to_ns
from aff_recording.bag import message_counts, read_messages

from conftest import processes_of, WaitForTopics


@pytest.mark.graph
def test_realtime_graph_publishes_paced_topics_and_shuts_down_cleanly(launch_run):
    run = launch_run('--mode', 'realtime', '--realtime-factor', 2.0, '--duration', 8)
    run.wait_until_started()  # ReadyToTest
    topics = [('/clock', Clock), ('/follower/odom', Odometry),
              ('/follower/secondary/guidance/command', MultiDOFJointTrajectory)]
    with WaitForTopics(run.domain_id, topics) as waiter:
        assert waiter.wait(30.0), {t: len(m) for t, m in waiter.received.items()}
        odom = waiter.received['/follower/odom'][0]
        assert (odom.header.frame_id, odom.child_frame_id) == ('map', 'follower/base_link')
        command = waiter.received['/follower/secondary/guidance/command'][-1]
        assert command.joint_names == ['follower']
        assert all(math.isfinite(v) for v in (command.points[0].transforms[0].translation.x,
                                              command.points[0].velocities[0].linear.y))
    code, _, err = run.finish(timeout=120)
    # Post-shutdown: exit codes and no process left behind.
    assert code == 0, err
    with open(os.path.join(run.out_dir, 'summary.json'), encoding='utf-8') as f:
        summary = json.load(f)
    assert all(c == 0 for c in summary['exit_codes'].values()), summary['exit_codes']
    assert processes_of(run.out_dir) == []
    # Paced by the wall clock: 8 s of sim time at 2x cannot take less than 4 s.
    assert summary['wall_time_s'] >= 0.95 * 8 / 2.0
    assert message_counts(run.out_dir)['/clock'] == 801  # every step once, t = 0 .. 8 s
    # Guidance ticks on sim-time timers: stamps on its 50 Hz grid, increasing, spanning
    # the run (a loaded machine may skip ticks, as a real computer would).
    stamps = [stamp_to_ns(m.header.stamp) for _, _, m in
              read_messages(run.out_dir, ['/follower/secondary/guidance/command'])]
    assert all(t % 20_000_000 == 0 for t in stamps)
    assert stamps == sorted(set(stamps))
    assert stamps[-1] - stamps[0] > 6_000_000_000
