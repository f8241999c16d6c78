"""
A radar-like LOS sensor whose range noise grows with the range: an example plug-in (ROS-free).

Each tick, from the two truths (NED), the sensor measures the horizontal range R and the LOS
angle lambda_A of the target with

    R_m = R (1 + f n_1),        lambda_m = lambda_A + sigma_az n_2,

``n_1, n_2`` independent standard normals drawn from the model's own seeded stream (two a
tick, whatever the parameters), ``f`` = ``range_noise_fraction`` and ``sigma_az`` =
``azimuth_noise_std``. So the relative range error ``(R_m - R) / R`` has mean 0 and standard
deviation ``f`` whatever the range, the signature of a sensor whose error is a fixed
fraction of what it measures (a radar's or a stereo camera's, unlike the standard preset's
constant sigma). The vertical offset is passed through as the truth's (the paper's law is
planar). It needs no navigation state and loses no sample.

Returns ``p_L - p_F`` [m; NED] = ``(R_m cos lambda_m, R_m sin lambda_m, dz)``; angles [rad,
from North, clockwise].
"""

import dataclasses
import math

import numpy as np

from aff_common.config import dataclass_from_config

NAME = 'radar'


@dataclasses.dataclass(frozen=True)
class RadarParams:
    """
    The model's parameters: the LOS sensor node's ``radar.<field>``.

    Attributes
    ----------
    range_noise_fraction : float
        Standard deviation of the relative range error [-], >= 0.
    azimuth_noise_std : float
        Standard deviation of the LOS angle noise [rad], >= 0.

    """

    range_noise_fraction: float = dataclasses.field(
        default=0.01, metadata={'doc': 'radar: range noise as a fraction of the range [-]'})
    azimuth_noise_std: float = dataclasses.field(
        default=0.005, metadata={'doc': 'radar: LOS angle noise [rad]'})

    @classmethod
    def from_config(cls, mapping):
        """Build from ``{field: value}``; ConfigError naming ``los_sensor.radar.<field>``."""
        return dataclass_from_config(cls, f'los_sensor.{NAME}', mapping, ranges={
            'range_noise_fraction': (0.0, None, False), 'azimuth_noise_std': (0.0, None, False)})


class RadarSensor:
    """The model's sensor for one follower (see the module)."""

    def __init__(self, params, seed):
        self.params = params
        self._rng = np.random.default_rng(seed)

    def measure(self, t_ns, leader, follower, nav):
        """Return the measured ``p_L - p_F`` [m; NED] of tick ``t_ns`` (see the module)."""
        n_1, n_2 = self._rng.standard_normal(2).tolist()
        d = leader.position_ned - follower.position_ned
        measured = math.hypot(d[0], d[1]) * (1.0 + self.params.range_noise_fraction * n_1)
        angle = math.atan2(d[1], d[0]) + self.params.azimuth_noise_std * n_2
        return (measured * math.cos(angle), measured * math.sin(angle), float(d[2]))

    def counters(self):
        """Return the model's counters (none: it loses no sample)."""
        return {}


class _Radar:
    """The plug-in object the entry point names (aff_common.plugins.LosSensorPlugin)."""

    name = NAME
    params_type = RadarParams
    schema_fields = tuple(f.name for f in dataclasses.fields(RadarParams))

    def params_from_config(self, mapping):
        """Return the model's RadarParams from its parameter section."""
        return RadarParams.from_config(mapping)

    def make_sensor(self, params, standard, seed):
        """Return a :class:`RadarSensor` (the standard model's figures are not used)."""
        return RadarSensor(params, seed)


RADAR = _Radar()
