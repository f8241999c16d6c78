"""
aff_recording.plot and ``aff-sitl plot``: the plotted numbers, read back from the drawn figures.

A synthetic bag with closed-form geometry (the leader on a circle around a follower that
holds a known attitude) is plotted; every line is compared with the closed form in feet
and in SI. Bad inputs exit 2 and write nothing.
"""

import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from aff_common.frames import quat_from_euler
from aff_common.ros.conversions import ns_to_stamp, odometry_from_state
from aff_common.state import VehicleState
from aff_common.units import FT
from aff_recording import bag, baginput, plot

N = 101                  # guidance ticks, 0.02 s apart
DT_NS = 20_000_000
RADIUS = 30.48           # [m] = 100 ft: the leader circles the follower at this range
OMEGA = 0.1              # [rad/s] the leader's angular rate about the follower
LEADER_SPEED = RADIUS * OMEGA
ROLL, PITCH, HEADING = math.radians(7.0), math.radians(-4.0), math.radians(30.0)
FOLLOWER_NED = np.array([10.0, -5.0, -20.0])


def _leader_state(t):
    angle = OMEGA * t  # LOS angle from the follower [rad, from North, clockwise]
    p = FOLLOWER_NED + RADIUS * np.array([math.cos(angle), math.sin(angle), 0.0])
    v = LEADER_SPEED * np.array([-math.sin(angle), math.cos(angle), 0.0])  # heading angle+90
    return VehicleState(p, v, quat_from_euler(0.0, 0.0, angle + math.pi / 2), (0.0, 0.0, 0.0))


def write_synthetic_bag(path, mode='adaptive', v_ad_gain=1.0):
    """Write the closed-form bag; return the tick times [s]."""
    follower = VehicleState(FOLLOWER_NED, np.zeros(3), quat_from_euler(ROLL, PITCH, HEADING),
                            (0.0, 0.0, 0.0))
    metadata = {'config': {'guidance': json.dumps({'mode': mode})}}
    with bag.BagWriter(path, metadata=metadata, chunk_size=4096) as writer:
        writer.add_topic('/leader/odom', 'nav_msgs/msg/Odometry')
        writer.add_topic('/follower/odom', 'nav_msgs/msg/Odometry')
        writer.add_topic('/follower/secondary/guidance/state', 'sensor_msgs/msg/JointState')
        for k in range(N):
            ns = k * DT_NS
            t = ns * 1e-9
            writer.write('/leader/odom', serialize_message(
                odometry_from_state(ns, 'leader/base_link', _leader_state(t))), ns)
            writer.write('/follower/odom', serialize_message(
                odometry_from_state(ns, 'follower/base_link', follower)), ns)
            state = JointState(name=['R_c', 'R_com', 'V_ad'],
                               position=[RADIUS + 0.1 * t, 30.48, v_ad_gain * t])
            state.header.stamp = ns_to_stamp(ns)
            writer.write('/follower/secondary/guidance/state', serialize_message(state), ns)
    return np.arange(N) * DT_NS * 1e-9


@pytest.fixture(scope='module')
def synthetic(tmp_path_factory):
    path = tmp_path_factory.mktemp('plot') / 'adaptive'
    t = write_synthetic_bag(path)
    return path, t


def test_plotted_series_in_feet_equal_the_closed_form(synthetic, tmp_path):
    path, t = synthetic
    drawn = plot.make_figures([path], tmp_path / 'fig')
    panels = drawn['figures']['fig10_panels_adaptive']
    x, r = panels['range [ft]']['R']
    np.testing.assert_allclose(x, t, atol=1e-12)
    np.testing.assert_allclose(r, RADIUS / FT, rtol=1e-9)  # 100 ft, the circle
    np.testing.assert_allclose(panels['range [ft]']['R_c (filtered command)'][1],
                               (RADIUS + 0.1 * t) / FT, rtol=1e-12)
    np.testing.assert_allclose(panels['range [ft]']['R_com (commanded)'][1], 100.0,
                               rtol=1e-12)
    np.testing.assert_allclose(panels['LOS, heading [deg]']['\u03bb LOS angle'][1],
                               np.degrees(OMEGA * t), atol=1e-7)
    np.testing.assert_allclose(panels['LOS, heading [deg]']['\u03c8_F heading'][1], 30.0,
                               atol=1e-9)
    np.testing.assert_allclose(panels['bank [deg]']['\u03c6 bank'][1], 7.0, atol=1e-9)
    np.testing.assert_allclose(panels['pitch [deg]']['\u03b8 pitch'][1], -4.0, atol=1e-9)
    np.testing.assert_allclose(panels['yaw [deg]']['\u03c8 yaw'][1], 30.0, atol=1e-9)
    # Fig. 8: North against East, in feet.
    trajectory = drawn['figures']['fig08_trajectory']['North [ft]']
    east, north = trajectory['leader']
    np.testing.assert_allclose(north, (FOLLOWER_NED[0] + RADIUS * np.cos(OMEGA * t)) / FT,
                               rtol=1e-9)
    np.testing.assert_allclose(east, (FOLLOWER_NED[1] + RADIUS * np.sin(OMEGA * t)) / FT,
                               rtol=1e-9)
    fx, fy = trajectory['follower (adaptive)']
    np.testing.assert_allclose((fx, fy), ([FOLLOWER_NED[1] / FT] * N, [FOLLOWER_NED[0] / FT] * N))
    # Fig. 11: the leader moves across the LOS (circle), so its LOS velocity is 0.
    nn = drawn['figures']['fig11_nn_output']['velocity [ft/s]']
    np.testing.assert_allclose(nn['V_ad NN output (adaptive)'][1], t / FT, rtol=1e-12)
    los_v = nn['V_L cos(\u03c8_L - \u03bb) leader velocity along the LOS'][1]
    np.testing.assert_allclose(los_v, 0.0, atol=1e-9)
    names = sorted(os.listdir(tmp_path / 'fig'))
    assert names == sorted(f'{n}.{e}' for n in ('fig08_trajectory', 'fig10_panels_adaptive',
                                                'fig11_nn_output') for e in ('png', 'svg'))
    with open(tmp_path / 'fig' / 'fig10_panels_adaptive.png', 'rb') as f:
        assert f.read(8) == b'\x89PNG\r\n\x1a\n'


def test_si_units_plot_metres(synthetic, tmp_path):
    path, t = synthetic
    drawn = plot.make_figures([path], tmp_path, units='si', formats=('png',))
    panels = drawn['figures']['fig10_panels_adaptive']
    np.testing.assert_allclose(panels['range [m]']['R'][1], RADIUS, rtol=1e-9)
    nn = drawn['figures']['fig11_nn_output']['velocity [m/s]']
    np.testing.assert_allclose(nn['V_ad NN output (adaptive)'][1], t, rtol=1e-12)
    assert 'North [m]' in drawn['figures']['fig08_trajectory']


def test_several_bags_overlay_with_a_legend(synthetic, tmp_path):
    path, t = synthetic
    other = tmp_path / 'proportional'
    write_synthetic_bag(other, mode='proportional', v_ad_gain=0.0)
    drawn = plot.make_figures([path, other], tmp_path / 'fig', formats=('png',))
    compare = drawn['figures']['compare_panels']
    assert set(compare['range error [ft]']) == {'R - R_com (adaptive)',
                                                'R - R_com (proportional)'}
    np.testing.assert_allclose(compare['range error [ft]']['R - R_com (adaptive)'][1],
                               (RADIUS - 30.48) / FT, atol=1e-9)
    assert 'fig09_panels_proportional' in drawn['figures']
    assert 'fig10_panels_adaptive' in drawn['figures']
    nn = drawn['figures']['fig11_nn_output']['velocity [ft/s]']
    np.testing.assert_allclose(nn['V_ad NN output (proportional)'][1], 0.0)
    # The same leader in both bags is drawn once.
    assert [k for k in drawn['figures']['fig08_trajectory']['North [ft]']
            if k.startswith('leader')] == ['leader']


def _cli(*args):
    return subprocess.run([sys.executable, '-m', 'aff_bringup.cli', *map(str, args)],
                          capture_output=True, text=True, timeout=300,
                          stdin=subprocess.DEVNULL)


def test_cli_plot_writes_the_figures_and_names_them(synthetic, tmp_path):
    path, _ = synthetic
    result = _cli('plot', path, '--out', tmp_path / 'fig')
    assert result.returncode == 0, result.stderr
    assert 'fig10_panels_adaptive.png' in result.stdout
    assert (tmp_path / 'fig' / 'fig08_trajectory.svg').is_file()


@pytest.mark.parametrize('case', ['missing', 'not_mcap', 'no_topics', 'empty_dir'])
def test_cli_plot_bad_input_exits_2_and_writes_nothing(case, tmp_path):
    if case == 'missing':
        path = tmp_path / 'nope'
    elif case == 'not_mcap':
        path = tmp_path / 'notes.mcap'
        path.write_text('this is not an MCAP file\n' * 10)
    elif case == 'empty_dir':
        path = tmp_path / 'empty'
        path.mkdir()
    else:
        path = tmp_path / 'clock_only'
        with bag.BagWriter(path) as writer:
            writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    result = _cli('plot', path, '--out', tmp_path / 'fig')
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith('aff-sitl: error: ')
    assert len(result.stderr.strip().splitlines()) == 1
    expected = {'missing': 'no such file', 'not_mcap': 'not an MCAP file',
                'empty_dir': 'not a bag directory',
                'no_topics': 'no messages on /leader/odom, /follower/odom, '
                             '/follower/secondary/guidance/state'}[case]
    assert expected in result.stderr
    assert not (tmp_path / 'fig').exists()


def test_truncated_bag_is_recovered_and_said(synthetic, tmp_path):
    path, _ = synthetic
    src = bag.open_bag(path).mcap_path
    cut = tmp_path / 'cut.mcap'
    data = src.read_bytes()
    cut.write_bytes(data[:len(data) * 2 // 3])
    opened = bag.open_bag(cut)
    assert not opened.complete
    recovered = sum(opened.message_counts().values())
    assert 0 < recovered < 3 * N
    result = _cli('plot', cut, '--out', tmp_path / 'fig', '--units', 'si')
    assert result.returncode == 0, result.stderr
    assert f'recovered {recovered} messages' in result.stderr
    # Nothing readable at all: exit 2.
    cut.write_bytes(data[:40])
    with pytest.raises(baginput.BadInput, match='no readable message'):
        baginput.open_input(cut)


def test_units_must_be_known(synthetic, tmp_path):
    with pytest.raises(ValueError, match='choose one of: ft, si'):
        plot.make_figures([synthetic[0]], tmp_path / 'fig', units='furlong')
    assert not (tmp_path / 'fig').exists()


def test_a_bags_series_is_read_once_kept_read_only_and_read_again_when_it_changes(tmp_path):
    from aff_recording import summary
    path = tmp_path / 'run'
    write_synthetic_bag(path)
    first = summary.load_series(path)
    again = summary.load_series(bag.open_bag(path))
    assert again is not first and again.keys() == first.keys()
    assert all(again[k] is first[k] for k in first)  # the same arrays: not read twice
    with pytest.raises(ValueError):
        first['R'][0] = 0.0  # shared, so read-only
    first['R'] = np.zeros(3)  # a caller's own dict: rebinding a key changes nobody else's
    assert summary.load_series(path)['R'].shape == (N,)
    np.testing.assert_allclose(again['sig_V_ad'], np.arange(N) * DT_NS * 1e-9)
    shutil.rmtree(path)
    write_synthetic_bag(path, 'proportional', v_ad_gain=2.0)  # a new bag in the same place
    np.testing.assert_allclose(summary.load_series(path)['sig_V_ad'],
                               2.0 * np.arange(N) * DT_NS * 1e-9)
