"""
The follower's navigation filter: a 15-state error-state extended Kalman filter (ROS-free).

Nominal state: position ``p`` [m; NED], velocity ``v`` [m/s; NED], attitude ``q``
[w, x, y, z; body FRD -> NED], accelerometer bias ``b_a`` [m/s^2; FRD] and gyro bias ``b_g``
[rad/s; FRD]. Error state (15): ``dx = (dp, dv, dtheta, db_a, db_g)``, true minus estimate,
with the attitude error a small rotation in the body frame, ``q_true = q (x) exp(dtheta)``.

- Propagation at every IMU tick (the plant's exchange rate), with the IMU sample's mean
  specific force and rate over the tick (:mod:`aff_sensors.nav_sensors`):
  ``w = w_m - b_g``, ``f = f_m - b_a``, ``q+ = q (x) exp(w dt)``,
  ``v+ = v + (C(q (x) exp(w dt / 2)) f + g) dt``, ``p+ = p + (v + v+) dt / 2``.
- Updates: GPS position and velocity (6), the magnetometer's field vector in the body frame
  (3; heading, with the known field of the site), the altimeter's slant range (1).
- A GPS fix that arrives ``d`` ticks after it was measured is fused at its measurement time:
  the filter keeps the last ticks' states and inputs, goes back ``d`` ticks, fuses the fix
  and replays the IMU and the other updates to now (the same result as fusing on time).

The equations, the tuning and what the tests show are in docs/navigation.md. Units SI.
:class:`EkfTick` is the EKF node's tick.
"""

import collections
import dataclasses
import math

import numpy as np

from aff_common.config import dataclass_from_config
from aff_common.frames import (quat_from_rotvec, quat_multiply, quat_normalize, quat_to_dcm,
                               rotvec_from_quat, skew)
from aff_common.lockstep import NS_PER_S
from aff_common.state import VehicleState
from aff_common.tick import Held

from .nav_sensors import GpsFix, GRAVITY_NED, ImuSample

N_STATES = 15
P, V, TH, BA, BG = (slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15))
_POSE = np.r_[P, TH]  # position and attitude error (built once: np.r_ is slow)
"""Slices of the error state: position, velocity, attitude, accel bias, gyro bias."""

_FLOORS = {  # the least noise the filter assumes, so that an ideal sensor set stays regular
    'accel_noise_density': 1e-4, 'gyro_noise_density': 1e-5,
    'accel_bias_walk': 1e-6, 'gyro_bias_walk': 1e-8,
    'gps_position_std_h': 0.01, 'gps_position_std_v': 0.01, 'gps_velocity_std': 0.005,
    'mag_noise_std': 1e-9, 'altimeter_noise_std': 0.005,
}


@dataclasses.dataclass(frozen=True)
class EkfParams:
    """
    Tuning of the filter beyond the sensor figures it is built from.

    Attributes
    ----------
    initial_position_std : float
        Initial position uncertainty per axis [m], > 0.
    initial_velocity_std : float
        Initial velocity uncertainty per axis [m/s], > 0.
    initial_attitude_std : float
        Initial attitude uncertainty per axis [rad], > 0.
    initial_accel_bias_std, initial_gyro_bias_std : float
        Initial bias uncertainty per axis [m/s^2], [rad/s]; 0: the sensors' turn-on figure.
    process_noise_scale : float
        Multiplies the IMU's noise and bias-walk densities in the process noise, > 0.
    history_ticks : int
        How many IMU ticks back a late GPS fix can be fused, >= 0.

    """

    initial_position_std: float = 0.5
    initial_velocity_std: float = 0.05
    initial_attitude_std: float = 0.01
    initial_accel_bias_std: float = 0.0
    initial_gyro_bias_std: float = 0.0
    process_noise_scale: float = 1.0
    history_ticks: int = 20

    @classmethod
    def from_config(cls, mapping, section='ekf'):
        """Build from a mapping, raising ConfigError on unknown keys, bad types or ranges."""
        positive, nonneg = (0.0, None, True), (0.0, None, False)
        return dataclass_from_config(cls, section, mapping, ranges={
            'initial_position_std': positive, 'initial_velocity_std': positive,
            'initial_attitude_std': positive, 'initial_accel_bias_std': nonneg,
            'initial_gyro_bias_std': nonneg, 'process_noise_scale': positive,
            'history_ticks': (0, 1000, False)})


def _floor(sensors, name):
    return max(getattr(sensors, name), _FLOORS[name])


class NavFilter:
    """
    The error-state EKF.

    Parameters
    ----------
    sensors : aff_sensors.nav_sensors.SensorParams
        The sensors' error figures (the filter's measurement and process noise).
    params : EkfParams
    dt : float
        IMU tick [s].
    position_ned, velocity_ned : array_like, shape (3,)
        Initial estimate [m; NED], [m/s; NED].
    quaternion : array_like, shape (4,)
        Initial attitude [w, x, y, z; FRD -> NED].

    """

    def __init__(self, sensors, params, dt, position_ned, velocity_ned, quaternion):
        self.sensors, self.params, self.dt = sensors, params, float(dt)
        s = params.process_noise_scale
        na, ng = s * _floor(sensors, 'accel_noise_density'), s * _floor(
            sensors, 'gyro_noise_density')
        wa, wg = s * _floor(sensors, 'accel_bias_walk'), s * _floor(sensors, 'gyro_bias_walk')
        dt = self.dt
        q = np.zeros((N_STATES, N_STATES))
        eye = np.eye(3)
        q[P, P] = na * na * dt ** 3 / 4.0 * eye
        q[P, V] = q[V, P] = na * na * dt * dt / 2.0 * eye
        q[V, V] = na * na * dt * eye
        q[TH, TH] = ng * ng * dt * eye
        q[BA, BA] = wa * wa * dt * eye
        q[BG, BG] = wg * wg * dt * eye
        self._q = q
        self.gyro_noise_var = ng * ng / dt  # of one rate sample [(rad/s)^2]
        sh, sv = _floor(sensors, 'gps_position_std_h'), _floor(sensors, 'gps_position_std_v')
        self._r_gps = np.diag([sh * sh, sh * sh, sv * sv] + [
            _floor(sensors, 'gps_velocity_std') ** 2] * 3)
        self._r_mag = _floor(sensors, 'mag_noise_std') ** 2 * eye
        self._r_alt = _floor(sensors, 'altimeter_noise_std') ** 2
        self._field = np.array(sensors.mag_field_ned)
        ba0 = params.initial_accel_bias_std or max(sensors.accel_bias_std, 1e-3)
        bg0 = params.initial_gyro_bias_std or max(sensors.gyro_bias_std, 1e-5)
        self.covariance = np.diag(np.repeat(
            [params.initial_position_std, params.initial_velocity_std,
             params.initial_attitude_std, ba0, bg0], 3) ** 2)
        self.position_ned = np.array(position_ned, dtype=float)
        self.velocity_ned = np.array(velocity_ned, dtype=float)
        self.quaternion = quat_normalize(quaternion)
        self.accel_bias = np.zeros(3)
        self.gyro_bias = np.zeros(3)
        self.rates_frd = np.zeros(3)
        self.t = None
        self._history = collections.deque(maxlen=params.history_ticks + 1)
        self._replaying = False
        self.innovations = []  # (kind, normalised innovation squared, dof), for the tests
        self.record_innovations = False
        self.late_fixes_dropped = 0

    # --- the nominal state ---------------------------------------------------------------

    def _snapshot(self):
        return (self.t, self.position_ned, self.velocity_ned, self.quaternion,
                self.accel_bias, self.gyro_bias, self.rates_frd, self.covariance)

    def _restore(self, snap):
        (self.t, self.position_ned, self.velocity_ned, self.quaternion, self.accel_bias,
         self.gyro_bias, self.rates_frd, self.covariance) = snap

    def apply_error(self, error):
        """
        Move the estimate by ``error``, e.g. to start from an alignment error.

        ``error`` has 9 components: position [m; NED], velocity [m/s; NED], attitude
        [rad; a rotation in the body frame].
        """
        error = np.asarray(error, dtype=float)
        self.position_ned = self.position_ned + error[P]
        self.velocity_ned = self.velocity_ned + error[V]
        self.quaternion = quat_normalize(quat_multiply(self.quaternion,
                                                       quat_from_rotvec(error[TH])))

    def draw_alignment_error(self, rng):
        """Apply a position, velocity and attitude error drawn from the covariance; return it."""
        error = rng.standard_normal(9) * np.sqrt(np.diag(self.covariance)[:9])
        self.apply_error(error)
        return error

    def error_state(self, position_ned, velocity_ned, quaternion, accel_bias, gyro_bias):
        """Return the 15 error-state components of a true state (true minus estimate)."""
        q_est = self.quaternion
        dq = quat_multiply(np.array([q_est[0], -q_est[1], -q_est[2], -q_est[3]]), quaternion)
        return np.concatenate([
            np.asarray(position_ned) - self.position_ned,
            np.asarray(velocity_ned) - self.velocity_ned, rotvec_from_quat(dq),
            np.asarray(accel_bias) - self.accel_bias, np.asarray(gyro_bias) - self.gyro_bias])

    # --- one tick -------------------------------------------------------------------------

    def step(self, imu, gps=None, mag_frd=None, altimeter_range=None):
        """
        Advance to the end of the IMU sample's tick and fuse what arrived in it.

        Parameters
        ----------
        imu : aff_sensors.nav_sensors.ImuSample
            The sample of the tick ending at ``imu.t`` [s], normally one ``dt`` after the
            last (a longer step, as a late realtime tick, integrates over its length).
        gps : aff_sensors.nav_sensors.GpsFix, optional
            A fix that arrived this tick, measured at ``gps.t`` <= ``imu.t``.
        mag_frd : array_like, shape (3,), optional
            Magnetometer reading [T; FRD].
        altimeter_range : float, optional
            Slant range [m]; ignored if not finite (no return).

        """
        if self.t is None:  # the first sample: the filter starts at its time
            self.t = imu.t
            self.rates_frd = np.asarray(imu.rate_frd) - self.gyro_bias
        else:
            self._propagate(imu)
        self._local_updates(mag_frd, altimeter_range)
        self._history.append((imu, mag_frd, altimeter_range, self._snapshot()))
        if gps is not None:
            self._fuse_gps(gps)

    def _local_updates(self, mag_frd, altimeter_range):
        if mag_frd is not None:
            self._update_mag(np.asarray(mag_frd, dtype=float))
        if altimeter_range is not None and math.isfinite(altimeter_range):
            self._update_altimeter(float(altimeter_range))

    def _fuse_gps(self, gps):
        delay = round((self.t - gps.t) / self.dt)
        if delay < 0 or delay >= len(self._history):
            self.late_fixes_dropped += 1
            return
        if delay == 0:
            self._update_gps(gps)
            entry = self._history[-1]
            self._history[-1] = entry[:3] + (self._snapshot(),)
            return
        start = len(self._history) - 1 - delay
        self._restore(self._history[start][3])
        self._update_gps(gps)
        self._history[start] = self._history[start][:3] + (self._snapshot(),)
        self._replaying = True
        for i in range(start + 1, len(self._history)):
            imu, mag, alt, _ = self._history[i]
            self._propagate(imu)
            self._local_updates(mag, alt)
            self._history[i] = (imu, mag, alt, self._snapshot())
        self._replaying = False

    def _propagate(self, imu):
        dt = imu.t - self.t
        if not dt > 0.0:
            raise ValueError(f'IMU sample at t = {imu.t} s does not follow {self.t} s')
        if abs(dt - self.dt) <= 1e-6 * self.dt:
            dt, q_scale = self.dt, 1.0  # lockstep: always the nominal tick
        else:
            q_scale = dt / self.dt  # realtime: a late tick integrates over its true length
        w = np.asarray(imu.rate_frd) - self.gyro_bias
        f = np.asarray(imu.specific_force_frd) - self.accel_bias
        q = self.quaternion
        c_mid = quat_to_dcm(quat_multiply(q, quat_from_rotvec(0.5 * dt * w)))
        v_new = self.velocity_ned + (c_mid @ f + GRAVITY_NED) * dt
        self.position_ned = self.position_ned + 0.5 * dt * (self.velocity_ned + v_new)
        self.velocity_ned = v_new
        self.quaternion = quat_normalize(quat_multiply(q, quat_from_rotvec(dt * w)))
        self.rates_frd = w
        self.t = imu.t
        phi = np.eye(N_STATES)
        a_th = -c_mid @ skew(f) * dt
        a_ba = -c_mid * dt
        phi[P, V] = np.eye(3) * dt
        phi[P, TH], phi[P, BA] = 0.5 * dt * a_th, 0.5 * dt * a_ba
        phi[V, TH], phi[V, BA] = a_th, a_ba
        phi[TH, TH] = quat_to_dcm(quat_from_rotvec(-dt * w))
        phi[TH, BG] = -np.eye(3) * dt
        self.covariance = phi @ self.covariance @ phi.T + q_scale * self._q

    # --- updates -----------------------------------------------------------------------------

    def _update(self, kind, residual, h, r):
        cov = self.covariance
        pht = cov @ h.T
        s = h @ pht + r
        s_inv = np.linalg.inv(s)
        if self.record_innovations and not self._replaying:
            self.innovations.append((kind, float(residual @ s_inv @ residual), len(residual)))
        k = pht @ s_inv
        dx = k @ residual
        ikh = np.eye(N_STATES) - k @ h
        cov = ikh @ cov @ ikh.T + k @ r @ k.T
        self.covariance = 0.5 * (cov + cov.T)
        self.position_ned = self.position_ned + dx[P]
        self.velocity_ned = self.velocity_ned + dx[V]
        self.quaternion = quat_normalize(quat_multiply(self.quaternion,
                                                       quat_from_rotvec(dx[TH])))
        self.accel_bias = self.accel_bias + dx[BA]
        self.gyro_bias = self.gyro_bias + dx[BG]

    def _update_gps(self, gps):
        h = np.zeros((6, N_STATES))
        h[0:3, P] = np.eye(3)
        h[3:6, V] = np.eye(3)
        residual = np.concatenate([np.asarray(gps.position_ned) - self.position_ned,
                                   np.asarray(gps.velocity_ned) - self.velocity_ned])
        self._update('gps', residual, h, self._r_gps)

    def _update_mag(self, mag_frd):
        predicted = quat_to_dcm(self.quaternion).T @ self._field
        h = np.zeros((3, N_STATES))
        h[:, TH] = skew(predicted)
        self._update('mag', mag_frd - predicted, h, self._r_mag)

    def _update_altimeter(self, measured):
        c = quat_to_dcm(self.quaternion)
        c33 = c[2, 2]
        if c33 < 0.1:
            return
        height = self.sensors.ground_down - self.position_ned[2]
        h = np.zeros((1, N_STATES))
        h[0, 2] = -1.0 / c33
        h[0, 6:9] = -height / (c33 * c33) * np.array([-c[2, 1], c[2, 0], 0.0])
        self._update('altimeter', np.array([measured - height / c33]), h,
                     np.array([[self._r_alt]]))


class EkfTick:
    """
    The EKF node's tick: align once, then propagate with each IMU sample and fuse what is new.

    Parameters
    ----------
    sensors : aff_sensors.nav_sensors.SensorParams
    params : EkfParams
    seed : int
        The alignment error's seed.
    dt : float
        IMU tick [s] (the node's period).

    ``tick(t_ns, imu, gps_pose, gps_twist, mag, altimeter, truth)``: each sensor input is
    ``(stamp [ns], value)`` of the newest sample its rule picks, or None (rejected, or none
    yet): ``imu`` (specific force [m/s^2; FRD], rate [rad/s; FRD]), ``gps_pose`` position
    [m; NED], ``gps_twist`` velocity [m/s; NED], ``mag`` field [T; FRD], ``altimeter`` range
    [m]. A rejected IMU sample is replaced by the last valid one; the others are fused once
    per stamp, a GPS fix only when its pose and twist have one stamp (its measurement time).
    ``truth`` (a VehicleState, or None) is read at the first tick with an IMU sample and a
    truth only: the filter starts there, with an error drawn (``seed``) from its initial
    covariance (the pre-flight alignment). Returns ``{'nav': (state, pose_covariance,
    twist_covariance)}``: the estimate (a VehicleState, NED/FRD), the 6x6 covariance of the
    position [m^2; NED] and the attitude error as a rotation about the NED axes [rad^2], and
    of the body velocity [(m/s)^2; FRD] and rates [(rad/s)^2; FRD]; nothing before alignment.
    """

    def __init__(self, sensors, params, seed, dt):
        self.sensors, self.params, self.dt = sensors, params, dt
        self._rng = np.random.default_rng(seed)
        self.filter = None
        self._imu = Held()
        self._last = {}  # input -> stamp of the sample fused last

    def _align(self, truth):
        """Start the filter from the truth with an error drawn from its covariance."""
        self.filter = NavFilter(self.sensors, self.params, self.dt, truth.position_ned,
                                truth.velocity_ned, truth.quaternion)
        self.filter.draw_alignment_error(self._rng)

    def _new(self, name, item):
        """Return ``item`` if its sample was not fused yet, else None."""
        if item is None or self._last.get(name) == item[0]:
            return None
        self._last[name] = item[0]
        return item

    def tick(self, t_ns, imu, gps_pose, gps_twist, mag, altimeter, truth):
        """Propagate to tick ``t_ns`` [ns], fuse what is new; return the estimate (class)."""
        imu = self._imu.update(imu)
        if self.filter is None:
            if imu is None or truth is None:  # only if the very first samples were rejected
                return {}
            self._align(truth)
        t = t_ns / NS_PER_S
        fix = None
        pose, twist = self._new('gps_pose', gps_pose), self._new('gps_twist', gps_twist)
        if pose is not None and twist is not None and pose[0] == twist[0]:
            fix = GpsFix(pose[0] / NS_PER_S, pose[1], twist[1])
        mag, alt = self._new('mag', mag), self._new('altimeter', altimeter)
        f = self.filter
        f.step(ImuSample(t, *imu[1]), fix, None if mag is None else mag[1],
               None if alt is None else alt[1])
        return {'nav': self._estimate(f)}

    @staticmethod
    def _estimate(f):
        """Return the filter's (state, pose covariance, twist covariance) (see the class)."""
        c = quat_to_dcm(f.quaternion)
        cov = f.covariance
        rot = np.eye(6)
        rot[3:, 3:] = c  # the attitude error: body axes -> NED axes
        pose_cov = rot @ cov[_POSE][:, _POSE] @ rot.T
        twist_cov = np.zeros((6, 6))
        twist_cov[:3, :3] = c.T @ cov[V, V] @ c  # the velocity error in the body axes
        twist_cov[3:, 3:] = cov[BG, BG] + f.gyro_noise_var * np.eye(3)
        state = VehicleState(f.position_ned, f.velocity_ned, f.quaternion, f.rates_frd)
        return state, pose_cov, twist_cov

    def counters(self):
        """Return the GPS fixes too late for the filter's history."""
        return {'late_gps_fixes_dropped': self.filter.late_fixes_dropped if self.filter else 0}
