"""Frames, quaternions and the ROS conversion boundary against hand-worked cases."""

import math

import numpy as np
import pytest

from aff_common import frames, los
from aff_common.ros.conversions import (command_from_trajectory, odometry_from_state,
                                        state_from_odometry, TrajectoryCommand)
from aff_common.state import VehicleState


def test_enu_ned_swap_is_its_own_inverse():
    v = np.array([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(frames.enu_to_ned(v), [2.0, 1.0, -3.0])
    np.testing.assert_array_equal(frames.ned_to_enu(frames.enu_to_ned(v)), v)


@pytest.mark.parametrize('roll,pitch,yaw', [(0.0, 0.0, 0.0), (0.1, -0.2, 2.5),
                                            (-0.4, 0.3, -1.0)])
def test_euler_quaternion_round_trip(roll, pitch, yaw):
    q = frames.quat_from_euler(roll, pitch, yaw)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    np.testing.assert_allclose(frames.quat_to_euler(q), (roll, pitch, yaw), atol=1e-12)


def test_heading_north_in_ned_is_yaw_90_degrees_in_enu():
    """REP 103: ENU yaw is from East, counter-clockwise; NED heading from North, clockwise."""
    q_enu = frames.quat_ned_frd_to_enu_flu(frames.quat_from_euler(0.0, 0.0, 0.0))
    assert frames.quat_to_euler(q_enu)[2] == pytest.approx(math.pi / 2)
    q_enu = frames.quat_ned_frd_to_enu_flu(frames.quat_from_euler(0.0, 0.0, math.pi / 2))
    assert frames.quat_to_euler(q_enu)[2] == pytest.approx(0.0, abs=1e-12)  # East
    # Same x axis: a right bank is a positive roll in both; nose-up pitch flips sign (y axis).
    q_enu = frames.quat_ned_frd_to_enu_flu(frames.quat_from_euler(0.2, 0.1, 0.0))
    roll, pitch, _ = frames.quat_to_euler(q_enu)
    assert (roll, pitch) == (pytest.approx(0.2), pytest.approx(-0.1))


def test_odometry_round_trip_and_body_twist():
    """Position/attitude in map ENU, twist in the FLU child frame, back to NED exactly."""
    q = frames.quat_from_euler(0.05, -0.1, math.radians(30.0))
    state = VehicleState([10.0, -5.0, -20.0], [3.0, 1.0, -0.5], q, [0.1, -0.2, 0.3])
    msg = odometry_from_state(1_500_000_000, 'follower/base_link', state)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 500_000_000)
    assert (msg.pose.pose.position.x, msg.pose.pose.position.y,
            msg.pose.pose.position.z) == (-5.0, 10.0, 20.0)
    v_flu = np.array([msg.twist.twist.linear.x, msg.twist.twist.linear.y,
                      msg.twist.twist.linear.z])
    v_frd = frames.quat_to_dcm(q).T @ state.velocity_ned
    np.testing.assert_allclose(v_flu, [v_frd[0], -v_frd[1], -v_frd[2]], atol=1e-12)
    back = state_from_odometry(msg)
    np.testing.assert_allclose(back.position_ned, state.position_ned, atol=1e-12)
    np.testing.assert_allclose(back.velocity_ned, state.velocity_ned, atol=1e-12)
    np.testing.assert_allclose(back.quaternion, q, atol=1e-12)
    np.testing.assert_allclose(back.rates_frd, state.rates_frd, atol=1e-12)


def test_non_finite_messages_are_rejected_not_converted():
    state = VehicleState([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0] * 3)
    msg = odometry_from_state(0, 'x', state)
    msg.twist.twist.linear.y = math.inf
    assert state_from_odometry(msg) is None
    command = TrajectoryCommand([1.0, 2.0, -3.0], [0.5, 0.0, 0.0], [0.0] * 3, 0.7)
    from aff_common.ros.conversions import trajectory_from_command
    traj = trajectory_from_command(0, command)
    back = command_from_trajectory(traj)
    np.testing.assert_allclose(back.position_ned, command.position_ned, atol=1e-12)
    assert back.heading == pytest.approx(0.7)
    traj.points[0].transforms[0].translation.x = math.nan
    assert command_from_trajectory(traj) is None


def test_los_geometry_equations_agree():
    """Eqs. 1, 3 and 5 of the paper give the same range rate for the same geometry."""
    p_l, p_f = np.array([100.0, 50.0]), np.array([0.0, 0.0])
    psi_l, psi_f, v_l, v_f = 0.3, 1.0, 9.0, 12.0
    vel_l = v_l * np.array([math.cos(psi_l), math.sin(psi_l)])
    vel_f = v_f * np.array([math.cos(psi_f), math.sin(psi_f)])
    r, lam = los.range_and_los_angle(p_l, p_f)
    assert r == pytest.approx(math.hypot(100.0, 50.0))
    assert lam == pytest.approx(math.atan2(50.0, 100.0))
    assert los.range_rate_cartesian(p_l, p_f, vel_l, vel_f) == pytest.approx(
        los.range_rate_polar(v_l, psi_l, v_f, psi_f, lam))


def test_rotation_vector_maps_and_skew():
    from aff_common.frames import quat_from_rotvec, rotvec_from_quat, skew
    phi = np.array([0.3, -0.2, 1.1])
    q = quat_from_rotvec(phi)
    angle = np.linalg.norm(phi)
    np.testing.assert_allclose(q, np.concatenate([[np.cos(angle / 2)],
                                                  np.sin(angle / 2) * phi / angle]))
    np.testing.assert_allclose(rotvec_from_quat(q), phi, atol=1e-15)
    np.testing.assert_allclose(rotvec_from_quat(quat_from_rotvec([1e-10, 0.0, 0.0])),
                               [1e-10, 0.0, 0.0], rtol=1e-12)
    # A rotation about z by 90 deg takes x to y; skew(a) @ b is the cross product.
    np.testing.assert_allclose(frames.quat_to_dcm(quat_from_rotvec([0, 0, np.pi / 2]))
                               @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(skew(phi) @ [1.0, 2.0, 3.0], np.cross(phi, [1.0, 2.0, 3.0]))
