"""
Nonlinear 6-DOF helicopter model, Gavrilets type (docs/paper-notes.md §5.2-5.5, §5.9); SI, no ROS.

Frames: position and world velocities NED; body axes FRD with the origin at the CG; the attitude
quaternion ``[w, x, y, z]`` rotates body to NED (``aff_common.frames`` conventions).

State vector ``x`` (``N_STATES = 19``; index constants below; ``unpack_state``/``pack_state``;
``vehicle_state`` gives the rigid body as the cores' VehicleState):

====  ==========  ===============================================================
0-2   position    [m; NED]
3-5   velocity    u, v, w [m/s; body FRD], relative to the ground
6-9   quaternion  [w, x, y, z], body -> NED (renormalised every step)
10-12 rates       p, q, r [rad/s; body FRD]
13    a1          longitudinal TPP tilt [rad], > 0 tilts the disc aft
14    b1          lateral TPP tilt [rad], > 0 tilts the disc right
15-18 actuators   servo positions, same channels and units as the command
====  ==========  ===============================================================

Command / input vector ``u`` (``N_INPUTS = 4``):

0. collective: main-rotor blade pitch theta_0 [rad]; more collective climbs.
1. lateral cyclic: normalised stick [-1, 1]; > 0 tilts the disc right (rolls right).
2. longitudinal cyclic: normalised stick [-1, 1]; > 0 is forward stick: it tilts the disc
   forward (a1 = -A_lon delta_lon), pitching nose down and accelerating forward.
3. pedal: tail-rotor blade pitch [rad]; > 0 increases the anti-torque thrust (nose right for a
   ``cw`` main rotor).

TPP tilt per unit stick is ``main_rotor.lon_gain`` / ``lat_gain`` [rad]. The rotor speed is held
by an ideal governor. Main and tail rotor thrust and inflow come from the momentum/blade-element
iteration (Newton, warm-started from the previous solution, converged to 1e-12). The horizontal
stabiliser and fins are not in the main-rotor wake; there is no ground contact.
"""

import collections
import dataclasses
import math

import numpy as np

from aff_common.frames import quat_from_euler, quat_to_dcm, quat_to_euler
from aff_common.state import VehicleState
from aff_common.units import G0

from .atmosphere import isa_density, Wind, WindParams
from .params import HelicopterParams

N_STATES = 19
N_INPUTS = 4
POS = slice(0, 3)
DOWN = 2
VEL = slice(3, 6)
QUAT = slice(6, 10)
RATES = slice(10, 13)
A1, B1 = 13, 14
ACT = slice(15, 19)
STATE_NAMES = ('north', 'east', 'down', 'u', 'v', 'w', 'qw', 'qx', 'qy', 'qz', 'p', 'q', 'r',
               'a1', 'b1', 'collective', 'lateral_cyclic', 'longitudinal_cyclic', 'pedal')
INPUT_NAMES = ('collective', 'lateral_cyclic', 'longitudinal_cyclic', 'pedal')

STEP_MAX = 0.002
"""Largest internal RK4 step [s] (500 Hz)."""

MAX_RATE = 50.0
"""Body rate beyond which the state is declared divergent [rad/s]."""

MAX_SPEED = 150.0
"""Speed beyond which the state is declared divergent [m/s]."""

MAX_FLAP = 1.0
"""Flapping angle beyond which the state is declared divergent [rad]."""

_INFLOW_GUARD = 0.01   # lower bound of sqrt(mu^2 + (lambda - mu_z)^2): vortex-ring guard [-]
# Newton on the inflow stops once a step is below the tolerance; convergence is quadratic
# (error after a step s is ~ 10 s^2 here), so 1e-7 leaves ~1e-13 (trim, linearisation) and the
# integrator's 1e-5 leaves ~1e-9 in lambda0 (1e-8 relative thrust), which usually needs a
# single Newton step from the previous solution: over 5 s of stick inputs this moves the state
# by < 1e-7, below the RK4 truncation error at 2 ms (2e-7 against 1 ms), for 7 % less CPU.
_INFLOW_TOL = 1e-7
_INFLOW_TOL_STEP = 1e-5
_INFLOW_MAX_STEP = 0.05


class DivergenceError(RuntimeError):
    """
    The integrated state became non-finite or physically absurd.

    Attributes
    ----------
    state : ndarray
        The offending state vector (layout of this module).
    reason : str
        What tripped the check.

    """

    def __init__(self, reason, state):
        self.reason = reason
        self.state = np.array(state, dtype=float)
        super().__init__(f'helicopter state diverged ({reason}): {state_summary(self.state)}')


def state_summary(x):
    """Return a one-line human summary of a state vector (degrees for angles)."""
    x = np.asarray(x, dtype=float)
    try:
        q = x[QUAT] / np.linalg.norm(x[QUAT])
        att = np.degrees(quat_to_euler(q))
    except (FloatingPointError, ValueError):
        att = (math.nan,) * 3
    fmt = lambda v: '[' + ', '.join(f'{c:.3g}' for c in v) + ']'  # noqa: E731
    return (f'pos_ned={fmt(x[POS])} m, vel_body={fmt(x[VEL])} m/s, '
            f'rpy={fmt(att)} deg, rates={fmt(x[RATES])} rad/s, '
            f'a1,b1={fmt(np.degrees(x[A1:B1 + 1]))} deg, actuators={fmt(x[ACT])}')


@dataclasses.dataclass(frozen=True)
class HelicopterState:
    """
    Named view of a state vector.

    Attributes
    ----------
    position_ned : ndarray, shape (3,)
        [m; NED].
    velocity_body : ndarray, shape (3,)
        Ground-relative velocity [m/s; body FRD].
    quaternion : ndarray, shape (4,)
        [w, x, y, z], body -> NED.
    rates_body : ndarray, shape (3,)
        p, q, r [rad/s; body FRD].
    a1, b1 : float
        Tip-path-plane tilts [rad] (a1 > 0 aft, b1 > 0 right).
    actuators : ndarray, shape (4,)
        Servo positions (collective [rad], lateral [-1, 1], longitudinal [-1, 1], pedal [rad]).

    """

    position_ned: np.ndarray
    velocity_body: np.ndarray
    quaternion: np.ndarray
    rates_body: np.ndarray
    a1: float
    b1: float
    actuators: np.ndarray


def unpack_state(x):
    """Return the :class:`HelicopterState` view of state vector ``x``."""
    x = np.asarray(x, dtype=float)
    return HelicopterState(x[POS].copy(), x[VEL].copy(), x[QUAT].copy(), x[RATES].copy(),
                           float(x[A1]), float(x[B1]), x[ACT].copy())


def pack_state(position_ned=(0.0, 0.0, 0.0), velocity_body=(0.0, 0.0, 0.0),
               quaternion=(1.0, 0.0, 0.0, 0.0), rates_body=(0.0, 0.0, 0.0), a1=0.0, b1=0.0,
               actuators=(0.0, 0.0, 0.0, 0.0)):
    """Return a state vector from named parts (units and frames as in :class:`HelicopterState`)."""
    return np.concatenate([position_ned, velocity_body, quaternion, rates_body, [a1, b1],
                           actuators]).astype(float)


def state_from_euler(roll, pitch, yaw, **parts):
    """Return a state vector with the attitude given as ZYX Euler angles [rad]."""
    return pack_state(quaternion=quat_from_euler(roll, pitch, yaw), **parts)


def vehicle_state(x):
    """Return the rigid-body :class:`aff_common.state.VehicleState` of state vector ``x``."""
    q = x[QUAT]
    return VehicleState(x[POS], quat_to_dcm(q) @ x[VEL], q, x[RATES])


def _inflow(theta_term, k, mu2, muz, eta, ct_max, lam, tol):
    """
    Solve the momentum/blade-element inflow; return (C_T, lambda0).

    C_T = k (theta_term + (mu_z - lambda0)/2), clipped to +-ct_max, and
    lambda0 = C_T / (2 eta sqrt(mu^2 + (lambda0 - mu_z)^2)) (denominator kept >= a guard),
    by Newton from the warm start ``lam``, stopping after a step smaller than ``tol``.
    """
    two_eta = 2.0 * eta
    ct = 0.0
    for _ in range(30):
        ct = k * (theta_term + 0.5 * (muz - lam))
        dct = -0.5 * k
        if ct > ct_max:
            ct, dct = ct_max, 0.0
        elif ct < -ct_max:
            ct, dct = -ct_max, 0.0
        d = lam - muz
        den = math.sqrt(mu2 + d * d)
        if den < _INFLOW_GUARD:
            den, dden = _INFLOW_GUARD, 0.0
        else:
            dden = d / den
        g = lam - ct / (two_eta * den)
        dg = 1.0 - (dct * den - ct * dden) / (two_eta * den * den)
        step = g / dg if dg > 0.1 else g  # guard against a flat/negative slope
        if step > _INFLOW_MAX_STEP:
            step = _INFLOW_MAX_STEP
        elif step < -_INFLOW_MAX_STEP:
            step = -_INFLOW_MAX_STEP
        lam -= step
        if -tol < step < tol:
            break
    # Thrust consistent with the final inflow (not the one before the last Newton step).
    ct = k * (theta_term + 0.5 * (muz - lam))
    if ct > ct_max:
        ct = ct_max
    elif ct < -ct_max:
        ct = -ct_max
    return ct, lam


class HelicopterModel:
    """
    The helicopter plant: ``derivatives(t, x, u)`` and a fixed-step RK4 ``step(x, u_cmd, dt)``.

    Parameters
    ----------
    params : HelicopterParams
        Parameter set (``load_params``).
    wind : Wind or WindParams, optional
        Wind field (a ``WindParams`` is wrapped in a ``Wind``); ``None`` is calm air.
    aerodynamics : bool
        Keyword only. ``False`` switches off every rotor, fuselage and fin force and moment
        (pure rigid body plus gravity), for invariant tests.
    gravity : bool
        Keyword only. ``False`` switches off gravity.

    Attributes
    ----------
    command_faults : collections.Counter
        Counts of rejected commands: ``nonfinite`` (NaN/Inf, replaced by the current servo
        position so the servo holds) and ``clipped`` (outside the position limits), per channel
        as ``'<kind>:<channel>'`` and in total as ``'<kind>'``.

    """

    def __init__(self, params: HelicopterParams, wind: Wind = None, *, aerodynamics=True,
                 gravity=True):
        self.params = params
        self.wind = Wind(wind) if isinstance(wind, WindParams) else wind
        self.aerodynamics = bool(aerodynamics)
        self.gravity = G0 if gravity else 0.0
        self.command_faults = collections.Counter()
        self._lam_mr = 0.05
        self._lam_tr = 0.05
        mr, tr = params.main_rotor, params.tail_rotor
        self._rot_dir = 1.0 if mr.rotation == 'cw' else -1.0
        act = params.actuators
        self._lower = act.lower
        self._upper = act.upper
        self._rates = act.rates
        omega_r = mr.omega * mr.radius
        omega_tr = mr.omega * tr.gear_ratio
        omega_r_tr = omega_tr * tr.radius
        area, area_tr = math.pi * mr.radius ** 2, math.pi * tr.radius ** 2
        sigma, sigma_tr = mr.solidity, tr.solidity
        self._omega_tr = omega_tr
        b = params.body
        fus, vf, ht = params.fuselage, params.vertical_fin, params.horizontal_fin
        # Everything the hot path needs, as one tuple of floats (one unpack per call).
        self._const = (
            b.mass, b.ixx, b.iyy, b.izz,
            omega_r, area * omega_r ** 2, area * omega_r ** 2 * mr.radius,
            0.5 * mr.lift_slope * sigma, mr.lift_slope * sigma, mr.twist,
            mr.wake_factor, mr.ct_max, mr.induced_power_factor, mr.cd0 * sigma / 8.0,
            mr.hub_height, mr.hub_x, mr.hub_stiffness, 1.0 / mr.flap_time_constant,
            mr.lon_gain, mr.lat_gain, mr.speed_flap_gain, self._rot_dir,
            omega_r_tr, area_tr * omega_r_tr ** 2, area_tr * omega_r_tr ** 2 * tr.radius,
            0.5 * tr.lift_slope * sigma_tr, tr.wake_factor, tr.ct_max,
            tr.induced_power_factor, tr.cd0 * sigma_tr / 8.0, tr.arm, tr.height, tr.blockage,
            0.5 * fus.area_x, 0.5 * fus.area_y, 0.5 * fus.area_z,
            0.5 * vf.area, vf.lift_slope, vf.arm, vf.height, vf.wash_fraction,
            0.5 * ht.area, ht.lift_slope, ht.arm,
            1.0 / act.time_constant,
        )

    # ------------------------------------------------------------------ helpers
    def density(self, down):
        """Return the ISA density [kg/m^3] at NED down coordinate ``down`` [m]."""
        atm = self.params.atmosphere
        return isa_density(atm.origin_altitude - down, atm.temperature_offset)

    def wind_ned(self):
        """Return the current air-mass velocity [m/s; NED] (zeros in calm air)."""
        return self.wind.velocity_ned() if self.wind is not None else (0.0, 0.0, 0.0)

    def steady_wind_ned(self):
        """Return the steady part of the wind [m/s; NED]."""
        return self.wind.steady_ned if self.wind is not None else (0.0, 0.0, 0.0)

    # ------------------------------------------------------------------ physics
    def _deriv(self, x, u, wind, rho, aux=None, k=None, c=0.0, tol=_INFLOW_TOL):
        """
        Return dx/dt as a list (the hot path: scalar math only, as the profile asks).

        ``x``, ``u`` and ``wind`` [m/s; NED] are sequences of floats; ``rho`` is the air density
        [kg/m^3] (``step`` evaluates it once per 2 ms step; the altitude change over a step
        changes it by < 1e-7). With ``k`` given, the derivative is taken at ``x + c k`` (an RK4
        stage; fusing it here saves building the stage list). ``tol`` is the inflow Newton
        tolerance (module constants).
        """
        (m, ixx, iyy, izz,
         omr, k_thrust, k_torque, k_ct, a_sigma, twist,
         eta, ct_max, kap, cq0, h_mr, x_hub, k_beta, inv_tau, a_lon, b_lat, k_mu, rot_dir,
         omr_t, k_thrust_t, k_torque_t, k_ct_t, eta_t, ct_max_t, kap_t, cq0_t,
         l_tr, h_tr, f_t,
         hs_x, hs_y, hs_z,
         hs_vf, cla_vf, l_vf, h_vf, eps_vf,
         hs_ht, cla_ht, l_ht,
         inv_tau_s) = self._const
        (_, _, _, ub, vb, wb, qw, qx, qy, qz, p, q, r, a1, b1,
         d_col, d_lat, d_lon, d_ped) = x
        if k is not None:
            (_, _, _, k_ub, k_vb, k_wb, k_qw, k_qx, k_qy, k_qz, k_p, k_q, k_r, k_a1, k_b1,
             k_col, k_lat, k_lon, k_ped) = k
            ub += c * k_ub
            vb += c * k_vb
            wb += c * k_wb
            qw += c * k_qw
            qx += c * k_qx
            qy += c * k_qy
            qz += c * k_qz
            p += c * k_p
            q += c * k_q
            r += c * k_r
            a1 += c * k_a1
            b1 += c * k_b1
            d_col += c * k_col
            d_lat += c * k_lat
            d_lon += c * k_lon
            d_ped += c * k_ped

        # Body -> NED rotation (scalar form of aff_common.frames.quat_to_dcm, for speed).
        c00 = 1.0 - 2.0 * (qy * qy + qz * qz)
        c01 = 2.0 * (qx * qy - qw * qz)
        c02 = 2.0 * (qx * qz + qw * qy)
        c10 = 2.0 * (qx * qy + qw * qz)
        c11 = 1.0 - 2.0 * (qx * qx + qz * qz)
        c12 = 2.0 * (qy * qz - qw * qx)
        c20 = 2.0 * (qx * qz - qw * qy)
        c21 = 2.0 * (qy * qz + qw * qx)
        c22 = 1.0 - 2.0 * (qx * qx + qy * qy)

        fx = fy = fz = mx = my = mz = 0.0
        da1 = -q - a1 * inv_tau
        db1 = -p - b1 * inv_tau
        if self.aerodynamics:
            wn, we, wd = wind
            # Air-relative velocity at the CG [m/s; FRD].
            if wn or we or wd:
                ua = ub - (c00 * wn + c10 * we + c20 * wd)
                va = vb - (c01 * wn + c11 * we + c21 * wd)
                wa = wb - (c02 * wn + c12 * we + c22 * wd)
            else:
                ua, va, wa = ub, vb, wb

            # Main rotor: thrust and inflow.
            mux, muy = ua / omr, va / omr
            mu2 = mux * mux + muy * muy
            muz = wa / omr
            theta_term = d_col * (1.0 / 3.0 + 0.5 * mu2) + twist * (0.25 + 0.25 * mu2)
            ct, lam = _inflow(theta_term, k_ct, mu2, muz, eta, ct_max, self._lam_mr, tol)
            self._lam_mr = lam
            thrust = ct * rho * k_thrust
            cq = ct * (kap * lam - muz) + cq0 * (1.0 + 7.0 / 3.0 * mu2)
            torque = cq * rho * k_torque
            # Flapping (first-order TPP, stabiliser bar lumped): speed and heave coupling.
            mu = math.sqrt(mu2)
            da1dmu = 2.0 * k_mu * (4.0 / 3.0 * d_col - lam)
            da1dmuz = k_mu * 16.0 * mu2 / ((1.0 - 0.5 * mu2) * (8.0 * mu + a_sigma))
            if ua < 0.0:
                da1dmuz = -da1dmuz
            da1 += inv_tau * (da1dmu * mux + da1dmuz * muz - a_lon * d_lon)
            db1 += inv_tau * (-da1dmu * muy + b_lat * d_lat)
            # Rotor forces; moments from the hub spring and the thrust offset (r_hub x F).
            fxm, fym, fzm = -thrust * a1, thrust * b1, -thrust
            fx, fy, fz = fxm, fym, fzm
            mx = k_beta * b1 + h_mr * fym
            my = k_beta * a1 - h_mr * fxm - x_hub * fzm
            mz = x_hub * fym - rot_dir * torque

            # Tail rotor at (-l_tr, 0, -h_tr); thrust along rot_dir * (-y).
            v_loc = va - r * l_tr + p * h_tr
            u_loc = ua - q * h_tr
            w_loc = wa + q * l_tr
            t_dir = -rot_dir
            mu2_t = (u_loc * u_loc + w_loc * w_loc) / (omr_t * omr_t)
            muz_t = -t_dir * v_loc / omr_t     # moving along the thrust is a climb
            ct_t, lam_t = _inflow(d_ped * (1.0 / 3.0 + 0.5 * mu2_t), k_ct_t, mu2_t, muz_t,
                                  eta_t, ct_max_t, self._lam_tr, tol)
            self._lam_tr = lam_t
            thrust_t = ct_t * rho * k_thrust_t * f_t
            torque_t = (ct_t * (kap_t * lam_t - muz_t) + cq0_t * (1.0 + 7.0 / 3.0 * mu2_t)) \
                * rho * k_torque_t
            fy_t = t_dir * thrust_t
            fy += fy_t
            mx += h_tr * fy_t
            mz -= l_tr * fy_t

            # Fuselage drag at the CG, with the main-rotor downwash (hover download).
            vi = lam * omr
            wd_fus = wa - vi
            v_inf = math.sqrt(ua * ua + va * va + wd_fus * wd_fus)
            fx -= hs_x * rho * ua * v_inf
            fy -= hs_y * rho * va * v_inf
            fz -= hs_z * rho * wd_fus * v_inf

            # Vertical fin at (-l_vf, 0, -h_vf), partly in the tail-rotor wash.
            if hs_vf > 0.0:
                u_f = ua - q * h_vf
                w_f = wa + q * l_vf
                v_f = va - r * l_vf + p * h_vf - t_dir * eps_vf * lam_t * omr_t
                v_inf_f2 = u_f * u_f + w_f * w_f
                y_vf = -hs_vf * rho * (cla_vf * math.sqrt(v_inf_f2) + abs(v_f)) * v_f
                cap = hs_vf * rho * (v_inf_f2 + v_f * v_f)
                if y_vf > cap:  # stall: the fin force cannot exceed its flat-plate drag
                    y_vf = cap
                elif y_vf < -cap:
                    y_vf = -cap
                fy += y_vf
                mx += h_vf * y_vf
                mz -= l_vf * y_vf

            # Horizontal stabiliser at (-l_ht, 0, 0).
            if hs_ht > 0.0:
                w_h = wa + q * l_ht
                z_ht = -hs_ht * rho * (cla_ht * abs(ua) + abs(w_h)) * w_h
                cap = hs_ht * rho * (ua * ua + w_h * w_h)
                if z_ht > cap:
                    z_ht = cap
                elif z_ht < -cap:
                    z_ht = -cap
                fz += z_ht
                my += l_ht * z_ht

            if aux is not None:
                aux.update(
                    density=rho, airspeed_body=(ua, va, wa), ct_main=ct, inflow_main=lam,
                    induced_velocity_main=vi, thrust_main=thrust, torque_main=torque,
                    power_main=torque * omr / self.params.main_rotor.radius,
                    ct_tail=ct_t, inflow_tail=lam_t, thrust_tail=thrust_t,
                    torque_tail=torque_t, power_tail=torque_t * self._omega_tr,
                    fuselage_force=(-hs_x * rho * ua * v_inf, -hs_y * rho * va * v_inf,
                                    -hs_z * rho * wd_fus * v_inf),
                    force_body=(fx, fy, fz), moment_body=(mx, my, mz))

        g = self.gravity
        du = fx / m - (q * wb - r * vb) + g * c20
        dv = fy / m - (r * ub - p * wb) + g * c21
        dw = fz / m - (p * vb - q * ub) + g * c22
        dp = (mx - q * r * (izz - iyy)) / ixx
        dq = (my - r * p * (ixx - izz)) / iyy
        dr = (mz - p * q * (iyy - ixx)) / izz

        # Servos: first-order lag with rate limits (commands are already within limits).
        u_col, u_lat, u_lon, u_ped = u
        r_col, r_cyc, r_ped = self._rates[0], self._rates[1], self._rates[3]
        s_col = (u_col - d_col) * inv_tau_s
        s_col = r_col if s_col > r_col else (-r_col if s_col < -r_col else s_col)
        s_lat = (u_lat - d_lat) * inv_tau_s
        s_lat = r_cyc if s_lat > r_cyc else (-r_cyc if s_lat < -r_cyc else s_lat)
        s_lon = (u_lon - d_lon) * inv_tau_s
        s_lon = r_cyc if s_lon > r_cyc else (-r_cyc if s_lon < -r_cyc else s_lon)
        s_ped = (u_ped - d_ped) * inv_tau_s
        s_ped = r_ped if s_ped > r_ped else (-r_ped if s_ped < -r_ped else s_ped)

        return [
            c00 * ub + c01 * vb + c02 * wb,
            c10 * ub + c11 * vb + c12 * wb,
            c20 * ub + c21 * vb + c22 * wb,
            du, dv, dw,
            0.5 * (-qx * p - qy * q - qz * r),
            0.5 * (qw * p + qy * r - qz * q),
            0.5 * (qw * q - qx * r + qz * p),
            0.5 * (qw * r + qx * q - qy * p),
            dp, dq, dr, da1, db1,
            s_col, s_lat, s_lon, s_ped,
        ]

    def derivatives(self, t, x, u):
        """
        Return dx/dt of the state vector.

        Parameters
        ----------
        t : float
            Time [s] (the model is time-invariant; the wind is its current sample).
        x : array_like, shape (19,)
            State (module docstring layout).
        u : array_like, shape (4,)
            Actuator commands (module docstring units), assumed finite and within limits;
            ``step`` enforces that.

        Returns
        -------
        ndarray, shape (19,)

        """
        del t
        xs = np.asarray(x, dtype=float).tolist()
        return np.array(self._deriv(xs, np.asarray(u, dtype=float).tolist(), self.wind_ned(),
                                    self.density(xs[DOWN])))

    def outputs(self, x, u=None, wind=None):
        """
        Return rotor and aerodynamic outputs at state ``x`` as a dict.

        Keys: ``density`` [kg/m^3], ``airspeed_body`` [m/s; FRD], ``ct_main``, ``inflow_main``
        [-], ``induced_velocity_main`` [m/s], ``thrust_main``, ``thrust_tail`` [N],
        ``torque_main``, ``torque_tail`` [N m], ``power_main``, ``power_tail``, ``power``
        [W], ``fuselage_force``, ``force_body`` [N; FRD], ``moment_body`` [N m; FRD].
        ``u`` defaults to the actuator positions, ``wind`` to the current wind [m/s; NED].
        """
        x = np.asarray(x, dtype=float).tolist()
        u = x[ACT] if u is None else list(u)
        aux = {}
        was = self.aerodynamics
        self.aerodynamics = True
        try:
            self._deriv(x, u, self.wind_ned() if wind is None else tuple(wind),
                        self.density(x[DOWN]), aux)
        finally:
            self.aerodynamics = was
        aux['power'] = aux['power_main'] + aux['power_tail']
        return aux

    def sanitize_command(self, u_cmd, x):
        """
        Return a valid command list: NaN/Inf channels hold the servo, others are clipped.

        Every replacement is counted in ``command_faults``.
        """
        out = []
        for i, value in enumerate(u_cmd):
            try:
                value = float(value)
            except (TypeError, ValueError):
                value = math.nan  # not a number at all: treated like NaN
            name = INPUT_NAMES[i]
            if not math.isfinite(value):
                self.command_faults['nonfinite'] += 1
                self.command_faults['nonfinite:' + name] += 1
                value = x[ACT.start + i]
            if value < self._lower[i] or value > self._upper[i]:
                self.command_faults['clipped'] += 1
                self.command_faults['clipped:' + name] += 1
                value = min(max(value, self._lower[i]), self._upper[i])
            out.append(value)
        return out

    def _valid_command(self, u_cmd):
        """Return ``u_cmd`` as floats if every channel is within its limits, else None."""
        try:
            u = [float(v) for v in u_cmd]
        except (TypeError, ValueError):
            return None
        lo, hi = self._lower, self._upper
        # Comparisons are False for NaN, so a NaN channel also goes to sanitize_command.
        if (lo[0] <= u[0] <= hi[0] and lo[1] <= u[1] <= hi[1] and lo[2] <= u[2] <= hi[2]
                and lo[3] <= u[3] <= hi[3]):
            return u
        return None

    def step(self, x, u_cmd, dt):
        """
        Advance the state by ``dt`` with fixed-step RK4, sub-stepping at <= 2 ms.

        Parameters
        ----------
        x : array_like, shape (19,)
            State at t (module docstring layout).
        u_cmd : array_like, shape (4,)
            Actuator commands, held over ``dt``. NaN/Inf channels are replaced by the current
            servo position and out-of-range values clipped; both are counted in
            ``command_faults`` and never integrated.
        dt : float
            Step [s], > 0.

        Returns
        -------
        ndarray, shape (19,)
            State at t + dt (quaternion renormalised).

        Raises
        ------
        DivergenceError
            If the state becomes non-finite, or rates, speed or flapping become absurd.
        ValueError
            If ``dt`` is not a positive finite number or ``x``/``u_cmd`` have the wrong size.

        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f'step: dt must be a positive finite time [s], got {dt!r}')
        xs = np.asarray(x, dtype=float).tolist()
        if len(xs) != N_STATES or len(u_cmd) != N_INPUTS:
            raise ValueError(f'step: expected a state of {N_STATES} and a command of '
                             f'{N_INPUTS}, got {len(xs)} and {len(u_cmd)}')
        total = sum(xs)   # finite if every element is (then no per-element check)
        if total - total != 0.0 and not all(math.isfinite(v) for v in xs):
            raise DivergenceError('non-finite input state', xs)
        u = self._valid_command(u_cmd)
        if u is None:
            u = self.sanitize_command(u_cmd, xs)
        n = max(1, math.ceil(dt / STEP_MAX - 1e-9))
        h = dt / n
        deriv = self._deriv
        tol = _INFLOW_TOL_STEP
        h2, h6 = 0.5 * h, h / 6.0
        # wind_ned() and density() inlined (the same calls, without the method overhead).
        air, calm = self.wind, (0.0, 0.0, 0.0)
        atm = self.params.atmosphere
        origin, temperature_offset = atm.origin_altitude, atm.temperature_offset
        for _ in range(n):
            wind = air.velocity_ned() if air is not None else calm
            rho = isa_density(origin - xs[DOWN], temperature_offset)
            k1 = deriv(xs, u, wind, rho, None, None, 0.0, tol)
            k2 = deriv(xs, u, wind, rho, None, k1, h2, tol)
            k3 = deriv(xs, u, wind, rho, None, k2, h2, tol)
            k4 = deriv(xs, u, wind, rho, None, k3, h, tol)
            xs = [a + h6 * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(xs, k1, k2, k3, k4)]
            total = sum(xs)
            if total - total != 0.0:  # NaN or Inf somewhere
                raise DivergenceError('non-finite state', xs)
            qw, qx, qy, qz = xs[QUAT]
            norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            if norm < 1e-6:
                raise DivergenceError('zero quaternion', xs)
            if qw < 0.0:
                norm = -norm
            xs[QUAT] = [qw / norm, qx / norm, qy / norm, qz / norm]
            p, q, r = xs[RATES]
            if not (-MAX_RATE < p < MAX_RATE and -MAX_RATE < q < MAX_RATE
                    and -MAX_RATE < r < MAX_RATE and -MAX_FLAP < xs[A1] < MAX_FLAP
                    and -MAX_FLAP < xs[B1] < MAX_FLAP):
                self._check(xs)
            u_, v_, w_ = xs[VEL]
            if u_ * u_ + v_ * v_ + w_ * w_ > MAX_SPEED * MAX_SPEED:
                self._check(xs)
            if air is not None:
                air.advance(h)
        return np.array(xs)

    @staticmethod
    def _check(xs):
        """Raise DivergenceError if ``xs`` is non-finite or absurd."""
        if not math.isfinite(sum(xs)):
            raise DivergenceError('non-finite state', xs)
        p, q, r = xs[RATES]
        if max(abs(p), abs(q), abs(r)) > MAX_RATE:
            raise DivergenceError(f'body rate above {MAX_RATE} rad/s', xs)
        u, v, w = xs[VEL]
        if u * u + v * v + w * w > MAX_SPEED * MAX_SPEED:
            raise DivergenceError(f'speed above {MAX_SPEED} m/s', xs)
        if max(abs(xs[A1]), abs(xs[B1])) > MAX_FLAP:
            raise DivergenceError(f'flapping above {MAX_FLAP} rad', xs)
