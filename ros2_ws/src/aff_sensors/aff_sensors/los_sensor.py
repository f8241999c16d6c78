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
from aff_common.frames import wrap_angle
from aff_common.los import range_and_los_angle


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

    """

    range_noise_std: float = 0.0
    azimuth_noise_std: float = 0.0
    elevation_noise_std: float = 0.0
    range_bias: float = 0.0
    azimuth_bias: float = 0.0
    elevation_bias: float = 0.0
    dropout_probability: float = 0.0
    max_range: float = 1.0e4

    @classmethod
    def from_config(cls, mapping, section='los_sensor'):
        """Build from a mapping, raising ConfigError on unknown keys, bad types or ranges."""
        nonneg = (0.0, None, False)
        return dataclass_from_config(cls, section, mapping, ranges={
            'range_noise_std': nonneg, 'azimuth_noise_std': nonneg,
            'elevation_noise_std': nonneg, 'dropout_probability': (0.0, 1.0, False),
            'max_range': (0.0, None, True)})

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
    horizontal range and azimuth, Down from ``-range * tan(elevation)``. An invalid
    measurement gives NaNs.

    """
    if not measurement.valid:
        return np.full(3, math.nan)
    r, az = measurement.range, measurement.azimuth
    return np.array([r * math.cos(az), r * math.sin(az), -r * math.tan(measurement.elevation)])
