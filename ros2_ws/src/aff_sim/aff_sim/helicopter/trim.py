"""
Trim, linearisation, modes and the autopilot's inversion model (ROS-free).

* ``trim``: Newton on (collective, pedal, lateral, longitudinal cyclic, roll, pitch) and the
  flapping (a1, b1) for straight and level flight at a ground speed along a heading, with zero
  rates. The steady wind is included, so the airspeed (ground velocity minus wind) sets the
  rotor state; turbulence is ignored.
* ``linearize``: central finite differences of the 14-state model
  [north, east, down, u, v, w, roll, pitch, yaw, p, q, r, a1, b1] (Euler angles replace the
  quaternion; the servos are bypassed: the inputs are the actuator positions).
* ``inversion_model``: docs/paper-notes.md §4.5. The flapping is made quasi-static
  (a1, b1 algebraic) and the diagonal of the rate block gives
  A_hat = diag(L_p, M_q, N_r) and B_hat = diag(L_lat, M_lon, N_ped); Z_dc = dw/dt per rad of
  collective.
"""

import dataclasses
import math

import numpy as np

from aff_common.frames import euler_rates, quat_from_euler, quat_to_dcm

from .model import A1, ACT, B1, DOWN, HelicopterModel, INPUT_NAMES, pack_state, POS, RATES, VEL

LINEAR_STATE_NAMES = ('north', 'east', 'down', 'u', 'v', 'w', 'roll', 'pitch', 'yaw',
                      'p', 'q', 'r', 'a1', 'b1')
"""State names of the linear model (units m, m/s, rad, rad/s; NED / body FRD)."""
# Its layout: the model's with Euler angles for the quaternion and without the servos.
_R_POS, _R_VEL, _R_EULER, _R_RATES, _R_A1, _R_B1 = (slice(0, 3), slice(3, 6), slice(6, 9),
                                                   slice(9, 12), 12, 13)

LINEAR_INPUT_NAMES = INPUT_NAMES
"""Input names of the linear model (collective [rad], cyclic [-1, 1], pedal [rad])."""

_EPS_STATE = np.array([1e-2, 1e-2, 1e-2, 1e-4, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5,
                       1e-5, 1e-5, 1e-5, 1e-6, 1e-6])
_EPS_INPUT = np.array([1e-5, 1e-5, 1e-5, 1e-5])


class TrimError(RuntimeError):
    """The trim solver did not converge."""


@dataclasses.dataclass(frozen=True)
class TrimResult:
    """
    A trim point.

    Attributes
    ----------
    speed : float
        Ground speed [m/s] along ``heading``.
    heading : float
        [rad, from North, clockwise].
    controls : ndarray, shape (4,)
        Collective [rad], lateral and longitudinal cyclic [-1, 1], pedal [rad].
    roll, pitch, yaw : float
        Attitude, ZYX Euler [rad].
    a1, b1 : float
        Tip-path-plane tilts [rad].
    state : ndarray, shape (19,)
        Full model state at the trim (servos at the controls).
    airspeed_body : tuple of float
        Air-relative velocity [m/s; FRD].
    thrust_main, thrust_tail : float
        [N].
    torque_main, torque_tail : float
        [N m].
    power_main, power_tail, power : float
        [W].
    ct_main, inflow_main : float
        Main-rotor thrust coefficient and inflow ratio [-].
    residual : float
        Max |d/dt| of velocity, rates and flapping at the solution [SI].
    within_limits : bool
        True if every control is inside its actuator range.
    iterations : int
        Newton iterations used.

    """

    speed: float
    heading: float
    controls: np.ndarray
    roll: float
    pitch: float
    yaw: float
    a1: float
    b1: float
    state: np.ndarray
    airspeed_body: tuple
    thrust_main: float
    thrust_tail: float
    torque_main: float
    torque_tail: float
    power_main: float
    power_tail: float
    power: float
    ct_main: float
    inflow_main: float
    residual: float
    within_limits: bool
    iterations: int

    def as_dict(self):
        """Return a JSON-friendly dict in SI units (angles in rad)."""
        out = dataclasses.asdict(self)
        for key, value in out.items():
            if isinstance(value, np.ndarray):
                out[key] = value.tolist()
            elif isinstance(value, tuple):
                out[key] = list(value)
        out['controls'] = dict(zip(INPUT_NAMES, self.controls.tolist()))
        return out


def _trim_state(speed, heading, altitude, z):
    """Return the full state for trim unknowns ``z`` (col, ped, lat, lon, roll, pitch, a1, b1)."""
    col, ped, lat, lon, roll, pitch, a1, b1 = z
    quat = quat_from_euler(roll, pitch, heading)
    v_ned = np.array([speed * math.cos(heading), speed * math.sin(heading), 0.0])
    v_body = quat_to_dcm(quat).T @ v_ned
    return pack_state(position_ned=(0.0, 0.0, -altitude), velocity_body=v_body,
                      quaternion=quat, a1=a1, b1=b1,
                      actuators=[col, lat, lon, ped])


def trim(model: HelicopterModel, speed=0.0, heading=0.0, tol=1e-9, max_iter=50, *,
         altitude=0.0):
    """
    Trim for straight and level flight (hover at ``speed = 0``).

    Parameters
    ----------
    model : HelicopterModel
        The plant (its steady wind is included).
    speed : float
        Ground speed along the heading [m/s], >= 0.
    heading : float
        [rad, from North, clockwise].
    tol : float
        Convergence bound on the accelerations [m/s^2, rad/s^2, rad/s].
    max_iter : int
        Newton iteration limit.
    altitude : float
        Keyword only. Height above the NED origin [m] (sets the density; the trim state is at
        north = east = 0, down = -altitude).

    Returns
    -------
    TrimResult

    Raises
    ------
    TrimError
        If Newton does not converge (the message gives the residual).

    """
    if not (math.isfinite(speed) and speed >= 0.0):
        raise ValueError(f'trim: speed must be a finite number >= 0 [m/s], got {speed!r}')
    wind = model.steady_wind_ned()
    derivs = model._deriv
    if not math.isfinite(altitude):
        raise ValueError(f'trim: altitude must be finite [m], got {altitude!r}')
    rho = model.density(-altitude)
    idx = np.r_[VEL, RATES, A1, B1]  # the states trim makes steady

    def residual(z):
        x = _trim_state(speed, heading, altitude, z)
        u = x[ACT].tolist()
        return np.array(derivs(x.tolist(), u, wind, rho))[idx]

    # Start from momentum-theory-ish guesses: hover collective and pedal of a typical rotor.
    z = np.array([0.12, 0.15, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    scale = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    f = residual(z)
    it = 0
    for it in range(1, max_iter + 1):
        jac = np.empty((8, 8))
        for j in range(8):
            dz = np.zeros(8)
            dz[j] = 1e-6 * scale[j]
            jac[:, j] = (residual(z + dz) - residual(z - dz)) / (2.0 * dz[j])
        try:
            step = np.linalg.solve(jac, -f)
        except np.linalg.LinAlgError:
            # A saturated quantity (thrust clip, stall cap) flattens a direction: least squares.
            step = np.linalg.lstsq(jac, -f, rcond=None)[0]
        if not np.all(np.isfinite(step)):
            raise TrimError(f'trim: no convergence at speed {speed} m/s (non-finite Newton '
                            'step; is the thrust saturated?)')
        # Backtracking line search on the residual norm; limit big attitude/control moves.
        step *= min(1.0, 0.3 / max(np.max(np.abs(step)), 1e-300))
        alpha, norm0 = 1.0, np.linalg.norm(f)
        while True:
            z_new = z + alpha * step
            f_new = residual(z_new)
            if np.linalg.norm(f_new) < norm0 or alpha < 1e-3:
                break
            alpha *= 0.5
        z, f = z_new, f_new
        if np.max(np.abs(f)) < tol:
            break
    else:
        raise TrimError(f'trim: no convergence at speed {speed} m/s after {max_iter} '
                        f'iterations (max residual {np.max(np.abs(f)):.3g})')
    x = _trim_state(speed, heading, altitude, z)
    out = model.outputs(x, wind=wind)
    controls = x[ACT].copy()
    act = model.params.actuators
    within = all(lo - 1e-12 <= c <= hi + 1e-12 for c, lo, hi in zip(controls, act.lower,
                                                                     act.upper))
    return TrimResult(
        speed=float(speed), heading=float(heading), controls=controls,
        roll=float(z[4]), pitch=float(z[5]), yaw=float(heading), a1=float(z[6]), b1=float(z[7]),
        state=x, airspeed_body=tuple(out['airspeed_body']),
        thrust_main=out['thrust_main'], thrust_tail=out['thrust_tail'],
        torque_main=out['torque_main'], torque_tail=out['torque_tail'],
        power_main=out['power_main'], power_tail=out['power_tail'], power=out['power'],
        ct_main=out['ct_main'], inflow_main=out['inflow_main'],
        residual=float(np.max(np.abs(f))), within_limits=within, iterations=it)


def _reduced_derivatives(model, xr, ur, wind):
    """Return d/dt of the 14-state Euler-angle model at (xr, ur)."""
    roll, pitch, yaw = xr[_R_EULER]
    x = pack_state(position_ned=xr[_R_POS], velocity_body=xr[_R_VEL],
                   quaternion=quat_from_euler(roll, pitch, yaw), rates_body=xr[_R_RATES],
                   a1=xr[_R_A1], b1=xr[_R_B1], actuators=ur)
    d = model._deriv(x.tolist(), list(ur), wind, model.density(x[DOWN]))
    return np.array(d[POS] + d[VEL] + [float(v) for v in euler_rates(roll, pitch, xr[_R_RATES])]
                    + d[RATES] + [d[A1], d[B1]])


def linearize(model: HelicopterModel, trim_result: TrimResult):
    """
    Linearise the model at a trim point by central finite differences.

    Returns
    -------
    A : ndarray, shape (14, 14)
        d(xdot)/dx for the states ``LINEAR_STATE_NAMES``.
    B : ndarray, shape (14, 4)
        d(xdot)/du for the inputs ``LINEAR_INPUT_NAMES`` (actuator positions).
    state_names, input_names : tuple of str

    """
    x = trim_result.state
    xr0 = np.concatenate([x[POS], x[VEL], [trim_result.roll, trim_result.pitch, trim_result.yaw],
                          x[RATES], [x[A1], x[B1]]])
    ur0 = x[ACT].copy()
    wind = model.steady_wind_ned()
    n, m = len(xr0), len(ur0)
    a = np.empty((n, n))
    b = np.empty((n, m))
    for j in range(n):
        d = np.zeros(n)
        d[j] = _EPS_STATE[j]
        a[:, j] = (_reduced_derivatives(model, xr0 + d, ur0, wind)
                   - _reduced_derivatives(model, xr0 - d, ur0, wind)) / (2.0 * d[j])
    for j in range(m):
        d = np.zeros(m)
        d[j] = _EPS_INPUT[j]
        b[:, j] = (_reduced_derivatives(model, xr0, ur0 + d, wind)
                   - _reduced_derivatives(model, xr0, ur0 - d, wind)) / (2.0 * d[j])
    return a, b, LINEAR_STATE_NAMES, LINEAR_INPUT_NAMES


@dataclasses.dataclass(frozen=True)
class Mode:
    """
    One mode of a linear model.

    Attributes
    ----------
    eigenvalue : complex
        [1/s].
    frequency : float
        Natural frequency |lambda| [rad/s].
    damping : float
        -Re(lambda)/|lambda| [-] (1 or -1 for real modes; nan at lambda = 0).
    dominant : tuple of str
        The state names with the largest eigenvector components (scaled per unit).

    """

    eigenvalue: complex
    frequency: float
    damping: float
    dominant: tuple

    def as_dict(self):
        """Return a JSON-friendly dict (``damping`` None where it is undefined)."""
        return {'real': self.eigenvalue.real, 'imag': self.eigenvalue.imag,
                'frequency': self.frequency,
                'damping': None if math.isnan(self.damping) else self.damping,
                'dominant': list(self.dominant)}


def modes(a, state_names=LINEAR_STATE_NAMES, n_dominant=2, zero_tol=1e-7):
    """
    Return the modes of ``a`` (one per complex pair, upper half-plane), fastest first.

    Parameters
    ----------
    a : ndarray, shape (n, n)
        State matrix.
    state_names : sequence of str
        Names for the ``dominant`` field.
    n_dominant : int
        How many state names to list per mode.
    zero_tol : float
        |lambda| below which a root counts as zero (damping nan).

    """
    values, vectors = np.linalg.eig(a)
    out = []
    for k, lam in enumerate(values):
        if lam.imag < -1e-9:
            continue
        wn = abs(lam)
        zeta = -lam.real / wn if wn > zero_tol else math.nan
        vec = np.abs(vectors[:, k])
        if len(vec) > 3 and wn > zero_tol:
            vec[:3] = 0.0  # positions only integrate: name the states that drive the mode
        order = np.argsort(-vec)[:n_dominant]
        out.append(Mode(complex(lam), float(wn), float(zeta),
                        tuple(state_names[i] for i in order)))
    out.sort(key=lambda mode: -mode.frequency)
    return out


@dataclasses.dataclass(frozen=True)
class InversionModel:
    """
    Approximate inversion model for the autopilot (docs/paper-notes.md §4.5).

    Attributes
    ----------
    a_hat : ndarray, shape (3, 3)
        diag(L_p, M_q, N_r) [1/s], quasi-static flapping.
    b_hat : ndarray, shape (3, 3)
        diag(L_lat [rad/s^2 per unit stick], M_lon [rad/s^2 per unit stick, < 0: forward stick
        pitches nose down], N_ped [rad/s^2 per rad of tail-rotor pitch]).
    z_dc : float
        Z_delta_c = d(w dot)/d(collective) [m/s^2 per rad], < 0.
    trim_controls : ndarray, shape (4,)
        Collective [rad], lateral, longitudinal [-1, 1], pedal [rad] at the trim.
    a_qs, b_qs : ndarray
        The full quasi-static (12-state, flapping eliminated) matrices the diagonals come from,
        states ``LINEAR_STATE_NAMES[:12]``.

    """

    a_hat: np.ndarray
    b_hat: np.ndarray
    z_dc: float
    trim_controls: np.ndarray
    a_qs: np.ndarray
    b_qs: np.ndarray


def quasi_static(a, b, n_fast=2):
    """
    Eliminate the last ``n_fast`` states (set their derivatives to 0) from (A, B).

    Returns (A_s, B_s) of the remaining states.
    """
    s = a.shape[0] - n_fast
    a_ff_inv = np.linalg.inv(a[s:, s:])
    a_s = a[:s, :s] - a[:s, s:] @ a_ff_inv @ a[s:, :s]
    b_s = b[:s] - a[:s, s:] @ a_ff_inv @ b[s:]
    return a_s, b_s


def inversion_model(model: HelicopterModel, trim_result: TrimResult):
    """Return the :class:`InversionModel` at a trim point (normally hover)."""
    a, b, _, _ = linearize(model, trim_result)
    a_s, b_s = quasi_static(a, b)
    rates = [9, 10, 11]
    a_hat = np.diag([a_s[i, i] for i in rates])
    b_hat = np.diag([b_s[9, 1], b_s[10, 2], b_s[11, 3]])
    return InversionModel(a_hat=a_hat, b_hat=b_hat, z_dc=float(b_s[5, 0]),
                          trim_controls=trim_result.controls.copy(), a_qs=a_s, b_qs=b_s)

