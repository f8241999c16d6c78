"""
The follower's navigation sensors, emulated from the plant's truth (ROS-free).

An IMU (specific force and angular rate, body FRD), a GPS receiver (position and velocity,
NED, at a lower rate and with a latency), a three-axis magnetometer (body FRD) and a
downward-looking altimeter (slant range to flat ground), as the navigation filter of
:mod:`aff_sensors.ekf` sees them. The models and the sources of the preset figures are in
docs/navigation.md.

IMU from truth: the plant publishes position, velocity, attitude and body rates at its
exchange rate, not its acceleration. The IMU sample of tick k is what an integrating
(delta-velocity, delta-angle) IMU reports over the interval ``[t_{k-1}, t_k]``: the mean
angular rate is the rotation from ``q_{k-1}`` to ``q_k`` divided by dt, and the mean
specific force is ``C(q_mid)^T ((v_k - v_{k-1}) / dt - g)``, resolved in the body attitude
at mid-interval. The first sample (no previous truth) assumes steady flight: the body rates
of the truth and no acceleration (the plant starts trimmed).

Determinism: each sensor draws from its own generator (spawned from the one seed), a fixed
number of normals per sample whatever the parameters, so a changed noise figure of one
sensor never shifts another's stream. Frames and units: NED [m], [m/s], body FRD, [rad/s],
[m/s^2], magnetic field [T], times [s]. :class:`SensorsTick` is the sensors node's tick.
"""

import collections
import dataclasses
import math

import numpy as np

from aff_common.config import ConfigError, dataclass_from_config
from aff_common.frames import quat_multiply, quat_from_rotvec, quat_to_dcm, rotvec_from_quat
from aff_common.lockstep import NS_PER_S
from aff_common.tick import Held
from aff_common.units import G0

GRAVITY_NED = np.array([0.0, 0.0, G0])
"""Gravity [m/s^2; NED] (flat Earth, standard gravity)."""


@dataclasses.dataclass(frozen=True)
class SensorParams:
    """
    Error models of the navigation sensors (defaults: the ``ideal`` preset, no error).

    Attributes
    ----------
    accel_noise_density : float
        Accelerometer white noise [m/s^2/sqrt(Hz)] (velocity random walk); a sample over dt
        has the standard deviation ``density / sqrt(dt)`` per axis. >= 0.
    accel_bias_std : float
        Turn-on accelerometer bias, drawn once per axis [m/s^2], >= 0.
    accel_bias_walk : float
        Accelerometer bias random walk [m/s^3/sqrt(Hz)], >= 0.
    gyro_noise_density : float
        Gyro white noise [rad/s/sqrt(Hz)] (angle random walk), >= 0.
    gyro_bias_std : float
        Turn-on gyro bias, drawn once per axis [rad/s], >= 0.
    gyro_bias_walk : float
        Gyro bias random walk [rad/s^2/sqrt(Hz)], >= 0.
    gps_rate_hz : float
        GPS fix rate [Hz]; the IMU rate must be a whole multiple of it.
    gps_latency_ticks : int
        Age of a fix when it is published [IMU ticks], >= 0.
    gps_position_std_h, gps_position_std_v : float
        White position error per horizontal axis and vertical [m], >= 0.
    gps_velocity_std : float
        White velocity error per axis [m/s], >= 0.
    mag_rate_hz : float
        Magnetometer rate [Hz] (divides the IMU rate).
    mag_field_ned : tuple of 3 floats
        The Earth's field at the site [T; NED] (default: Atlanta, GA, about 2007).
    mag_noise_std : float
        White noise per axis [T], >= 0.
    altimeter_rate_hz : float
        Altimeter rate [Hz] (divides the IMU rate).
    altimeter_noise_std : float
        White range noise [m], >= 0.
    altimeter_min_range, altimeter_max_range : float
        Outside this slant range [m] the altimeter has no return.
    ground_down : float
        The flat ground's Down coordinate [m; NED] (0: the map origin is on the ground).

    """

    accel_noise_density: float = 0.0
    accel_bias_std: float = 0.0
    accel_bias_walk: float = 0.0
    gyro_noise_density: float = 0.0
    gyro_bias_std: float = 0.0
    gyro_bias_walk: float = 0.0
    gps_rate_hz: float = 10.0
    gps_latency_ticks: int = 0
    gps_position_std_h: float = 0.0
    gps_position_std_v: float = 0.0
    gps_velocity_std: float = 0.0
    mag_rate_hz: float = 20.0
    mag_field_ned: tuple = (2.34e-5, -1.9e-6, 4.17e-5)
    mag_noise_std: float = 0.0
    altimeter_rate_hz: float = 10.0
    altimeter_noise_std: float = 0.0
    altimeter_min_range: float = 0.15
    altimeter_max_range: float = 10.7
    ground_down: float = 0.0

    @classmethod
    def from_config(cls, mapping, section='sensors'):
        """Build from a mapping, raising ConfigError on unknown keys, bad types or ranges."""
        nonneg, positive = (0.0, None, False), (0.0, None, True)
        ranges = {f.name: nonneg for f in dataclasses.fields(cls)
                  if f.name.endswith(('_std', '_density', '_walk', '_std_h', '_std_v'))}
        ranges.update({'gps_rate_hz': positive, 'mag_rate_hz': positive,
                       'altimeter_rate_hz': positive, 'gps_latency_ticks': (0, 1000, False),
                       'altimeter_min_range': nonneg, 'altimeter_max_range': positive})
        params = dataclass_from_config(cls, section, mapping, ranges=ranges)
        field = params.mag_field_ned
        if (not isinstance(field, (tuple, list)) or len(field) != 3 or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in field) or math.hypot(*field) == 0.0):
            raise ConfigError(f'{section}.mag_field_ned: expected 3 finite numbers, not all '
                              f'zero [T; NED], got {field!r}')
        if params.altimeter_min_range >= params.altimeter_max_range:
            raise ConfigError(f'{section}.altimeter_max_range: must be > altimeter_min_range '
                              f'({params.altimeter_min_range}), got '
                              f'{params.altimeter_max_range!r}')
        return dataclasses.replace(params, mag_field_ned=tuple(float(v) for v in field))

    def ticks_per_sample(self, imu_rate_hz, section='sensors'):
        """Return the IMU ticks per GPS, magnetometer and altimeter sample (ConfigError)."""
        out = []
        for key in ('gps_rate_hz', 'mag_rate_hz', 'altimeter_rate_hz'):
            ratio = imu_rate_hz / getattr(self, key)
            if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
                raise ConfigError(f'{section}.{key}: the IMU rate {imu_rate_hz:g} Hz must be a '
                                  f'whole multiple of it, got {getattr(self, key)!r}')
            out.append(round(ratio))
        return tuple(out)


_DEG = math.pi / 180.0
_CEP_TO_SIGMA = 1.0 / 1.1774  # circular error probable -> per-axis standard deviation

SENSOR_PRESETS = {
    'ideal': {},
    # GTMax-class figures from public sources (docs/navigation.md, "Presets"): IMU of the
    # ADIS16448 class (ARW 0.66 deg/sqrt(h), VRW 0.11 m/s/sqrt(h); bias instability 14.5
    # deg/h, 0.25 mg taken as reached over 100 s), a differential NovAtel OEM4-class GPS
    # (0.45 m CEP, 0.03 m/s RMS, 10 Hz, 50 ms), a Honeywell HMR2300-class magnetometer and a
    # Polaroid 6500-class sonar (0.15-10.7 m, about 1 %).
    'gtmax': {
        'accel_noise_density': 0.11 / 60.0, 'accel_bias_std': 0.05,
        'accel_bias_walk': 0.25e-3 * G0 / 10.0,
        'gyro_noise_density': 0.66 * _DEG / 60.0, 'gyro_bias_std': 0.1 * _DEG,
        'gyro_bias_walk': 14.5 * _DEG / 3600.0 / 10.0,
        'gps_rate_hz': 10.0, 'gps_latency_ticks': 5,
        'gps_position_std_h': 0.45 * _CEP_TO_SIGMA, 'gps_position_std_v': 0.9 * _CEP_TO_SIGMA,
        'gps_velocity_std': 0.03,
        'mag_rate_hz': 20.0, 'mag_noise_std': 1.0e-7,
        'altimeter_rate_hz': 10.0, 'altimeter_noise_std': 0.05,
    },
    # Vibration and a plain single-point GPS: IMU noise x10, biases x4, 1.8 m CEP at 5 Hz.
    'degraded': {
        'accel_noise_density': 1.1 / 60.0, 'accel_bias_std': 0.2,
        'accel_bias_walk': 1.0e-3 * G0 / 10.0,
        'gyro_noise_density': 6.6 * _DEG / 60.0, 'gyro_bias_std': 0.4 * _DEG,
        'gyro_bias_walk': 58.0 * _DEG / 3600.0 / 10.0,
        'gps_rate_hz': 5.0, 'gps_latency_ticks': 5,
        'gps_position_std_h': 1.8 * _CEP_TO_SIGMA, 'gps_position_std_v': 3.6 * _CEP_TO_SIGMA,
        'gps_velocity_std': 0.1,
        'mag_rate_hz': 20.0, 'mag_noise_std': 5.0e-7,
        'altimeter_rate_hz': 10.0, 'altimeter_noise_std': 0.15,
    },
}
"""Named sensor sets: overrides of :class:`SensorParams` defaults (``ideal`` = none)."""


def sensor_params(preset, overrides=None, section='sensors'):
    """Return the SensorParams of a preset name with ``overrides`` applied (ConfigError)."""
    if preset not in SENSOR_PRESETS:
        raise ConfigError(f'{section}.preset: {preset!r} is not allowed; choose one of: '
                          f'{", ".join(SENSOR_PRESETS)}')
    return SensorParams.from_config({**SENSOR_PRESETS[preset], **(overrides or {})}, section)


@dataclasses.dataclass(frozen=True)
class ImuSample:
    """
    One IMU sample: the means over the tick that ends at ``t``.

    Attributes
    ----------
    t : float
        End of the interval [s].
    specific_force_frd : numpy.ndarray, shape (3,)
        Measured specific force [m/s^2; body FRD] (about -g along z at rest).
    rate_frd : numpy.ndarray, shape (3,)
        Measured angular rate [rad/s; body FRD].

    """

    t: float
    specific_force_frd: np.ndarray
    rate_frd: np.ndarray


@dataclasses.dataclass(frozen=True)
class GpsFix:
    """
    One GPS fix.

    Attributes
    ----------
    t : float
        Measurement time [s] (the fix is published ``gps_latency_ticks`` later).
    position_ned : numpy.ndarray, shape (3,)
        [m; NED].
    velocity_ned : numpy.ndarray, shape (3,)
        [m/s; NED].

    """

    t: float
    position_ned: np.ndarray
    velocity_ned: np.ndarray


@dataclasses.dataclass(frozen=True)
class SensorReadings:
    """
    What the sensors publish at one tick; None where a sensor has no sample.

    Attributes
    ----------
    imu : ImuSample
    gps : GpsFix or None
        The fix that becomes available this tick (measured earlier by the latency).
    mag_frd : numpy.ndarray or None
        Magnetic field [T; body FRD].
    altimeter_range : float or None
        Slant range to the ground along body z [m]; ``-inf`` closer than the minimum range,
        ``+inf`` beyond the maximum (REP 117).

    """

    imu: ImuSample
    gps: object
    mag_frd: object
    altimeter_range: object


def imu_truth(q_prev, v_prev, q, v, dt):
    """
    Return the error-free (specific force [m/s^2; FRD], rate [rad/s; FRD]) over one tick.

    ``q_prev, v_prev`` and ``q, v`` are the attitude quaternions [w, x, y, z; FRD -> NED]
    and velocities [m/s; NED] at the start and the end of the tick of length ``dt`` [s].
    """
    dq = quat_multiply(np.array([q_prev[0], -q_prev[1], -q_prev[2], -q_prev[3]]), q)
    theta = rotvec_from_quat(dq)
    q_mid = quat_multiply(q_prev, quat_from_rotvec(0.5 * theta))
    accel = (np.asarray(v, dtype=float) - v_prev) / dt
    return quat_to_dcm(q_mid).T @ (accel - GRAVITY_NED), theta / dt


def altimeter_slant_range(position_ned, quaternion, ground_down):
    """Return the range [m] along body +z (FRD) to flat ground at ``ground_down`` [m; NED]."""
    c33 = quat_to_dcm(quaternion)[2, 2]
    height = ground_down - position_ned[2]
    return height / c33 if c33 > 0.1 else math.inf


class SensorSuite:
    """
    The sensors of one vehicle, sampled at each IMU tick from the plant's truth.

    Parameters
    ----------
    params : SensorParams
    seed : int or numpy.random.SeedSequence
    dt : float
        IMU tick [s] (the plant's exchange step); the other rates must divide its rate.

    """

    def __init__(self, params, seed, dt):
        self.params, self.dt = params, float(dt)
        self.gps_every, self.mag_every, self.alt_every = params.ticks_per_sample(1.0 / dt)
        imu_seed, bias_seed, gps_seed, mag_seed, alt_seed = (
            np.random.SeedSequence(seed).spawn(5))
        self._rng_imu = np.random.default_rng(imu_seed)
        self._rng_gps = np.random.default_rng(gps_seed)
        self._rng_mag = np.random.default_rng(mag_seed)
        self._rng_alt = np.random.default_rng(alt_seed)
        self._rng_bias = np.random.default_rng(bias_seed)
        b = self._rng_bias.standard_normal(6)
        self.accel_bias = params.accel_bias_std * b[:3]
        self.gyro_bias = params.gyro_bias_std * b[3:]
        self._prev = None
        self._pending = collections.deque()  # (tick due, GpsFix)
        self._field = np.array(params.mag_field_ned)
        self._k = 0

    def step(self, t, truth):
        """
        Return the :class:`SensorReadings` of the tick ending at ``t`` [s].

        ``truth`` is the plant's :class:`aff_common.state.VehicleState` at ``t``; call once
        per tick, in order.
        """
        prm, dt, k = self.params, self.dt, self._k
        self._k += 1
        if self._prev is None:
            force = quat_to_dcm(truth.quaternion).T @ -GRAVITY_NED
            rate = np.array(truth.rates_frd, dtype=float)
        else:
            force, rate = imu_truth(self._prev.quaternion, self._prev.velocity_ned,
                                    truth.quaternion, truth.velocity_ned, dt)
        self._prev = truth
        n = self._rng_imu.standard_normal(12)
        if k > 0:  # the biases walk between samples
            self.accel_bias = self.accel_bias + prm.accel_bias_walk * math.sqrt(dt) * n[6:9]
            self.gyro_bias = self.gyro_bias + prm.gyro_bias_walk * math.sqrt(dt) * n[9:]
        imu = ImuSample(
            t, force + self.accel_bias + prm.accel_noise_density / math.sqrt(dt) * n[:3],
            rate + self.gyro_bias + prm.gyro_noise_density / math.sqrt(dt) * n[3:6])
        if k % self.gps_every == 0:
            g = self._rng_gps.standard_normal(6)
            std = np.array([prm.gps_position_std_h, prm.gps_position_std_h,
                            prm.gps_position_std_v])
            self._pending.append((k + prm.gps_latency_ticks, GpsFix(
                t, truth.position_ned + std * g[:3],
                truth.velocity_ned + prm.gps_velocity_std * g[3:])))
        gps = None
        if self._pending and self._pending[0][0] == k:
            gps = self._pending.popleft()[1]
        mag = None
        if k % self.mag_every == 0:
            mag = (quat_to_dcm(truth.quaternion).T @ self._field
                   + prm.mag_noise_std * self._rng_mag.standard_normal(3))
        alt = None
        if k % self.alt_every == 0:
            rng = altimeter_slant_range(truth.position_ned, truth.quaternion, prm.ground_down)
            alt = rng + prm.altimeter_noise_std * float(self._rng_alt.standard_normal())
            if rng < prm.altimeter_min_range:  # REP 117: -inf too close, +inf no return
                alt = -math.inf
            elif rng > prm.altimeter_max_range:
                alt = math.inf
        return SensorReadings(imu, gps, mag, alt)


class SensorsTick:
    """
    The sensors node's tick: the samples of the sensors due at this tick, from the truth.

    ``tick(t_ns, truth)``: ``truth`` the plant's state (:class:`aff_common.state.VehicleState`;
    None if rejected, then the last valid one is used). Returns ``'imu'``: (specific force
    [m/s^2; FRD], rate [rad/s; FRD]) at every tick and, when the sensor has a sample this
    tick, ``'gps_pose'`` (position [m; NED]) and ``'gps_twist'`` (velocity [m/s; NED]) of the
    fix measured ``gps_latency_ticks`` ago, ``'mag'`` (field [T; FRD]) and ``'altimeter'``
    (slant range [m], +-inf: no return); nothing before a first valid truth.
    """

    def __init__(self, params, seed, dt):
        self.suite = SensorSuite(params, seed, dt)  # ConfigError if the rates do not divide
        self._truth = Held()

    def tick(self, t_ns, truth):
        """Return the samples of tick ``t_ns`` [ns] (see the class)."""
        truth = self._truth.update(truth)
        if truth is None:  # only if the very first sample was rejected
            return {}
        r = self.suite.step(t_ns / NS_PER_S, truth)
        out = {'imu': (r.imu.specific_force_frd, r.imu.rate_frd)}
        if r.gps is not None:
            out['gps_pose'], out['gps_twist'] = r.gps.position_ned, r.gps.velocity_ned
        if r.mag_frd is not None:
            out['mag'] = r.mag_frd
        if r.altimeter_range is not None:
            out['altimeter'] = r.altimeter_range
        return out

    def counters(self):
        """Return the node's counters (none of its own)."""
        return {}
