"""
Passive line-of-sight sensor: range, azimuth and elevation of the leader (ROS-free).

The paper's follower measures only the horizontal range R and the LOS angle lambda_A to the
leader (docs/paper-notes.md §1, Eq. 1; computed by :mod:`aff_common.los`). This core adds elevation
(positive when the leader is above the follower), Gaussian noise, biases, random dropouts and a
maximum range. The defaults are the paper's ideal measurement. Sampling rate, latency and
field-of-view limits belong to the node, which calls :meth:`LosSensor.measure` at its own ticks.

Determinism: every call draws exactly three standard normals and one uniform number from
``numpy.random.default_rng(seed)``, whatever the parameters, so changing one noise parameter
never shifts the random stream of the others. Frames and units: NED [m], angles [rad], azimuth
from North, clockwise, in [-pi, pi).
"""

import dataclasses
import math

import numpy as np

from aff_common.config import ConfigError, dataclass_from_config
from aff_common.frames import quat_to_dcm, wrap_angle
from aff_common.los import height_from_elevation, range_and_los_angle
from aff_common.tick import Held


@dataclasses.dataclass(frozen=True)
class LosSensorParams:
    """
    Parameters of the LOS sensor (defaults: ideal, as in the paper).

    Attributes
    ----------
    range_noise_std : float
        Standard deviation of the range noise [m], >= 0.
    azimuth_noise_std : float
        Standard deviation of the azimuth noise [rad], >= 0.
    elevation_noise_std : float
        Standard deviation of the elevation noise [rad], >= 0.
    range_bias : float
        Constant range offset [m].
    azimuth_bias : float
        Constant azimuth offset [rad, clockwise].
    elevation_bias : float
        Constant elevation offset [rad, up].
    dropout_probability : float
        Probability that a measurement is lost [0..1].
    max_range : float
        Beyond this true horizontal range [m] the measurement is invalid, > 0.
    camera : bool
        The camera model (:class:`CameraLosSensor`): bearing in the body frame, field of
        view, range-dependent noise, latency. False: the world-frame sensor above.
    fov_half_azimuth, fov_half_elevation : float
        Camera: half-angles of the field of view about the boresight [rad], > 0.
    mount_tilt : float
        Camera: boresight pitched down from the body x axis [rad].
    range_noise_per_m : float
        Camera: range noise grows with range, sigma = range_noise_std + this * range [-].
    latency_ticks : int
        Camera: processing delay of a measurement [sensor ticks], >= 0.

    """

    range_noise_std: float = 0.0
    azimuth_noise_std: float = 0.0
    elevation_noise_std: float = 0.0
    range_bias: float = 0.0
    azimuth_bias: float = 0.0
    elevation_bias: float = 0.0
    dropout_probability: float = 0.0
    max_range: float = 1.0e4
    camera: bool = False
    fov_half_azimuth: float = math.pi
    fov_half_elevation: float = math.pi / 2
    mount_tilt: float = 0.0
    range_noise_per_m: float = 0.0
    latency_ticks: int = 0

    @classmethod
    def from_config(cls, mapping, section='los_sensor'):
        """Build from a mapping, raising ConfigError on unknown keys, bad types or ranges."""
        nonneg = (0.0, None, False)
        return dataclass_from_config(cls, section, mapping, ranges={
            'range_noise_std': nonneg, 'azimuth_noise_std': nonneg,
            'elevation_noise_std': nonneg, 'dropout_probability': (0.0, 1.0, False),
            'max_range': (0.0, None, True), 'fov_half_azimuth': (0.0, math.pi, True),
            'fov_half_elevation': (0.0, math.pi / 2, True), 'range_noise_per_m': nonneg,
            'latency_ticks': (0, None, False)})

    @classmethod
    def from_preset(cls, name, overrides=None, section='los_sensor'):
        """Build from a :data:`LOS_PRESETS` entry, with optional overrides."""
        if name not in LOS_PRESETS:
            raise ConfigError(
                f'{section}.preset: {name!r} is not allowed; choose one of: '
                f'{", ".join(LOS_PRESETS)}')
        return cls.from_config({**LOS_PRESETS[name], **(overrides or {})}, section)


LOS_PRESETS = {
    'ideal': {},
    # A small vision/laser-class passive sensor: 0.5 m range, 0.5 deg angle noise, 1 % loss.
    'noisy': {'range_noise_std': 0.5, 'azimuth_noise_std': 0.0087,
              'elevation_noise_std': 0.0087, 'dropout_probability': 0.01},
    # A body-fixed VGA camera (640 x 480 px on a 1/3 inch, 4.8 x 3.6 mm imager, 4 mm lens:
    # a 61.9 x 48.5 deg field of view, 0.097 deg a pixel) looking forward and 30 deg down
    # (the leader drives 20 m below the follower: 18-34 deg below the horizon at
    # 200-100 ft). Bearing: the target's centroid to 0.5 px (0.85 mrad). Range: from the
    # depression angle and the known height above flat ground, whose 0.1 m uncertainty and
    # the depression's give about 0.55 % of the slant range (0.2 m at 100 ft). Two ticks
    # (40 ms) from the image to the measurement: a frame at 25-30 Hz and its processing.
    # docs/datalink.md derives each figure; they are assumed, not a data sheet.
    'camera': {'camera': True, 'fov_half_azimuth': math.atan(2.4 / 4.0),
               'fov_half_elevation': math.atan(1.8 / 4.0), 'mount_tilt': math.radians(30.0),
               'azimuth_noise_std': 0.00085, 'elevation_noise_std': 0.00085,
               'range_noise_std': 0.0, 'range_noise_per_m': 0.0055, 'latency_ticks': 2},
}
"""Named parameter sets (mappings for :meth:`LosSensorParams.from_config`)."""


@dataclasses.dataclass(frozen=True)
class LosMeasurement:
    """
    One LOS measurement. When ``valid`` is False the three values are NaN.

    Attributes
    ----------
    range : float
        Horizontal range to the leader [m] (paper Eq. 1), >= 0.
    azimuth : float
        LOS angle lambda_A [rad, from North, clockwise, in [-pi, pi)].
    elevation : float
        Elevation of the leader [rad, positive when the leader is above the follower].
    valid : bool
        False on a dropout or beyond ``max_range``.

    """

    range: float
    azimuth: float
    elevation: float
    valid: bool


def _wrap(a):
    """Wrap to [-pi, pi), leaving in-range values bit-exact."""
    return a if -math.pi <= a < math.pi else float(wrap_angle(a))


class LosSensor:
    """
    Seeded LOS sensor.

    Parameters
    ----------
    params : LosSensorParams
        Noise, bias, dropout and range limit.
    seed : int or numpy.random.SeedSequence
        Seed of this sensor's own random stream.

    """

    def __init__(self, params, seed):
        self.params = params
        self._rng = np.random.default_rng(seed)

    def measure(self, p_leader_ned, p_follower_ned):
        """
        Return the :class:`LosMeasurement` of the leader seen from the follower.

        Parameters
        ----------
        p_leader_ned, p_follower_ned : array_like, shape (3,)
            True positions [m; NED].

        """
        prm = self.params
        noise = self._rng.standard_normal(3).tolist()    # always drawn: fixed stream layout
        lost = self._rng.random() < prm.dropout_probability
        p_l = np.asarray(p_leader_ned, dtype=float)
        p_f = np.asarray(p_follower_ned, dtype=float)
        horizontal, azimuth = range_and_los_angle(p_l, p_f)
        if lost or not horizontal <= prm.max_range:
            return LosMeasurement(math.nan, math.nan, math.nan, False)
        elevation = math.atan2(p_f[2] - p_l[2], horizontal)   # NED: Down positive, so up = -dz
        return LosMeasurement(
            range=max(horizontal + prm.range_bias + prm.range_noise_std * noise[0], 0.0),
            azimuth=_wrap(azimuth + prm.azimuth_bias + prm.azimuth_noise_std * noise[1]),
            elevation=elevation + prm.elevation_bias + prm.elevation_noise_std * noise[2],
            valid=True)


def relative_position_ned(measurement):
    """
    Return the leader position relative to the follower, ``p_L - p_F`` [m; NED].

    The inverse of :meth:`LosSensor.measure` for an ideal sensor: North and East from the
    horizontal range and azimuth, Down from ``-range * tan(elevation)`` (the height the
    three-dimensional guidance uses, :func:`aff_common.los.height_from_elevation`). An invalid
    measurement gives NaNs.

    """
    if not measurement.valid:
        return np.full(3, math.nan)
    r, az = measurement.range, measurement.azimuth
    return np.array([r * math.cos(az), r * math.sin(az),
                     -height_from_elevation(r, measurement.elevation)])


class CameraLosSensor:
    """
    A body-fixed camera as the LOS sensor (seeded), with its processing latency.

    The true geometry is seen in the body frame: the relative position ``p_L - p_F`` is
    rotated into FRD with the follower's true attitude, and the bearing (azimuth about the
    body z axis, elevation above the body x-y plane) and the slant range are measured
    there. A leader outside the field of view (half-angles about the boresight, which is
    pitched ``mount_tilt`` down) gives no measurement, counted in ``out_of_view``. Noise:
    Gaussian on both angles, and on the range with ``sigma = range_noise_std +
    range_noise_per_m * range``; biases as in :class:`LosSensor`. The measured vector is
    rotated back to the world with the *navigation* attitude, so an attitude error moves
    the measured bearing. Each measurement comes out ``latency_ticks`` calls later.

    Determinism: every call draws exactly three standard normals and one uniform number
    (as :class:`LosSensor`), in or out of view.

    Parameters
    ----------
    params : LosSensorParams
        With ``camera`` set.
    seed : int or numpy.random.SeedSequence
        Seed of this sensor's own random stream.

    """

    def __init__(self, params, seed):
        self.params = params
        self._rng = np.random.default_rng(seed)
        self._queue = [None] * params.latency_ticks   # measurements in processing
        self.out_of_view = 0

    def _measure_now(self, p_l, p_f, q_true, q_nav):
        prm = self.params
        noise = self._rng.standard_normal(3).tolist()    # always drawn: fixed stream layout
        lost = self._rng.random() < prm.dropout_probability
        rel_w = np.asarray(p_l, dtype=float) - np.asarray(p_f, dtype=float)
        rel_b = quat_to_dcm(q_true).T @ rel_w
        slant = float(np.linalg.norm(rel_b))
        az = math.atan2(rel_b[1], rel_b[0])
        el = math.atan2(-rel_b[2], math.hypot(rel_b[0], rel_b[1]))   # up positive
        if abs(az) > prm.fov_half_azimuth or abs(el + prm.mount_tilt) > prm.fov_half_elevation:
            self.out_of_view += 1
            return None
        if lost or not math.hypot(rel_w[0], rel_w[1]) <= prm.max_range:
            return None
        rng = max(slant + prm.range_bias
                  + (prm.range_noise_std + prm.range_noise_per_m * slant) * noise[0], 0.0)
        az += prm.azimuth_bias + prm.azimuth_noise_std * noise[1]
        el += prm.elevation_bias + prm.elevation_noise_std * noise[2]
        meas_b = rng * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az),
                                 -math.sin(el)])
        rel = quat_to_dcm(q_nav) @ meas_b
        horizontal = math.hypot(rel[0], rel[1])
        return LosMeasurement(horizontal, _wrap(math.atan2(rel[1], rel[0])),
                              math.atan2(-rel[2], horizontal), True)

    def measure(self, p_leader_ned, p_follower_ned, q_true, q_nav):
        """
        Take this tick's image; return the measurement that finished processing now.

        Parameters
        ----------
        p_leader_ned, p_follower_ned : array_like, shape (3,)
            True positions [m; NED].
        q_true, q_nav : array_like, shape (4,)
            The follower's true and navigation attitude, quaternions ``[w, x, y, z]``,
            body (FRD) to NED.

        Returns
        -------
        LosMeasurement
            Invalid (NaN) when the leader was out of view, lost, too far, or before the
            first measurement has passed the latency.

        """
        m = self._measure_now(p_leader_ned, p_follower_ned, q_true, q_nav)
        self._queue.append(m)
        out = self._queue.pop(0)
        return out if out is not None else LosMeasurement(math.nan, math.nan, math.nan, False)


def make_los_sensor(params, seed):
    """Return the sensor ``params`` describe: :class:`CameraLosSensor` or :class:`LosSensor`."""
    return CameraLosSensor(params, seed) if params.camera else LosSensor(params, seed)


class StandardLosSensor:
    """
    The built-in LOS sensor model ``standard``: the world-frame sensor or the camera.

    ``measure(t_ns, leader, follower, nav)`` (:class:`aff_common.plugins.LosSensorPlugin`):
    the world-frame presets measure from the truths alone; the camera
    (:class:`CameraLosSensor`) also takes the follower's true attitude and rotates the
    bearing back with the navigation attitude ``nav``; without one yet it takes no image
    (draws nothing, its latency queue does not move) and counts the tick in
    ``no_attitude``. Returns ``p_L - p_F`` [m; NED], or None for no measurement.
    """

    def __init__(self, params, seed):
        self.sensor = make_los_sensor(params, seed)
        self.camera = params.camera
        self.no_attitude = 0  # camera ticks without a navigation attitude yet

    def measure(self, t_ns, leader, follower, nav):
        """Return this tick's measured relative position, or None (see the class)."""
        if not self.camera:
            m = self.sensor.measure(leader.position_ned, follower.position_ned)
        elif nav is None:  # no attitude to rotate the image bearing with: nothing
            self.no_attitude += 1
            return None
        else:
            m = self.sensor.measure(leader.position_ned, follower.position_ned,
                                    follower.quaternion, nav.quaternion)
        return relative_position_ned(m) if m.valid else None

    def counters(self):
        """Return the camera's out-of-view and no-attitude counts (none for the others)."""
        if not self.camera:
            return {}
        return {'out_of_view': self.sensor.out_of_view, 'no_attitude': self.no_attitude}


class _StandardModel:
    """The ``standard`` model as a plug-in (its parameters are the node's LosSensorParams)."""

    name = 'standard'
    params_type = None
    schema_fields = ()

    def params_from_config(self, mapping):
        """Return None: the model's parameters are the node's own."""
        return None

    def make_sensor(self, params, standard, seed):
        """Return a :class:`StandardLosSensor` of the node's ``standard`` parameters."""
        return StandardLosSensor(standard, seed)


STANDARD = _StandardModel()
"""The built-in model, registered in ``aff_sitl.los_sensors`` by aff_sensors' setup.py."""


class LosSensorTick:
    """
    The LOS sensor node's tick: the target measured from the follower by its sensor model.

    ``tick(t_ns, leader, follower, nav)``: ``leader`` and ``follower`` are the two truths
    (:class:`aff_common.state.VehicleState`, NED/FRD; None if rejected), ``nav`` the
    follower's navigation state over the downlink (None, or NO_SAMPLE for a link gap: the
    last valid one is held). Returns ``{'los': relative}`` at every tick: the measured
    ``p_L - p_F`` [m; NED] of the model's sensor (``sensor.measure``, not called without
    both truths), or None when there is no measurement, which the node publishes as NaN.
    """

    def __init__(self, sensor):
        self.sensor = sensor
        self._nav = Held()

    def tick(self, t_ns, leader, follower, nav):
        """Return the measurement of tick ``t_ns`` [ns] (see the class)."""
        nav = self._nav.update(nav)
        if leader is None or follower is None:
            return {'los': None}
        return {'los': self.sensor.measure(t_ns, leader, follower, nav)}

    def counters(self):
        """Return the sensor model's counters."""
        return self.sensor.counters()
