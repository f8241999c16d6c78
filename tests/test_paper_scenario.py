"""
The paper's scenario on the point-mass follower, as a ROS 2 node graph, lockstep.

One ``aff-sitl demo`` run (the three guidance modes, 200 s each) is made per session;
every assertion reads the recorded bags or the summaries computed from them. Acceptance
numbers: docs/paper-notes.md §6.3 (Figs. 9-11) and the node-graph issue.
"""

import json
import os

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

from aff_bringup.graph import recorded_topics
from aff_bringup.loop import fly_formation
from aff_common.ros.conversions import state_from_odometry
from aff_guidance.params import GuidanceParams
from aff_recording.bag import read_messages

from conftest import demo_results, DEMO_MODES as MODES, flight, processes_of

# The module fixture runs three 200 s scenarios.
pytestmark = [pytest.mark.graph, pytest.mark.timeout(3600)]


# No figures: the helicopter's demo (tests/test_helicopter_scenario.py) draws the demo's.
DEMO = flight('demo', lambda tmp: ['demo', '--plant', 'point_mass', '--processes', 'one',
                                    '--no-plot', '--out', tmp], timeout=3000)


@pytest.fixture(scope='module')
def demo():
    """
    Run ``aff-sitl demo`` once on the point mass; return (out, process, summaries).

    Composed (``--processes one``), as the helicopter's: the lockstep bags are those of the
    per-node graph (tests/test_composed.py), at half the CPU.
    """
    return demo_results(*DEMO())


def test_proportional_guidance_keeps_the_paper_offset(demo):
    """Fig. 9: without the NN the range settles V_L/alpha = 120 ft behind the command."""
    offset = demo[2]['proportional']['legs_mean_range_offset_ft']
    assert 100.0 <= offset <= 140.0, offset


def test_adaptive_guidance_tracks_the_commanded_range(demo):
    """Fig. 10: with the NN, R follows R_com within 20 ft (RMS 6 ft) after 30 s."""
    s = demo[2]['adaptive']
    assert s['settled_range_error']['ft']['max_abs'] <= 20.0, s['settled_range_error']
    assert s['settled_range_error']['ft']['rms'] <= 6.0, s['settled_range_error']
    assert s['final_window_max_abs_range_error_ft'] <= 5.0


def test_nn_output_follows_the_leader_los_velocity(demo):
    """Fig. 11: V_ad matches V_L cos(psi_L - lambda_A) to 3 ft/s RMS over 40-140 s."""
    assert demo[2]['adaptive']['nn_vs_leader_los_velocity_rms_ftps'] <= 3.0
    # Without the NN its output is zero, so the same metric is the leader speed itself.
    assert demo[2]['proportional']['nn_vs_leader_los_velocity_rms_ftps'] > 15.0


def test_acceleration_guidance_is_bounded_and_reported_beside_adaptive(demo):
    """Fig. 12: the Ref. [10] baseline runs, stays bounded, and its turn errors are listed."""
    accel, adaptive = demo[2]['acceleration'], demo[2]['adaptive']
    assert accel['settled_range_error']['ft']['max_abs'] < 60.0
    assert len(accel['turn_peak_errors']) == len(adaptive['turn_peak_errors']) == 3
    table = demo[1].stdout
    assert 'turn 3 peak |R-R_com|' in table and 'acceleration' in table


def test_every_process_exited_cleanly_and_none_is_left(demo):
    """Post-shutdown: every node and the recorder exited 0 and no process survives."""
    for mode in MODES:
        codes = demo[2][mode]['exit_codes']
        assert set(codes) == {'recorder', 'plant', 'leader', 'los_sensor', 'navigation',
                              'guidance', 'autopilot', 'downlink', 'uplink'}
        assert all(code == 0 for code in codes.values()), codes
        assert processes_of(os.path.join(demo[0], mode)) == []


def test_bags_are_read_by_independent_readers(demo):
    """Both rosbags (with metadata.yaml) and mcap_ros2 decode every recorded topic."""
    bag_dir = os.path.join(demo[0], 'adaptive')
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag_dir) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert set(recorded_topics('point_mass')) == set(counts)
        assert counts['/clock'] == 20001
        assert counts['/follower/secondary/guidance/command'] == 10001
        first = {}
        for conn, _, raw in reader.messages():
            first.setdefault(conn.topic, typestore.deserialize_cdr(raw, conn.msgtype))
    assert first['/follower/odom'].child_frame_id == 'follower/base_link'
    assert first['/leader/odom'].header.frame_id == 'map'
    with open(next(os.path.join(bag_dir, f) for f in os.listdir(bag_dir)
                   if f.endswith('.mcap')), 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = {}
        for _, channel, _, msg in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, msg)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert set(recorded_topics('point_mass')) == set(decoded)
    assert decoded['/follower/secondary/guidance/command'].joint_names == ['follower']
    assert json.loads(metadata['config']['guidance'])['mode'] == 'adaptive'
    assert metadata['aff_sitl']['seed'] == '0'


@pytest.mark.parametrize('mode', ['adaptive', 'acceleration'])
def test_the_in_process_loop_flies_what_the_graph_recorded(demo, mode):
    """
    aff_bringup.loop flies the graph's own ticks on its schedule: the same follower truth.

    Bit for bit, the whole 200 s: the in-process engine runs every node's tick on the bytes
    the graph's nodes exchange (tests/test_engines.py), from t = 0 to 200 s inclusive.
    """
    recorded = np.array([
        state_from_odometry(msg).position_ned for _, _, msg in
        read_messages(os.path.join(demo[0], mode), ['/follower/odom'])])
    flown = fly_formation('point_mass', 200.0, guidance=GuidanceParams(mode=mode))
    assert len(recorded) == len(flown.t) == 20001
    assert np.array_equal(recorded, flown.follower_position)
