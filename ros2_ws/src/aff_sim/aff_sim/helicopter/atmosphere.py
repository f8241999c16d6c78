"""
ISA density, steady wind and seeded Dryden turbulence for the helicopter model (ROS-free).

Turbulence follows the MIL-HDBK-1797 Dryden forms with the speed-dependent time scales frozen at
a reference airspeed V (so the filters are time-invariant and a run is reproducible):

* H_u(s) = sigma_u sqrt(2 L_u/(pi V)) / (1 + (L_u/V) s)
* H_v(s) = sigma_v sqrt(2 L_v/(pi V)) (1 + 2 sqrt(3) (L_v/V) s) / (1 + 2 (L_v/V) s)^2
* H_w(s): as H_v with L_w, sigma_w.

(MIL-HDBK-1797 low altitude: L_w = h/2, L_u = 2 L_v = h/(0.177 + 0.000823 h)^1.2 in ft.)
The gain of each filter is normalised so that the output RMS is exactly sigma. Each filter is
discretised exactly for the step used (stationary covariance P, Q_d = P - Phi P Phi^T) and
started from its stationary distribution, so the RMS is sigma from the first sample for any step.
Components are along the mean-wind direction (u, horizontal), across it (v, to its right) and
down (w), the low-altitude axes of the handbook; with no steady wind, u points North.
"""

import dataclasses
import math

import numpy as np

from aff_common.config import check_number, check_keys, ConfigError
from aff_common.units import G0

_T0 = 288.15        # ISA sea-level temperature [K]
_P0 = 101325.0      # ISA sea-level pressure [Pa]
_LAPSE = 0.0065     # troposphere lapse rate [K/m]
_R_AIR = 287.053    # gas constant of dry air [J/(kg K)]
_EXP = G0 / (_R_AIR * _LAPSE)


def isa_density(altitude, temperature_offset=0.0):
    """
    Return the ISA troposphere air density [kg/m^3].

    Parameters
    ----------
    altitude : float
        Geopotential altitude above mean sea level [m], below 11 km.
    temperature_offset : float
        Deviation from the ISA temperature [K]; the pressure profile is unchanged.

    """
    t_isa = _T0 - _LAPSE * altitude
    pressure = _P0 * (t_isa / _T0) ** _EXP
    return pressure / (_R_AIR * (t_isa + temperature_offset))


@dataclasses.dataclass(frozen=True)
class WindParams:
    """
    Wind: steady part plus optional Dryden turbulence (off by default).

    Attributes
    ----------
    steady_ned : tuple of float
        Velocity of the air mass (where it blows to) [m/s; NED].
    turbulence : bool
        Add Dryden turbulence.
    sigma_u, sigma_v, sigma_w : float
        Turbulence RMS intensities [m/s], >= 0.
    length_u, length_v, length_w : float
        Scale lengths L_u, L_v, L_w of the MIL-HDBK-1797 forms [m], > 0.
    reference_airspeed : float
        Airspeed V fixing the filter time scales L/V [m/s], >= 1.
    seed : int
        Seed of the turbulence generator (numpy ``default_rng``).

    """

    steady_ned: tuple = (0.0, 0.0, 0.0)
    turbulence: bool = False
    sigma_u: float = 1.0
    sigma_v: float = 1.0
    sigma_w: float = 0.5
    length_u: float = 60.0
    length_v: float = 30.0
    length_w: float = 10.0
    reference_airspeed: float = 10.0
    seed: int = 0

    @classmethod
    def from_config(cls, mapping, section='wind'):
        """Build from a mapping; raises ConfigError naming any bad key."""
        check_keys(section, mapping, [f.name for f in dataclasses.fields(cls)])
        values = {}
        for key, value in mapping.items():
            if key == 'steady_ned':
                if not isinstance(value, (list, tuple)) or len(value) != 3:
                    raise ConfigError(f'{section}.steady_ned: expected 3 numbers [m/s; NED], '
                                      f'got {value!r}')
                value = tuple(check_number(section, f'steady_ned[{i}]', v, -100.0, 100.0)
                              for i, v in enumerate(value))
            elif key == 'turbulence':
                if not isinstance(value, bool):
                    raise ConfigError(f'{section}.turbulence: expected true or false, '
                                      f'got {value!r}')
            elif key == 'seed':
                value = check_number(section, key, value, 0.0)
                if not value.is_integer():
                    raise ConfigError(f'{section}.seed: expected a whole number, got {value!r}')
                value = int(value)
            elif key.startswith('sigma'):
                value = check_number(section, key, value, 0.0, 30.0)
            elif key.startswith('length'):
                value = check_number(section, key, value, 0.0, 5000.0, low_open=True)
            else:
                value = check_number(section, key, value, 1.0, 200.0)
            values[key] = value
        return cls(**values)


def _dryden_filter(kind, sigma, length, speed):
    """Return (A, B, C) of a unit-white-noise-driven Dryden filter with output RMS ``sigma``."""
    if kind == 'u':
        tau = length / speed
        a, b, c = np.array([[-1.0 / tau]]), np.array([[1.0]]), np.array([[1.0]])
    else:
        tau = 2.0 * length / speed
        lead = 2.0 * math.sqrt(3.0) * length / speed
        # (1 + lead s) / (1 + tau s)^2 in controllable canonical form.
        a = np.array([[0.0, 1.0], [-1.0 / tau ** 2, -2.0 / tau]])
        b = np.array([[0.0], [1.0 / tau ** 2]])
        c = np.array([[1.0, lead]])
    import scipy.linalg  # here: half a second to import, for turbulence only
    p = scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)
    var = (c @ p @ c.T).item()
    gain = sigma / math.sqrt(var)
    return a, b, c * gain, p


class DrydenTurbulence:
    """
    Seeded three-axis Dryden turbulence (see the module docstring).

    ``sample`` gives the current gust [m/s; along-wind, cross-wind, down]; ``advance(dt)`` moves
    it on by ``dt`` [s]. The same seed and the same sequence of steps give the same gusts.

    """

    _BLOCK = 4096  # normal deviates drawn per call to the generator (5 are used per step)

    def __init__(self, params: WindParams):
        speed = params.reference_airspeed
        self._filters = [
            _dryden_filter('u', params.sigma_u, params.length_u, speed),
            _dryden_filter('v', params.sigma_v, params.length_v, speed),
            _dryden_filter('w', params.sigma_w, params.length_w, speed),
        ]
        self._cu = float(self._filters[0][2][0, 0])
        self._cv = tuple(float(c) for c in self._filters[1][2][0])
        self._cw = tuple(float(c) for c in self._filters[2][2][0])
        self._seed = params.seed
        self._cache = {}
        self.reset()

    def reset(self):
        """Restart the sequence from the seed (stationary initial state)."""
        self._rng = np.random.default_rng(self._seed)
        states = []
        for _, _, _, p in self._filters:
            root = np.linalg.cholesky(p)
            states.extend((root @ self._rng.standard_normal(len(p))).tolist())
        self._x = states              # [u, v1, v2, w1, w2]
        self._noise = []
        self._update_sample()

    def _discrete(self, dt):
        """Return the exact discretisation for step ``dt`` as flat float tuples."""
        import scipy.linalg
        key = round(dt, 12)
        if key not in self._cache:
            mats = []
            for a, _, _, p in self._filters:
                phi = scipy.linalg.expm(a * dt)
                q = p - phi @ p @ phi.T
                w, v = np.linalg.eigh(0.5 * (q + q.T))
                root = v * np.sqrt(np.clip(w, 0.0, None))
                mats.append((tuple(phi.ravel().tolist()), tuple(root.ravel().tolist())))
            self._cache[key] = mats
        return self._cache[key]

    def _update_sample(self):
        u, v1, v2, w1, w2 = self._x
        self.sample = (self._cu * u, self._cv[0] * v1 + self._cv[1] * v2,
                       self._cw[0] * w1 + self._cw[1] * w2)

    def advance(self, dt):
        """Advance the turbulence by ``dt`` [s] and return the new sample."""
        if len(self._noise) < 5:
            self._noise = self._rng.standard_normal(self._BLOCK).tolist()
        noise = self._noise
        n0, n1, n2, n3, n4 = noise[-5:]
        del noise[-5:]
        (pu, ru), (pv, rv), (pw, rw) = self._discrete(dt)
        u, v1, v2, w1, w2 = self._x
        self._x = [
            pu[0] * u + ru[0] * n0,
            pv[0] * v1 + pv[1] * v2 + rv[0] * n1 + rv[1] * n2,
            pv[2] * v1 + pv[3] * v2 + rv[2] * n1 + rv[3] * n2,
            pw[0] * w1 + pw[1] * w2 + rw[0] * n3 + rw[1] * n4,
            pw[2] * w1 + pw[3] * w2 + rw[2] * n3 + rw[3] * n4,
        ]
        self._update_sample()
        return self.sample


class Wind:
    """
    Wind field seen by the helicopter: steady velocity plus optional Dryden turbulence.

    ``velocity_ned()`` is the current air-mass velocity [m/s; NED]; ``advance(dt)`` moves the
    turbulence on (the model calls it once per integration step, so gusts are held over a step).

    """

    def __init__(self, params: WindParams = WindParams()):
        self.params = params
        self.steady_ned = tuple(float(v) for v in params.steady_ned)
        north, east = self.steady_ned[0], self.steady_ned[1]
        heading = math.atan2(east, north) if math.hypot(north, east) > 1e-9 else 0.0
        self._c, self._s = math.cos(heading), math.sin(heading)
        self.turbulence = DrydenTurbulence(params) if params.turbulence else None

    def reset(self):
        """Restart the turbulence from its seed."""
        if self.turbulence is not None:
            self.turbulence.reset()

    def gust_ned(self):
        """Return the current turbulence velocity [m/s; NED] (zeros if turbulence is off)."""
        if self.turbulence is None:
            return (0.0, 0.0, 0.0)
        gu, gv, gw = self.turbulence.sample
        return (self._c * gu - self._s * gv, self._s * gu + self._c * gv, gw)

    def velocity_ned(self):
        """Return the current total air-mass velocity [m/s; NED]."""
        gn, ge, gd = self.gust_ned()
        sn, se, sd = self.steady_ned
        return (sn + gn, se + ge, sd + gd)

    def advance(self, dt):
        """Advance the turbulence by ``dt`` [s]."""
        if self.turbulence is not None:
            self.turbulence.advance(dt)
