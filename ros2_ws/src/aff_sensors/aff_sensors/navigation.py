"""
Follower navigation estimate: truth plus seeded Gaussian noise (ROS-free).

The ``truth`` navigation of a run: what the follower knows of its own position, velocity and
heading, as white noise on the truth (the ``ekf`` navigation fuses emulated sensors instead,
:mod:`aff_sensors.ekf`). :class:`NavigationTick` is the navigation node's tick.

Determinism: every call draws exactly seven standard normals (3 position, 3 velocity,
1 heading) from ``numpy.random.default_rng(seed)``, whatever the parameters. Frames and units:
NED [m], [m/s], heading [rad, from North, clockwise, in [-pi, pi)].
"""

import dataclasses
import math

import numpy as np

from aff_common.config import dataclass_from_config
from aff_common.frames import quat_from_euler, quat_to_euler, wrap_angle
from aff_common.state import VehicleState
from aff_common.tick import Held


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


class NavigationTick:
    """
    The navigation node's tick: the estimate of the vehicle's truth.

    ``tick(t_ns, truth)``: ``truth`` the vehicle's state (:class:`VehicleState`, NED/FRD;
    None if rejected, then the last valid one is used). Returns ``{'nav': VehicleState}``:
    the estimate's position, velocity and heading, the truth's roll, pitch and body rates;
    nothing before a first valid truth.
    """

    def __init__(self, params, seed):
        self.navigation = Navigation(params, seed)
        self._truth = Held()

    def tick(self, t_ns, truth):
        """Return the estimate of tick ``t_ns`` [ns] (see the class)."""
        truth = self._truth.update(truth)
        if truth is None:  # only if the very first sample was rejected
            return {}
        roll, pitch, heading = quat_to_euler(truth.quaternion)
        est = self.navigation.estimate(truth.position_ned, truth.velocity_ned, heading)
        return {'nav': VehicleState(est.position_ned, est.velocity_ned,
                                    quat_from_euler(roll, pitch, est.heading), truth.rates_frd)}

    def counters(self):
        """Return the node's counters (none of its own)."""
        return {}
