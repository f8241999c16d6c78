"""
The Johnson-Kannan autopilot step's arithmetic after the NN forward pass, compiled (ROS-free).

:func:`core` is what :meth:`aff_autopilot.jk_autopilot.JkAutopilot.step` computes between the
NN's output and its update (module docstring there: wind-up guard, trim schedule, outer and
inner pseudo-controls and inversions, limits, servo model, hedges, the NN's training signal)
plus the reference models' advance, on float64 arrays in the layouts below. It is compiled by
:func:`aff_common.compiled.jit` (no fastmath): each operation is the one the Python form did, in
its order, and numpy's BLAS products are written as fixed fused multiply-add chains
(:mod:`aff_common.compiled`: numpy's to rounding), so the step gives the bits of its Python
source on any machine (the tests compare them) and both engines run the same bits. Units: SI,
NED world, FRD body, quaternions [w, x, y, z] body -> NED. The yaw of the attitude reference
model comes in computed (numpy's arctan2, which differs from libm's in the last bit for some
arguments).
"""

import math

import numpy as np

from aff_common.compiled import fma, jit
from aff_common.units import G0

# Inputs (``s``).
S_P, S_V, S_Q, S_W = 0, 3, 6, 10                  # navigation: p, v (NED), q, w (FRD)
S_PC, S_VC, S_AC, S_PSI_C, S_PSI_RATE_C = 13, 16, 19, 22, 23   # the trajectory command
S_Y_NN = 24                                        # NN output (7): a_ad, alpha_ad, rpm
S_PSI_RM = 31                                      # yaw of the attitude reference model
S_C_BN = 32                                        # body -> NED DCM of q, row-major (9)
S_RM_P, S_RM_V, S_ARM_Q, S_ARM_W = 41, 44, 47, 51  # reference-model states
S_U_HAT = 54                                       # servo-model positions (4)
S_DT, S_DECAY, S_LOW, S_HIGH = 58, 59, 60, 64      # tick, servo lag factor, rate steps (4+4)
S_PD_K, S_PD_F = 68, 69    # a_pd low-pass: gain 1 - exp(-wn dt) (0: none, first step), last a_pd
N_S = 72

# Constants (``cst``).
(K_R_P, K_R_D, K_K_Q, K_K_W, K_RM_KP, K_RM_KD) = (0, 3, 6, 9, 12, 15)
K_ACC_H, K_ACC_V = 18, 19
K_ARM_RATIO, K_RATE_MIN, K_RATE_MAX, K_ARM_KW = 20, 23, 26, 29
K_MAX_POS_ERR, K_HEADING_ERR_MAX, K_TILT_MAX, K_Z_DC = 32, 33, 34, 35
K_LOWER, K_UPPER = 36, 40
K_HEDGE, K_KAPPA, K_PB0, K_PB1 = 44, 45, 46, 52
K_DIAGONAL = 58          # a_hat, b_inv, b_hat: 1 if diagonal (the scalar sum), else 0
K_TRIM_ROLL, K_TRIM_PITCH, K_TRIM = 61, 62, 63
N_CST = 67

# Outputs (``o``).
O_A_CRM, O_A_PD, O_A_DES, O_A_HAT, O_A_H = 0, 3, 6, 9, 12
O_ALPHA_CRM, O_ALPHA_PD, O_ALPHA_DES, O_ALPHA_H = 15, 18, 21, 24
O_P_RM, O_V_RM, O_Q_RM, O_W_RM = 27, 30, 33, 37      # reference models after the advance
O_Q_DES, O_ROLL_DES, O_PITCH_DES = 40, 44, 45
O_U_DES, O_U, O_U_HAT, O_GUARD, O_U_TRIM = 46, 50, 54, 58, 59
O_R, O_DAMPING = 63, 70                              # NN training signal (7), e-modification
N_O = 71


@jit
def _clip(x, lo, hi):
    """Python's ``min(max(x, lo), hi)`` (its argument order decides NaN and signed zeros)."""
    m = lo if lo > x else x
    return hi if hi < m else m


@jit
def _quat_multiply(w1, x1, y1, z1, w2, x2, y2, z2):
    """``aff_common.frames.quat_multiply_floats``."""
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


@jit
def _quat_from_euler(roll, pitch, yaw):
    """``aff_common.frames.quat_from_euler_floats``."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


@jit
def _dcm_last_row(w, x, y, z):
    """Return the last row of ``aff_common.frames.quat_to_dcm_floats``."""
    return 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)


@jit
def _quat_error(w1, x1, y1, z1, w2, x2, y2, z2):
    """``aff_autopilot.reference_model.quat_error_floats`` (q1 relative to q2)."""
    w = w2 * w1 + x2 * x1 + y2 * y1 + z2 * z1
    x = w2 * x1 - x2 * w1 - y2 * z1 + z2 * y1
    y = w2 * y1 + x2 * z1 - y2 * w1 - z2 * x1
    z = w2 * z1 - x2 * y1 + y2 * x1 - z2 * w1
    s = 2.0 if w >= 0.0 else -2.0
    return s * x, s * y, s * z


@jit
def _matvec(m, diagonal, x0, x1, x2):
    """``jk_autopilot._matvec``: the scalar sum from +0 if diagonal, else an FMA chain."""
    if diagonal:
        return (0.0 + m[0, 0] * x0 + m[0, 1] * x1 + m[0, 2] * x2,
                0.0 + m[1, 0] * x0 + m[1, 1] * x1 + m[1, 2] * x2,
                0.0 + m[2, 0] * x0 + m[2, 1] * x1 + m[2, 2] * x2)
    return (fma(m[0, 2], x2, fma(m[0, 0], x0, m[0, 1] * x1)),
            fma(m[1, 2], x2, fma(m[1, 0], x0, m[1, 1] * x1)),
            fma(m[2, 2], x2, fma(m[2, 0], x0, m[2, 1] * x1)))


@jit
def _trim(speed, speeds, controls, rolls, pitches, cst, out):
    """``JkPlantModel.trim_floats``: controls into ``out`` (4); return (roll, pitch)."""
    n = speeds.size
    if n == 1:
        for i in range(4):
            out[i] = cst[K_TRIM + i]
        return cst[K_TRIM_ROLL], cst[K_TRIM_PITCH]
    speed = _clip(speed, 0.0, speeds[n - 1])
    lo, hi = 0, n                  # bisect.bisect_right
    while lo < hi:
        mid = (lo + hi) // 2
        if speed < speeds[mid]:
            hi = mid
        else:
            lo = mid + 1
    k = min(lo - 1, n - 2)
    f = (speed - speeds[k]) / (speeds[k + 1] - speeds[k])
    g = 1.0 - f
    for i in range(4):
        out[i] = g * controls[k, i] + f * controls[k + 1, i]
    return g * rolls[k] + f * rolls[k + 1], g * pitches[k] + f * pitches[k + 1]


@jit
def core(s, cst, speeds, controls, rolls, pitches, mats, o):
    """
    Write the step's signals, commands and the advanced reference models into ``o``.

    ``s``: inputs (``S_*``), ``cst``: constants (``K_*``), ``speeds``, ``controls`` (n, 4),
    ``rolls``, ``pitches``: the trim schedule [m/s], [channel units], [rad]; ``mats``:
    A_hat, B_hat^-1, B_hat (3, 3, 3), C-ordered; ``o``: outputs (``O_*``).
    """
    p0, p1, p2 = s[S_P], s[S_P + 1], s[S_P + 2]
    v0, v1, v2 = s[S_V], s[S_V + 1], s[S_V + 2]
    qw, qx, qy, qz = s[S_Q], s[S_Q + 1], s[S_Q + 2], s[S_Q + 3]
    w0, w1, w2 = s[S_W], s[S_W + 1], s[S_W + 2]
    pc0, pc1, pc2 = s[S_PC], s[S_PC + 1], s[S_PC + 2]
    psi_c, psi_rate_c = s[S_PSI_C], s[S_PSI_RATE_C]
    a_ad0, a_ad1, a_ad2 = s[S_Y_NN], s[S_Y_NN + 1], s[S_Y_NN + 2]
    al_ad0, al_ad1, al_ad2 = s[S_Y_NN + 3], s[S_Y_NN + 4], s[S_Y_NN + 5]
    rp0, rp1, rp2 = s[S_RM_P], s[S_RM_P + 1], s[S_RM_P + 2]
    rv0, rv1, rv2 = s[S_RM_V], s[S_RM_V + 1], s[S_RM_V + 2]
    mw, mx, my, mz = s[S_ARM_Q], s[S_ARM_Q + 1], s[S_ARM_Q + 2], s[S_ARM_Q + 3]
    aw0, aw1, aw2 = s[S_ARM_W], s[S_ARM_W + 1], s[S_ARM_W + 2]
    dt = s[S_DT]

    # Wind-up guard on the integrated position command.
    e0, e1, e2 = pc0 - p0, pc1 - p1, pc2 - p2
    norm = math.sqrt(fma(e2, e2, fma(e1, e1, e0 * e0)))
    max_err = cst[K_MAX_POS_ERR]
    guard = norm > max_err
    if guard:
        sc = max_err / norm
        pc0, pc1, pc2 = p0 + (pc0 - p0) * sc, p1 + (pc1 - p1) * sc, p2 + (pc2 - p2) * sc

    # Trim at the reference model's forward speed.
    speed = fma(rv2, 0.0, fma(rv1, math.sin(psi_c), rv0 * math.cos(psi_c)))
    trim_roll, trim_pitch = _trim(speed, speeds, controls, rolls, pitches, cst,
                                  o[O_U_TRIM:O_U_TRIM + 4])
    t0, t1, t2, t3 = o[O_U_TRIM], o[O_U_TRIM + 1], o[O_U_TRIM + 2], o[O_U_TRIM + 3]
    tq = _quat_from_euler(trim_roll, trim_pitch, 0.0)
    c6, c7, c8 = _dcm_last_row(tq[0], tq[1], tq[2], tq[3])
    th0, th1, th2 = 0.0 + c6, 0.0 + c7, 0.0 + c8        # thrust axis, body, down

    # Outer reference model (TranslationalReferenceModel.accel_floats).
    a0 = cst[K_RM_KP] * (pc0 - rp0) + cst[K_RM_KD] * (s[S_VC] - rv0) + s[S_AC]
    a1 = cst[K_RM_KP + 1] * (pc1 - rp1) + cst[K_RM_KD + 1] * (s[S_VC + 1] - rv1) + s[S_AC + 1]
    a2 = cst[K_RM_KP + 2] * (pc2 - rp2) + cst[K_RM_KD + 2] * (s[S_VC + 2] - rv2) + s[S_AC + 2]
    n = math.sqrt(fma(a1, a1, a0 * a0))
    limit = cst[K_ACC_H]
    if n > limit:
        sc = limit / n
        a0, a1 = a0 * sc, a1 * sc
    a2 = _clip(a2, -cst[K_ACC_V], cst[K_ACC_V])

    # Outer loop: pseudo-control and force inversion.
    ep0, ep1, ep2 = rp0 - p0, rp1 - p1, rp2 - p2
    ev0, ev1, ev2 = rv0 - v0, rv1 - v1, rv2 - v2
    pd0 = cst[K_R_P] * ep0 + cst[K_R_D] * ev0
    pd1 = cst[K_R_P + 1] * ep1 + cst[K_R_D + 1] * ev1
    pd2 = cst[K_R_P + 2] * ep2 + cst[K_R_D + 2] * ev2
    k_pd = s[S_PD_K]
    if k_pd > 0.0:   # first-order low-pass of a_pd (JkParams.pd_filter_wn)
        f0, f1, f2 = s[S_PD_F], s[S_PD_F + 1], s[S_PD_F + 2]
        pd0, pd1, pd2 = f0 + k_pd * (pd0 - f0), f1 + k_pd * (pd1 - f1), f2 + k_pd * (pd2 - f2)
    d0, d1, d2 = a0 + pd0 - a_ad0, a1 + pd1 - a_ad1, a2 + pd2 - a_ad2
    f0, f1, f2 = d0, d1, d2 - G0
    psi_rm = s[S_PSI_RM]
    lead = (psi_c - psi_rm + np.pi) % (2 * np.pi) - np.pi     # wrap_angle
    lead = _clip(lead, -cst[K_HEADING_ERR_MAX], cst[K_HEADING_ERR_MAX])
    qc = _quat_from_euler(0.0, 0.0, psi_rm + lead)
    # f_h = C(q_c)^T f_des (numpy's product of the transposed DCM).
    cw, cx, cy, cz = qc
    m00, m01, m02 = 1 - 2 * (cy * cy + cz * cz), 2 * (cx * cy - cw * cz), 2 * (cx * cz + cw * cy)
    m10, m11, m12 = 2 * (cx * cy + cw * cz), 1 - 2 * (cx * cx + cz * cz), 2 * (cy * cz - cw * cx)
    m20, m21, m22 = 2 * (cx * cz - cw * cy), 2 * (cy * cz + cw * cx), 1 - 2 * (cx * cx + cy * cy)
    fh0 = fma(m20, f2, fma(m10, f1, m00 * f0))
    fh1 = fma(m21, f2, fma(m11, f1, m01 * f0))
    fh2 = fma(m22, f2, fma(m12, f1, m02 * f0))
    f_norm = math.sqrt(fma(fh2, fh2, fma(fh1, fh1, fh0 * fh0)))
    f_norm = 1e-6 if 1e-6 > f_norm else f_norm
    roll_des = math.asin(_clip(fh1 / f_norm, -1.0, 1.0))
    pitch_des = math.atan2(-fh0, -fh2)
    tilt = cst[K_TILT_MAX]
    roll_des = _clip(roll_des, -tilt, tilt)
    pitch_des = _clip(pitch_des, -tilt, tilt)
    qt = _quat_from_euler(roll_des, pitch_des, 0.0)
    q1 = _quat_multiply(qc[0], qc[1], qc[2], qc[3], qt[0], qt[1], qt[2], qt[3])
    qd = _quat_multiply(q1[0], q1[1], q1[2], q1[3], tq[0], tq[1], tq[2], tq[3])
    # n_world = C(q) @ thrust_axis; collective from the force along it.
    cb = s[S_C_BN:S_C_BN + 9]
    n0 = fma(cb[2], th2, fma(cb[0], th0, cb[1] * th1))
    n1 = fma(cb[5], th2, fma(cb[3], th0, cb[4] * th1))
    n2 = fma(cb[8], th2, fma(cb[6], th0, cb[7] * th1))
    z_dc = cst[K_Z_DC]
    col_des = t0 + (fma(f2, n2, fma(f1, n1, f0 * n0)) + G0) / z_dc

    # Inner loop (AttitudeReferenceModel.accel_floats), pseudo-control, moment inversion.
    dc6, dc7, dc8 = _dcm_last_row(qd[0], qd[1], qd[2], qd[3])
    wc0, wc1, wc2 = 0.0 + dc6 * psi_rate_c, 0.0 + dc7 * psi_rate_c, 0.0 + dc8 * psi_rate_c
    r0, r1, r2 = _quat_error(qd[0], qd[1], qd[2], qd[3], mw, mx, my, mz)
    dm0 = _clip(cst[K_ARM_RATIO] * r0 + wc0, cst[K_RATE_MIN], cst[K_RATE_MAX])
    dm1 = _clip(cst[K_ARM_RATIO + 1] * r1 + wc1, cst[K_RATE_MIN + 1], cst[K_RATE_MAX + 1])
    dm2 = _clip(cst[K_ARM_RATIO + 2] * r2 + wc2, cst[K_RATE_MIN + 2], cst[K_RATE_MAX + 2])
    ac0 = cst[K_ARM_KW] * (dm0 - aw0)
    ac1 = cst[K_ARM_KW + 1] * (dm1 - aw1)
    ac2 = cst[K_ARM_KW + 2] * (dm2 - aw2)
    eq0, eq1, eq2 = _quat_error(mw, mx, my, mz, qw, qx, qy, qz)
    ew0, ew1, ew2 = aw0 - w0, aw1 - w1, aw2 - w2
    apd0 = cst[K_K_Q] * eq0 + cst[K_K_W] * ew0
    apd1 = cst[K_K_Q + 1] * eq1 + cst[K_K_W + 1] * ew1
    apd2 = cst[K_K_Q + 2] * eq2 + cst[K_K_W + 2] * ew2
    ad0, ad1, ad2 = ac0 + apd0 - al_ad0, ac1 + apd1 - al_ad1, ac2 + apd2 - al_ad2
    x0, x1, x2 = _matvec(mats[0], cst[K_DIAGONAL] != 0.0, w0, w1, w2)
    mo0, mo1, mo2 = _matvec(mats[1], cst[K_DIAGONAL + 1] != 0.0, ad0 - x0, ad1 - x1, ad2 - x2)
    dd0, dd1, dd2 = t1 + mo0, t2 + mo1, t3 + mo2

    # Limits, servo model (JkAutopilot._servo_model) and hedges.
    u_des = (col_des, dd0, dd1, dd2)
    decay = s[S_DECAY]
    for i in range(4):
        o[O_U_DES + i] = u_des[i]
        lo, hi = cst[K_LOWER + i], cst[K_UPPER + i]
        o[O_U + i] = _clip(u_des[i], lo, hi)
        xh = s[S_U_HAT + i]
        o[O_U_HAT + i] = _clip(xh + _clip((o[O_U + i] - xh) * decay, s[S_LOW + i],
                                          s[S_HIGH + i]), lo, hi)
    uh0 = o[O_U_HAT]
    thrust_hat = G0 - z_dc * (uh0 - t0)
    ah0, ah1, ah2 = 0.0 - thrust_hat * n0, 0.0 - thrust_hat * n1, G0 - thrust_hat * n2
    if cst[K_HEDGE] != 0.0:
        h0, h1, h2 = d0 - ah0, d1 - ah1, d2 - ah2
        g0, g1, g2 = _matvec(mats[2], cst[K_DIAGONAL + 2] != 0.0, dd0 - o[O_U_HAT + 1],
                             dd1 - o[O_U_HAT + 2], dd2 - o[O_U_HAT + 3])
    else:
        h0 = h1 = h2 = g0 = g1 = g2 = 0.0

    # NN training signal and e-modification (the update itself is the caller's).
    e_pos = (ep0, ep1, ep2, eq0, eq1, eq2)
    e_vel = (ev0, ev1, ev2, ew0, ew1, ew2)
    sp = e_pos[0] * e_pos[0]
    sv = e_vel[0] * e_vel[0]
    for i in range(6):
        o[O_R + i] = cst[K_PB0 + i] * e_pos[i] + cst[K_PB1 + i] * e_vel[i]
        if i:
            sp = fma(e_pos[i], e_pos[i], sp)
            sv = fma(e_vel[i], e_vel[i], sv)
    o[O_R + 6] = 0.0
    o[O_DAMPING] = cst[K_KAPPA] * math.sqrt(sp + sv)

    # Reference models advance (semi-implicit Euler; quat_integrate_floats).
    nv0, nv1, nv2 = rv0 + dt * (a0 - h0), rv1 + dt * (a1 - h1), rv2 + dt * (a2 - h2)
    o[O_P_RM], o[O_P_RM + 1], o[O_P_RM + 2] = rp0 + dt * nv0, rp1 + dt * nv1, rp2 + dt * nv2
    o[O_V_RM], o[O_V_RM + 1], o[O_V_RM + 2] = nv0, nv1, nv2
    nw0, nw1, nw2 = aw0 + dt * (ac0 - g0), aw1 + dt * (ac1 - g1), aw2 + dt * (ac2 - g2)
    o[O_W_RM], o[O_W_RM + 1], o[O_W_RM + 2] = nw0, nw1, nw2
    angle = math.sqrt(fma(nw2, nw2, fma(nw1, nw1, nw0 * nw0))) * dt
    if angle < 1e-12:
        o[O_Q_RM], o[O_Q_RM + 1], o[O_Q_RM + 2], o[O_Q_RM + 3] = mw, mx, my, mz
    else:
        sc = dt / angle
        half = 0.5 * angle
        sh = math.sin(half)
        qn = _quat_multiply(mw, mx, my, mz, math.cos(half), sh * (nw0 * sc), sh * (nw1 * sc),
                            sh * (nw2 * sc))
        nq = math.sqrt(fma(qn[3], qn[3], fma(qn[2], qn[2], fma(qn[1], qn[1],
                                                                qn[0] * qn[0]))))
        if nq == 0.0:
            for i in range(4):
                o[O_Q_RM + i] = math.nan
        else:
            sign = -1.0 if qn[0] / nq < 0.0 else 1.0
            for i in range(4):
                o[O_Q_RM + i] = qn[i] / nq if sign > 0.0 else -(qn[i] / nq)

    # The rest of the signals.
    o[O_A_CRM], o[O_A_CRM + 1], o[O_A_CRM + 2] = a0, a1, a2
    o[O_A_PD], o[O_A_PD + 1], o[O_A_PD + 2] = pd0, pd1, pd2
    o[O_A_DES], o[O_A_DES + 1], o[O_A_DES + 2] = d0, d1, d2
    o[O_A_HAT], o[O_A_HAT + 1], o[O_A_HAT + 2] = ah0, ah1, ah2
    o[O_A_H], o[O_A_H + 1], o[O_A_H + 2] = h0, h1, h2
    o[O_ALPHA_CRM], o[O_ALPHA_CRM + 1], o[O_ALPHA_CRM + 2] = ac0, ac1, ac2
    o[O_ALPHA_PD], o[O_ALPHA_PD + 1], o[O_ALPHA_PD + 2] = apd0, apd1, apd2
    o[O_ALPHA_DES], o[O_ALPHA_DES + 1], o[O_ALPHA_DES + 2] = ad0, ad1, ad2
    o[O_ALPHA_H], o[O_ALPHA_H + 1], o[O_ALPHA_H + 2] = g0, g1, g2
    o[O_Q_DES], o[O_Q_DES + 1], o[O_Q_DES + 2], o[O_Q_DES + 3] = qd
    o[O_ROLL_DES], o[O_PITCH_DES] = roll_des, pitch_des
    o[O_GUARD] = 1.0 if guard else 0.0


_warm = []


def warm_up():
    """
    Compile (or load from the cache) :func:`core`; return the seconds it took.

    Once per process (later calls return 0): ``JkAutopilot`` calls it when it is built, so a
    node pays it at its start, not in its first step.
    """
    import time
    if _warm:
        return 0.0
    _warm.append(True)
    start = time.perf_counter()
    s = np.zeros(N_S)
    s[S_Q] = s[S_ARM_Q] = 1.0
    cst = np.zeros(N_CST)
    cst[K_Z_DC] = -1.0
    core(s, cst, np.array([0.0, 1.0]), np.zeros((2, 4)), np.zeros(2), np.zeros(2),
         np.zeros((3, 3, 3)), np.zeros(N_O))
    return time.perf_counter() - start
