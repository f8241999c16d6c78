"""
The helicopter model's hot path, compiled: derivatives, inflow Newton and RK4 sub-steps.

Plain scalar code on float64 arrays (SI; the state, command and constant layouts of
:mod:`.model`), compiled by :func:`aff_common.compiled.jit` (numba, nopython, no fastmath):
every operation is the IEEE one Python does, in the same order (no fused multiply-adds, no
reassociation; ``sqrt`` and ``abs`` are exact, the density's ``**`` is libm's ``pow`` either
way). The compiled functions therefore give the same bits as their Python source
(``func.py_func``) on any machine, which the tests check, and as the model's scalar Python
code before it (``bench/loop_reference.py``, on one machine).

``cache=True`` keeps the machine code in ``__pycache__`` (``make venv`` compiles it once:
:func:`warm_up`), so a node starting on a clean clone does not compile. Without numba the same
functions run as Python (same results, about 30 times slower).
"""

import math

import numpy as np

from aff_common.compiled import jit as _jit

from .atmosphere import isa_density as _isa_density

isa_density = _jit(_isa_density)
"""``aff_sim.helicopter.atmosphere.isa_density``, compiled."""

INFLOW_GUARD = 0.01   # lower bound of sqrt(mu^2 + (lambda - mu_z)^2): vortex-ring guard [-]
INFLOW_MAX_STEP = 0.05

# Layout of the constant vector (HelicopterModel builds it once).
(C_M, C_IXX, C_IYY, C_IZZ, C_OMR, C_K_THRUST, C_K_TORQUE, C_K_CT, C_A_SIGMA, C_TWIST, C_ETA,
 C_CT_MAX, C_KAP, C_CQ0, C_H_MR, C_X_HUB, C_K_BETA, C_INV_TAU, C_A_LON, C_B_LAT, C_K_MU,
 C_ROT_DIR, C_OMR_T, C_K_THRUST_T, C_K_TORQUE_T, C_K_CT_T, C_ETA_T, C_CT_MAX_T, C_KAP_T,
 C_CQ0_T, C_L_TR, C_H_TR, C_F_T, C_HS_X, C_HS_Y, C_HS_Z, C_HS_VF, C_CLA_VF, C_L_VF, C_H_VF,
 C_EPS_VF, C_HS_HT, C_CLA_HT, C_L_HT, C_INV_TAU_S, C_RATE_COL, C_RATE_CYC, C_RATE_PED,
 C_GRAVITY, C_AERO) = range(50)
N_CONST = 50

# Layout of the auxiliary outputs written by ``derivatives`` (HelicopterModel.outputs).
(A_UA, A_VA, A_WA, A_CT, A_LAM, A_VI, A_THRUST, A_TORQUE, A_CT_T, A_LAM_T, A_THRUST_T,
 A_TORQUE_T, A_FUS_X, A_FUS_Y, A_FUS_Z, A_FX, A_FY, A_FZ, A_MX, A_MY, A_MZ) = range(21)
N_AUX = 21

# Sub-step outcomes of ``rk4``.
OK, NONFINITE, ZERO_QUAT, LIMIT = 0, 1, 2, 3


@_jit
def inflow(theta_term, k, mu2, muz, eta, ct_max, lam, tol):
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
        if den < INFLOW_GUARD:
            den, dden = INFLOW_GUARD, 0.0
        else:
            dden = d / den
        g = lam - ct / (two_eta * den)
        dg = 1.0 - (dct * den - ct * dden) / (two_eta * den * den)
        step = g / dg if dg > 0.1 else g  # guard against a flat/negative slope
        if step > INFLOW_MAX_STEP:
            step = INFLOW_MAX_STEP
        elif step < -INFLOW_MAX_STEP:
            step = -INFLOW_MAX_STEP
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


@_jit
def derivatives(x, k, c, u, wind, rho, cst, lam, tol, out, aux):
    """
    Write dx/dt at ``x + c k`` into ``out`` (shape (19,)); the forces and rotor state to ``aux``.

    ``x``, ``k`` [state layout], ``u`` [command layout], ``wind`` [m/s; NED] are float64
    arrays; ``c`` the RK4 stage factor [s] (0: the derivative at ``x``, ``k`` unused);
    ``rho`` the air density [kg/m^3]; ``cst`` the model's constants (``C_*`` layout); ``lam``
    the warm starts of the main and tail rotor inflow [-], updated in place; ``tol`` the
    inflow Newton tolerance. ``aux`` (``A_*`` layout) is written only with aerodynamics on.
    """
    m, ixx, iyy, izz = cst[C_M], cst[C_IXX], cst[C_IYY], cst[C_IZZ]
    inv_tau = cst[C_INV_TAU]
    if c != 0.0:   # an RK4 stage (x + 0 k would turn a -0.0 into +0.0)
        ub, vb, wb = x[3] + c * k[3], x[4] + c * k[4], x[5] + c * k[5]
        qw, qx, qy, qz = x[6] + c * k[6], x[7] + c * k[7], x[8] + c * k[8], x[9] + c * k[9]
        p, q, r = x[10] + c * k[10], x[11] + c * k[11], x[12] + c * k[12]
        a1, b1 = x[13] + c * k[13], x[14] + c * k[14]
        d_col, d_lat = x[15] + c * k[15], x[16] + c * k[16]
        d_lon, d_ped = x[17] + c * k[17], x[18] + c * k[18]
    else:
        ub, vb, wb, qw, qx, qy, qz = x[3], x[4], x[5], x[6], x[7], x[8], x[9]
        p, q, r, a1, b1 = x[10], x[11], x[12], x[13], x[14]
        d_col, d_lat, d_lon, d_ped = x[15], x[16], x[17], x[18]

    # Body -> NED rotation (scalar form of aff_common.frames.quat_to_dcm).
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
    if cst[C_AERO] != 0.0:
        omr, rot_dir = cst[C_OMR], cst[C_ROT_DIR]
        wn, we, wd = wind[0], wind[1], wind[2]
        # Air-relative velocity at the CG [m/s; FRD].
        if wn != 0.0 or we != 0.0 or wd != 0.0:
            ua = ub - (c00 * wn + c10 * we + c20 * wd)
            va = vb - (c01 * wn + c11 * we + c21 * wd)
            wa = wb - (c02 * wn + c12 * we + c22 * wd)
        else:
            ua, va, wa = ub, vb, wb

        # Main rotor: thrust and inflow.
        mux, muy = ua / omr, va / omr
        mu2 = mux * mux + muy * muy
        muz = wa / omr
        theta_term = d_col * (1.0 / 3.0 + 0.5 * mu2) + cst[C_TWIST] * (0.25 + 0.25 * mu2)
        ct, lam0 = inflow(theta_term, cst[C_K_CT], mu2, muz, cst[C_ETA], cst[C_CT_MAX],
                          lam[0], tol)
        lam[0] = lam0
        thrust = ct * rho * cst[C_K_THRUST]
        cq = ct * (cst[C_KAP] * lam0 - muz) + cst[C_CQ0] * (1.0 + 7.0 / 3.0 * mu2)
        torque = cq * rho * cst[C_K_TORQUE]
        # Flapping (first-order TPP, stabiliser bar lumped): speed and heave coupling.
        k_mu = cst[C_K_MU]
        mu = math.sqrt(mu2)
        da1dmu = 2.0 * k_mu * (4.0 / 3.0 * d_col - lam0)
        da1dmuz = k_mu * 16.0 * mu2 / ((1.0 - 0.5 * mu2) * (8.0 * mu + cst[C_A_SIGMA]))
        if ua < 0.0:
            da1dmuz = -da1dmuz
        da1 += inv_tau * (da1dmu * mux + da1dmuz * muz - cst[C_A_LON] * d_lon)
        db1 += inv_tau * (-da1dmu * muy + cst[C_B_LAT] * d_lat)
        # Rotor forces; moments from the hub spring and the thrust offset (r_hub x F).
        h_mr, x_hub, k_beta = cst[C_H_MR], cst[C_X_HUB], cst[C_K_BETA]
        fxm, fym, fzm = -thrust * a1, thrust * b1, -thrust
        fx, fy, fz = fxm, fym, fzm
        mx = k_beta * b1 + h_mr * fym
        my = k_beta * a1 - h_mr * fxm - x_hub * fzm
        mz = x_hub * fym - rot_dir * torque

        # Tail rotor at (-l_tr, 0, -h_tr); thrust along rot_dir * (-y).
        l_tr, h_tr, omr_t = cst[C_L_TR], cst[C_H_TR], cst[C_OMR_T]
        v_loc = va - r * l_tr + p * h_tr
        u_loc = ua - q * h_tr
        w_loc = wa + q * l_tr
        t_dir = -rot_dir
        mu2_t = (u_loc * u_loc + w_loc * w_loc) / (omr_t * omr_t)
        muz_t = -t_dir * v_loc / omr_t     # moving along the thrust is a climb
        ct_t, lam_t = inflow(d_ped * (1.0 / 3.0 + 0.5 * mu2_t), cst[C_K_CT_T], mu2_t, muz_t,
                             cst[C_ETA_T], cst[C_CT_MAX_T], lam[1], tol)
        lam[1] = lam_t
        thrust_t = ct_t * rho * cst[C_K_THRUST_T] * cst[C_F_T]
        torque_t = (ct_t * (cst[C_KAP_T] * lam_t - muz_t)
                    + cst[C_CQ0_T] * (1.0 + 7.0 / 3.0 * mu2_t)) * rho * cst[C_K_TORQUE_T]
        fy_t = t_dir * thrust_t
        fy += fy_t
        mx += h_tr * fy_t
        mz -= l_tr * fy_t

        # Fuselage drag at the CG, with the main-rotor downwash (hover download).
        vi = lam0 * omr
        wd_fus = wa - vi
        v_inf = math.sqrt(ua * ua + va * va + wd_fus * wd_fus)
        fus_x = cst[C_HS_X] * rho * ua * v_inf
        fus_y = cst[C_HS_Y] * rho * va * v_inf
        fus_z = cst[C_HS_Z] * rho * wd_fus * v_inf
        fx -= fus_x
        fy -= fus_y
        fz -= fus_z

        # Vertical fin at (-l_vf, 0, -h_vf), partly in the tail-rotor wash.
        hs_vf = cst[C_HS_VF]
        if hs_vf > 0.0:
            l_vf, h_vf = cst[C_L_VF], cst[C_H_VF]
            u_f = ua - q * h_vf
            w_f = wa + q * l_vf
            v_f = va - r * l_vf + p * h_vf - t_dir * cst[C_EPS_VF] * lam_t * omr_t
            v_inf_f2 = u_f * u_f + w_f * w_f
            y_vf = -hs_vf * rho * (cst[C_CLA_VF] * math.sqrt(v_inf_f2) + abs(v_f)) * v_f
            cap = hs_vf * rho * (v_inf_f2 + v_f * v_f)
            if y_vf > cap:  # stall: the fin force cannot exceed its flat-plate drag
                y_vf = cap
            elif y_vf < -cap:
                y_vf = -cap
            fy += y_vf
            mx += h_vf * y_vf
            mz -= l_vf * y_vf

        # Horizontal stabiliser at (-l_ht, 0, 0).
        hs_ht = cst[C_HS_HT]
        if hs_ht > 0.0:
            l_ht = cst[C_L_HT]
            w_h = wa + q * l_ht
            z_ht = -hs_ht * rho * (cst[C_CLA_HT] * abs(ua) + abs(w_h)) * w_h
            cap = hs_ht * rho * (ua * ua + w_h * w_h)
            if z_ht > cap:
                z_ht = cap
            elif z_ht < -cap:
                z_ht = -cap
            fz += z_ht
            my += l_ht * z_ht

        aux[A_UA], aux[A_VA], aux[A_WA] = ua, va, wa
        aux[A_CT], aux[A_LAM], aux[A_VI] = ct, lam0, vi
        aux[A_THRUST], aux[A_TORQUE] = thrust, torque
        aux[A_CT_T], aux[A_LAM_T], aux[A_THRUST_T], aux[A_TORQUE_T] = (ct_t, lam_t, thrust_t,
                                                                         torque_t)
        aux[A_FUS_X], aux[A_FUS_Y], aux[A_FUS_Z] = -fus_x, -fus_y, -fus_z
        aux[A_FX], aux[A_FY], aux[A_FZ] = fx, fy, fz
        aux[A_MX], aux[A_MY], aux[A_MZ] = mx, my, mz

    g = cst[C_GRAVITY]
    out[3] = fx / m - (q * wb - r * vb) + g * c20
    out[4] = fy / m - (r * ub - p * wb) + g * c21
    out[5] = fz / m - (p * vb - q * ub) + g * c22
    out[10] = (mx - q * r * (izz - iyy)) / ixx
    out[11] = (my - r * p * (ixx - izz)) / iyy
    out[12] = (mz - p * q * (iyy - ixx)) / izz

    # Servos: first-order lag with rate limits (commands are already within limits).
    inv_tau_s = cst[C_INV_TAU_S]
    r_col, r_cyc, r_ped = cst[C_RATE_COL], cst[C_RATE_CYC], cst[C_RATE_PED]
    s_col = (u[0] - d_col) * inv_tau_s
    s_col = r_col if s_col > r_col else (-r_col if s_col < -r_col else s_col)
    s_lat = (u[1] - d_lat) * inv_tau_s
    s_lat = r_cyc if s_lat > r_cyc else (-r_cyc if s_lat < -r_cyc else s_lat)
    s_lon = (u[2] - d_lon) * inv_tau_s
    s_lon = r_cyc if s_lon > r_cyc else (-r_cyc if s_lon < -r_cyc else s_lon)
    s_ped = (u[3] - d_ped) * inv_tau_s
    s_ped = r_ped if s_ped > r_ped else (-r_ped if s_ped < -r_ped else s_ped)

    out[0] = c00 * ub + c01 * vb + c02 * wb
    out[1] = c10 * ub + c11 * vb + c12 * wb
    out[2] = c20 * ub + c21 * vb + c22 * wb
    out[6] = 0.5 * (-qx * p - qy * q - qz * r)
    out[7] = 0.5 * (qw * p + qy * r - qz * q)
    out[8] = 0.5 * (qw * q - qx * r + qz * p)
    out[9] = 0.5 * (qw * r + qx * q - qy * p)
    out[13], out[14] = da1, db1
    out[15], out[16], out[17], out[18] = s_col, s_lat, s_lon, s_ped


@_jit
def rk4(x, u, n, h, wind, origin, temperature_offset, cst, lam, tol, max_rate, max_speed,
        max_flap, work):
    """
    Advance ``x`` (state layout, in place) by up to ``n`` RK4 sub-steps of ``h`` [s].

    ``wind`` [m/s; NED] is held over the sub-steps; the air density is the ISA one at the
    height of each sub-step's start (``origin`` [m] the altitude of NED down = 0,
    ``temperature_offset`` [K]). Each sub-step renormalises the quaternion (sign: w >= 0).
    Stops after the sub-step whose state is non-finite, has a zero quaternion, or exceeds a
    rate, flapping or speed bound (``max_*``: [rad/s], [m/s], [rad]); returns (sub-steps done,
    outcome ``OK``, ``NONFINITE``, ``ZERO_QUAT`` or ``LIMIT``). ``work``: scratch of shape
    (6, N_AUX) (``work[5]`` receives the auxiliary outputs).
    """
    k1, k2, k3, k4, xs, aux = work[0], work[1], work[2], work[3], work[4], work[5]
    h2, h6 = 0.5 * h, h / 6.0
    for i in range(n):
        rho = isa_density(origin - x[2], temperature_offset)
        derivatives(x, x, 0.0, u, wind, rho, cst, lam, tol, k1, aux)
        derivatives(x, k1, h2, u, wind, rho, cst, lam, tol, k2, aux)
        derivatives(x, k2, h2, u, wind, rho, cst, lam, tol, k3, aux)
        derivatives(x, k3, h, u, wind, rho, cst, lam, tol, k4, aux)
        for j in range(19):
            xs[j] = x[j] + h6 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
        finite = True
        for j in range(19):
            x[j] = xs[j]
            finite = finite and math.isfinite(xs[j])
        if not finite:
            return i + 1, NONFINITE
        qw, qx, qy, qz = x[6], x[7], x[8], x[9]
        norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        if norm < 1e-6:
            return i + 1, ZERO_QUAT
        if qw < 0.0:
            norm = -norm
        x[6], x[7], x[8], x[9] = qw / norm, qx / norm, qy / norm, qz / norm
        p, q, r = x[10], x[11], x[12]
        ub, vb, wb = x[3], x[4], x[5]
        if not (-max_rate < p < max_rate and -max_rate < q < max_rate
                and -max_rate < r < max_rate and -max_flap < x[13] < max_flap
                and -max_flap < x[14] < max_flap) \
                or ub * ub + vb * vb + wb * wb > max_speed * max_speed:
            return i + 1, LIMIT
    return n, OK


_warm = []


def warm_up():
    """
    Compile (or load from the cache) every function here; return the seconds it took.

    Once per process (later calls return 0): ``HelicopterModel`` calls it when it is built,
    so a node pays it at its start, not in its first step (about 0.1 s from the cache, 2 s
    when it compiles).
    """
    import time
    if _warm:
        return 0.0
    _warm.append(True)
    start = time.perf_counter()
    cst = np.ones(N_CONST)
    x = np.zeros(19)
    x[6] = 1.0
    rk4(x, np.zeros(4), 1, 0.001, np.zeros(3), 0.0, 0.0, cst, np.full(2, 0.05), 1e-5, 50.0,
        150.0, 1.0, np.zeros((6, N_AUX)))
    return time.perf_counter() - start
