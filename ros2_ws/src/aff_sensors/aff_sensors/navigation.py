"""
Follower navigation estimate: truth plus seeded Gaussian noise (ROS-free).

This is the first stage of the navigation emulation of the architecture: what the follower
knows of its own position, velocity and heading. An emulated IMU/GPS/magnetometer/baro with a
filter (the GTMax uses a 17-state EKF) comes later and will replace this white-noise model.

Determinism: every call draws exactly seven standard normals (3 position, 3 velocity,
1 heading) from ``numpy.random.default_rng(seed)``, whatever the parameters. Frames and units:
NED [m], [m/s], heading [rad, from North, clockwise, in [-pi, pi)].
"""

import dataclasses
import math

import numpy as np

from aff_common.config import dataclass_from_config
from aff_common.frames import wrap_angle


@dataclasses.dataclass(frozen=True)
class NavigationParams:
    """
    Noise of the navigation estimate (defaults: perfect knowledge).

    Attributes
    ----------
    position_noise_std : float
        Standard deviation per axis of the position error [m; NED], >= 0.
    velocity_noise_std : float
        Standard deviation per axis of the velocity error [m/s; NED], >= 0.
    heading_noise_std : float
        Standard deviation of the heading error [rad], >= 0.

    """

    position_noise_std: float = 0.0
    velocity_noise_std: float = 0.0
    heading_noise_std: float = 0.0

    @classmethod
    def from_config(cls, mapping, section='navigation'):
        """Build from a mapping, raising ConfigError on unknown keys, bad types or ranges."""
        nonneg = (0.0, None, False)
        return dataclass_from_config(cls, section, mapping, ranges={
            'position_noise_std': nonneg, 'velocity_noise_std': nonneg,
            'heading_noise_std': nonneg})


@dataclasses.dataclass(frozen=True)
class NavEstimate:
    """
    Navigation estimate of the follower.

    Attributes
    ----------
    position_ned : numpy.ndarray, shape (3,)
        Position [m; NED].
    velocity_ned : numpy.ndarray, shape (3,)
        Velocity [m/s; NED].
    heading : float
        Heading [rad, from North, clockwise, in [-pi, pi)].

    """

    position_ned: np.ndarray
    velocity_ned: np.ndarray
    heading: float


class Navigation:
    """
    Seeded truth-plus-noise navigation.

    Parameters
    ----------
    params : NavigationParams
        Noise levels.
    seed : int or numpy.random.SeedSequence
        Seed of this estimator's own random stream.

    """

    def __init__(self, params, seed):
        self.params = params
        self._rng = np.random.default_rng(seed)

    def estimate(self, position_ned, velocity_ned, heading):
        """
        Return the :class:`NavEstimate` for the true state.

        Parameters
        ----------
        position_ned : array_like, shape (3,)
            True position [m; NED].
        velocity_ned : array_like, shape (3,)
            True velocity [m/s; NED].
        heading : float
            True heading [rad, from North, clockwise].

        """
        prm = self.params
        n = self._rng.standard_normal(7).tolist()    # always drawn: fixed stream layout
        # Python floats, element by element: numpy's elementwise operations, without its
        # per-call cost on 3-vectors (the same bits).
        p0, p1, p2 = np.asarray(position_ned, dtype=float).tolist()
        v0, v1, v2 = np.asarray(velocity_ned, dtype=float).tolist()
        sp, sv = prm.position_noise_std, prm.velocity_noise_std
        psi = float(heading) + prm.heading_noise_std * n[6]
        return NavEstimate(
            position_ned=np.array((p0 + sp * n[0], p1 + sp * n[1], p2 + sp * n[2])),
            velocity_ned=np.array((v0 + sv * n[3], v1 + sv * n[4], v2 + sv * n[5])),
            heading=psi if -math.pi <= psi < math.pi else float(wrap_angle(psi)))
