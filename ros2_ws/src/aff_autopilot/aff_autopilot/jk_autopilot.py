"""
Johnson-Kannan adaptive trajectory-tracking autopilot for the helicopter (ROS-free).

Reconstruction of the GUST autopilot the paper uses (Moon et al. 2007 §IV, Eqs 16-23; Johnson
and Kannan, JGCD 2005), following docs/paper-notes.md §4.3-4.8. One :meth:`JkAutopilot.step` at the
autopilot rate (100 Hz) does:

Outer loop (translational, NED):
    a_crm from the acceleration-limited reference model (:mod:`.reference_model`),
    a_pd = R_p (p_rm - p) + R_d (v_rm - v),  a_des = a_crm + a_pd - a_ad            [Eq 16]
    f_des = a_des - [0, 0, g], expressed in the heading frame q_c = q(0, 0, psi_c)  [Eq 17]
           (psi_c limited to +-heading_error_max around the attitude reference model's)
    tilt:  roll = asin(f_2 / |f|), pitch = atan2(-f_1, -f_3) (to first order the
           paper's d_phi = f_2 / f_sf, d_theta = -f_1 / f_sf), clipped to +-tilt_max [Eq 19]
    q_des = q_c (x) q(roll, pitch, 0) (x) q_trim, q_trim the trim roll/pitch
           (so that the trim thrust axis, tilted by the tail-rotor side force, is level) [Eq 20]
    collective = delta_c,trim + (f_des . n + g) / Z_dc, n the actual thrust axis     [Eq 18]

Trim: A_hat, B_hat and Z_dc are the hover values (paper: "a linearization at hover"). The trim
controls and attitude (delta_trim, q_trim) are interpolated in a trim schedule over forward speed
(the reference model's velocity along psi_c), built from the plant's own trims. Without it the
9 m/s pedal and cyclic trim changes (about -0.06 rad and +0.03) leave steady attitude errors of
10-15 deg that only the NN integrates away (:attr:`JkPlantModel.schedule_speed`).

Inner loop (attitude, body FRD):
    alpha_crm from the rate-limited quaternion reference model towards q_des, with
    w_c = C(q_des)^T [0, 0, psi_c'] (the commanded heading rate),
    alpha_pd = K_q q~(q_rm, q) + K_w (w_rm - w),  alpha_des = alpha_crm + alpha_pd - alpha_ad
    delta_m = delta_m,trim + B_hat^-1 (alpha_des - A_hat w)                          [Eqs 21-22]
    Gains: roll/pitch reference model 5 rad/s, zeta 0.9; the roll/pitch PD has the same
    stiffness and zeta 1.4 (the rotor's 0.2 s flap lag, which the quasi-static A_hat, B_hat
    ignore, makes 3 rad/s / zeta 0.9 limit-cycle with the 1 rad/s outer loop in hover, and the
    extra rate damping keeps a 2.9x pitch control-power error stable).

Hedges (PCH, docs/paper-notes.md §4.6), from a model of the servos (first-order lag, rate and
position limits) driven by the limited commands:
    alpha_h = B_hat (delta_m,des - delta_m_hat)
    a_h = a_des - a_hat,  a_hat = [0, 0, g] - (g - Z_dc (delta_c_hat - delta_c,trim)) n
so the outer model is hedged by the *actual* attitude and the estimated collective.

NN (docs/paper-notes.md §4.7): one 18-5-7 SHL network (:class:`aff_common.nn.ShlNetwork`), input
[1, v_B/v_s (3), w/w_s (3), q (4), a_des/a_s (3), alpha_des/alpha_s (3), 0 (RPM channel)]
with the previous step's pseudo-controls; output [a_ad (3, NED), alpha_ad (3, body), RPM (1,
unused: ideal governor)]; training signal r = (e^T P B)^T per second-order block with
e = reference model minus vehicle; e-modification kappa |e|; Frobenius-norm weight bounds.

Wind-up guard (docs/paper-notes.md §4.8): the position command is slid towards the vehicle so that
|p_c - p| <= max_position_error (50 ft).

Units: SI, NED world, FRD body, quaternions [w, x, y, z] body -> NED.
"""

import bisect
import dataclasses
import math
import typing

import numpy as np

from aff_common.command import TrajectoryCommand
from aff_common.config import ConfigError, dataclass_from_config
from aff_common.frames import quat_to_dcm_floats, quat_to_euler, quat_to_yaw
from aff_common.nn import lyapunov_p, ShlNetwork

from . import jk_kernel as kn
from .reference_model import (AttitudeReferenceModel, TranslationalReferenceModel)

CHANNELS = ('collective', 'lateral_cyclic', 'longitudinal_cyclic', 'pedal')
"""Actuator channels, in the order of the command vector (the helicopter model's inputs)."""

NN_INPUTS = 18
NN_HIDDEN = 5
NN_OUTPUTS = 7

DEFAULT_SCHEDULE = (0.0, 2.5, 5.0, 7.5, 10.0, 12.5, 15.0, 20.0)
"""Forward speeds of the default trim schedule [m/s]."""


@dataclasses.dataclass(frozen=True)
class JkParams:
    """
    Gains and switches of the Johnson-Kannan autopilot (docs/paper-notes.md §4.4, §4.7 values).

    Attributes
    ----------
    outer_wn_horizontal, outer_zeta_horizontal : float
        Outer reference model, North and East: natural frequency [rad/s], damping [-].
    outer_wn_vertical, outer_zeta_vertical : float
        Outer reference model, Down: [rad/s], [-].
    inner_wn_roll_pitch, inner_zeta_roll_pitch : float
        Attitude reference model, roll and pitch: [rad/s], [-].
    inner_wn_yaw, inner_zeta_yaw : float
        Attitude reference model, yaw: [rad/s], [-].
    inner_pd_zeta_roll_pitch : float
        Damping of the roll and pitch PD compensator [-]; 0 uses ``inner_zeta_roll_pitch``.
    pd_scale : float
        PD compensator frequency as a multiple of the reference-model frequency [-] (same
        damping); 1 shares the gains, as PCH allows.
    accel_max_horizontal, accel_max_vertical : float
        Reference-model acceleration limits [m/s^2] (horizontal norm; down component).
    rate_max_roll_pitch, rate_max_yaw : float
        Reference-model body-rate limits [rad/s].
    tilt_max : float
        Limit of the commanded roll and pitch corrections [rad].
    heading_error_max : float
        Largest heading lead of the desired attitude over the attitude reference model [rad]
        (large heading changes are fed in at this lead, so their rate is about
        K_q / K_w times it, 0.7 rad/s by default).
    max_position_error : float
        Wind-up guard: largest |p_c - p| passed on [m] (15.24 m = 50 ft).
    pd_filter_wn : float
        Bandwidth of a first-order low-pass on the outer PD compensator's output a_pd
        [rad/s]; 0 (default) passes a_pd unfiltered. Keeps white navigation noise (position,
        velocity) from reaching the servos at the autopilot rate (docs/flight-quality.md).
    hedge : bool
        Pseudo-control hedging on (both loops).
    nn_enabled : bool
        Adaptive NN output and update on.
    nn_gamma_w, nn_gamma_v : float
        NN learning rates [-].
    nn_kappa : float
        e-modification gain [-].
    nn_w_max, nn_v_max : float
        Frobenius-norm bounds of W and V [-].
    nn_activation_min, nn_activation_max : float
        Activation potentials of the 5 hidden sigmoids, spread linearly [-].
    nn_q_outer, nn_q_inner : float
        Q = q I of the Lyapunov equations of the outer and inner error blocks [-]; they set
        the weight of each block in the training signal. The paper's guidance loop needs
        ``nn_q_outer = 0.2``: at 1.0 the outer a_ad there locks into a 1.6 s pitch/roll limit
        cycle (docs/jk-autopilot.md); 1.0 learns a 20 % mass error better (0.43 m RMS
        against 0.60 m in the model-error turns).
    nn_velocity_scale [m/s], nn_rate_scale [rad/s], nn_accel_scale [m/s^2],
    nn_alpha_scale [rad/s^2] : float
        Input normalisation of the NN.

    """

    outer_wn_horizontal: float = 1.0
    outer_zeta_horizontal: float = 1.0
    outer_wn_vertical: float = 1.5
    outer_zeta_vertical: float = 1.0
    inner_wn_roll_pitch: float = 5.0
    inner_zeta_roll_pitch: float = 0.9
    inner_pd_zeta_roll_pitch: float = 1.4
    inner_wn_yaw: float = 2.5
    inner_zeta_yaw: float = 0.9
    pd_scale: float = 1.0
    accel_max_horizontal: float = 2.94
    accel_max_vertical: float = 2.0
    rate_max_roll_pitch: float = 1.05
    rate_max_yaw: float = 1.05
    tilt_max: float = 0.436
    heading_error_max: float = 0.5
    max_position_error: float = 15.24
    pd_filter_wn: float = 0.0
    hedge: bool = True
    nn_enabled: bool = True
    nn_gamma_w: float = 10.0
    nn_gamma_v: float = 5.0
    nn_kappa: float = 0.1
    nn_w_max: float = 20.0
    nn_v_max: float = 20.0
    nn_activation_min: float = 0.5
    nn_activation_max: float = 2.0
    nn_q_outer: float = 1.0
    nn_q_inner: float = 10.0
    nn_velocity_scale: float = 10.0
    nn_rate_scale: float = 1.0
    nn_accel_scale: float = 5.0
    nn_alpha_scale: float = 5.0

    @classmethod
    def from_config(cls, mapping, section='autopilot.jk'):
        """Build from a mapping; raises ConfigError naming the key, value and allowed range."""
        pos = (0.0, None, True)
        nonneg = (0.0, None, False)
        ranges = {f.name: pos for f in dataclasses.fields(cls)}
        ranges.update({
            'outer_zeta_horizontal': (0.3, 3.0, False), 'outer_zeta_vertical': (0.3, 3.0, False),
            'inner_zeta_roll_pitch': (0.3, 3.0, False), 'inner_zeta_yaw': (0.3, 3.0, False),
            'pd_scale': (0.0, 5.0, False), 'tilt_max': (0.0, 1.0, True),
            'inner_pd_zeta_roll_pitch': (0.0, 3.0, False),
            'heading_error_max': (0.0, math.pi, True),
            'nn_gamma_w': nonneg, 'nn_gamma_v': nonneg, 'nn_kappa': nonneg,
            'pd_filter_wn': nonneg,
        })
        params = dataclass_from_config(cls, section, mapping, ranges)
        if params.nn_activation_max <= params.nn_activation_min:
            raise ConfigError(f'{section}.nn_activation_max: must be > nn_activation_min '
                              f'({params.nn_activation_min}), got {params.nn_activation_max}'
                              ' (the hidden neurons need distinct potentials)')
        return params


PAPER_LOOP = {'nn_q_outer': 0.2, 'pd_filter_wn': 10.0}
"""JkParams values for the paper's full loop (guidance -> this autopilot -> helicopter): a
lighter outer-loop weight in the NN training signal removes a 1.6 s pitch/roll limit cycle
that the outer NN drives through the rotor lag (docs/jk-autopilot.md). ``aff-sitl --plant
helicopter`` and aff_bringup.loop.fly_formation fly with them."""

GUIDANCE_LOOP = {'speed_prefilter_wn': 5.0}
"""Guidance parameters (:class:`aff_guidance.params.GuidanceParams`) for this autopilot on the
helicopter: the speed pre-filter, shaped on this autopilot's speed response, takes the turn
exits' overshoot out of the pitch (docs/flight-quality.md §4.2). ``aff-sitl --plant
helicopter`` and aff_bringup.loop.fly_formation (without explicit guidance parameters) fly
with them (the helicopter autopilot's ``run_defaults``); a parameter file can override them
(the noisy preset turns the pre-filter off)."""


@dataclasses.dataclass(frozen=True)
class JkPlantModel:
    """
    What the autopilot knows about the plant: the hover inversion model and the servos.

    Attributes
    ----------
    a_hat : ndarray, shape (3, 3)
        Rate damping A_hat [1/s] (diag(L_p, M_q, N_r) of the hover linearisation).
    b_hat : ndarray, shape (3, 3)
        Control power B_hat [rad/s^2 per unit of lateral, longitudinal cyclic and per rad of
        pedal]; invertible.
    z_dc : float
        Z_delta_c = d(w dot)/d(collective) [m/s^2 per rad], < 0.
    trim_controls : ndarray, shape (4,)
        Hover trim: collective [rad], lateral, longitudinal cyclic [-1, 1], pedal [rad].
    trim_roll, trim_pitch : float
        Hover-trim attitude [rad] (the roll that balances the tail-rotor side force).
    lower, upper : ndarray, shape (4,)
        Actuator position limits (channel units).
    rates : ndarray, shape (4,)
        Actuator rate limits (channel units per second).
    time_constant : float
        Servo lag [s].
    schedule_speed : ndarray, shape (n,), optional
        Forward speeds of a trim schedule [m/s], increasing, starting at 0. With it the trim
        controls and attitude (not A_hat, B_hat, Z_dc, which stay the hover values) are
        interpolated in the reference model's forward speed: a feed-forward of the
        fin/stabiliser trim changes and of the drag, which a hover-only trim leaves to the
        integrating action of the NN. ``None``: hover trim everywhere.
    schedule_controls : ndarray, shape (n, 4), optional
        Trim controls at ``schedule_speed`` (``CHANNELS`` order).
    schedule_roll, schedule_pitch : ndarray, shape (n,), optional
        Trim attitude at ``schedule_speed`` [rad].

    """

    a_hat: np.ndarray
    b_hat: np.ndarray
    z_dc: float
    trim_controls: np.ndarray
    trim_roll: float
    trim_pitch: float
    lower: np.ndarray
    upper: np.ndarray
    rates: np.ndarray
    time_constant: float
    schedule_speed: typing.Optional[np.ndarray] = None
    schedule_controls: typing.Optional[np.ndarray] = None
    schedule_roll: typing.Optional[np.ndarray] = None
    schedule_pitch: typing.Optional[np.ndarray] = None

    def __post_init__(self):
        for name, shape in (('a_hat', (3, 3)), ('b_hat', (3, 3)), ('trim_controls', (4,)),
                            ('lower', (4,)), ('upper', (4,)), ('rates', (4,))):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ValueError(f'JkPlantModel.{name}: expected finite values of shape '
                                 f'{shape}, got {value.tolist()!r}')
            object.__setattr__(self, name, value)
        if not (self.z_dc < 0.0 and math.isfinite(self.z_dc)):
            raise ValueError(f'JkPlantModel.z_dc: must be < 0 (more collective climbs), '
                             f'got {self.z_dc!r}')
        if abs(np.linalg.det(self.b_hat)) < 1e-9:
            raise ValueError(f'JkPlantModel.b_hat: must be invertible, got {self.b_hat.tolist()}')
        if not self.time_constant > 0.0:
            raise ValueError(f'JkPlantModel.time_constant: must be > 0 s, '
                             f'got {self.time_constant!r}')
        if self.schedule_speed is None:
            speed = np.array([0.0])
            controls = self.trim_controls[None, :]
            roll, pitch = np.array([self.trim_roll]), np.array([self.trim_pitch])
        else:
            speed = np.array(self.schedule_speed, dtype=float).reshape(-1)
            n = speed.size
            controls = np.array(self.schedule_controls, dtype=float)
            roll = np.array(self.schedule_roll, dtype=float).reshape(-1)
            pitch = np.array(self.schedule_pitch, dtype=float).reshape(-1)
            if (speed[0] != 0.0 or np.any(np.diff(speed) <= 0.0) or controls.shape != (n, 4)
                    or roll.shape != (n,) or pitch.shape != (n,)
                    or not np.all(np.isfinite(controls))):
                raise ValueError('JkPlantModel.schedule_*: expected increasing speeds from 0 '
                                 'and one finite trim (4 controls, roll, pitch) per speed, got '
                                 f'speeds {speed.tolist()}, controls shape {controls.shape}')
        for name, value in (('schedule_speed', speed), ('schedule_controls', controls),
                            ('schedule_roll', roll), ('schedule_pitch', pitch)):
            object.__setattr__(self, name, value)
        # The schedule and limits as Python floats for the autopilot's step (bisect, scalar
        # interpolation and clipping; the same values).
        for name, value in (('_speeds', speed), ('_rolls', roll), ('_pitches', pitch),
                            ('_controls', controls), ('_trim', self.trim_controls),
                            ('_lower', self.lower), ('_upper', self.upper),
                            ('_rates', self.rates)):
            object.__setattr__(self, name, value.tolist())

    def trim_floats(self, speed):
        """Return :meth:`trim_at` with the controls as a list of 4 floats."""
        s = self._speeds
        if len(s) == 1:
            return self._trim, self.trim_roll, self.trim_pitch
        speed = min(max(speed, 0.0), s[-1])
        k = min(bisect.bisect_right(s, speed) - 1, len(s) - 2)
        f = (speed - s[k]) / (s[k + 1] - s[k])
        g = 1.0 - f
        c0, c1 = self._controls[k], self._controls[k + 1]
        roll, pitch = self._rolls, self._pitches
        return ([g * c0[0] + f * c1[0], g * c0[1] + f * c1[1], g * c0[2] + f * c1[2],
                 g * c0[3] + f * c1[3]],
                g * roll[k] + f * roll[k + 1], g * pitch[k] + f * pitch[k + 1])

    def trim_at(self, speed):
        """
        Return (controls (4,), roll, pitch) of the trim schedule at forward ``speed`` [m/s].

        Clamped to the schedule's range (hover for backward flight).
        """
        controls, roll, pitch = self.trim_floats(speed)
        return np.array(controls), roll, pitch

    @classmethod
    def from_inversion(cls, inversion, actuators, trim_result):
        """
        Build from ``aff_sim.helicopter`` objects (duck-typed, so no import of aff_sim here).

        Parameters
        ----------
        inversion : aff_sim.helicopter.InversionModel
            ``a_hat``, ``b_hat``, ``z_dc``, ``trim_controls``.
        actuators : aff_sim.helicopter.params.ActuatorParams
            ``lower``, ``upper``, ``rates``, ``time_constant``.
        trim_result : aff_sim.helicopter.TrimResult
            The hover trim the inversion was taken at (``roll``, ``pitch``).

        """
        return cls(a_hat=inversion.a_hat, b_hat=inversion.b_hat, z_dc=float(inversion.z_dc),
                   trim_controls=inversion.trim_controls, trim_roll=float(trim_result.roll),
                   trim_pitch=float(trim_result.pitch), lower=actuators.lower,
                   upper=actuators.upper, rates=actuators.rates,
                   time_constant=float(actuators.time_constant))

    @classmethod
    def from_helicopter(cls, model, schedule_speeds=DEFAULT_SCHEDULE):
        """
        Build from an ``aff_sim.helicopter.HelicopterModel``: hover trim and linearisation.

        The model's parameters are trimmed in still air (the wind is the plant's business).
        ``schedule_speeds`` [m/s] (increasing from 0) adds a trim schedule (straight and level
        flight at each speed); ``None`` or ``(0,)`` uses the hover trim everywhere.
        """
        # The plant package, at call time: aff_autopilot does not depend on aff_sim otherwise.
        from aff_sim.helicopter import HelicopterModel, inversion_model, trim
        calm = HelicopterModel(model.params)
        tr = trim(calm, speed=0.0)
        base = cls.from_inversion(inversion_model(calm, tr), model.params.actuators, tr)
        if schedule_speeds is None or len(schedule_speeds) < 2:
            return base
        trims = [trim(calm, speed=float(v)) for v in schedule_speeds]
        return base.replace(schedule_speed=np.array(schedule_speeds, dtype=float),
                            schedule_controls=np.array([t.controls for t in trims]),
                            schedule_roll=np.array([t.roll for t in trims]),
                            schedule_pitch=np.array([t.pitch for t in trims]))

    def replace(self, **changes):
        """Return a copy with fields replaced (e.g. a scaled ``b_hat`` for robustness tests)."""
        return dataclasses.replace(self, **changes)


def _vector(name, value, n):
    """Return ``value`` as a list of ``n`` finite floats; ValueError otherwise."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (n,):
        v = value.tolist()    # the common cases, without the conversion below (for speed)
    elif type(value) is list and len(value) == n and all(type(x) is float for x in value):
        v = value
    else:
        v = np.asarray(value, dtype=float).reshape(-1).tolist()
    # The sum is finite only if every element is (a Python sum of the floats: the cheapest).
    if len(v) != n or not math.isfinite(sum(v)):
        raise ValueError(f'{name}: expected {n} finite numbers, got {v!r}')
    return v


def _is_diagonal(m):
    """Return True if the 3x3 ``m`` is diagonal (jk_kernel then sums its products from +0)."""
    return not np.any(m - np.diag(np.diagonal(m)))


def _second_order_p(kp, kd, q):
    """Return P of A^T P + P A = -q I for A = [[0, 1], [-kp, -kd]]."""
    return lyapunov_p(np.array([[0.0, 1.0], [-kp, -kd]]), q * np.eye(2))


class JkAutopilot:
    """
    The adaptive autopilot (module docstring). Call :meth:`step` at a fixed rate.

    Parameters
    ----------
    params : JkParams
        Gains and switches.
    plant : JkPlantModel
        Inversion model and servo model (``JkPlantModel.from_helicopter(model)``).

    Attributes
    ----------
    nn : aff_common.nn.ShlNetwork
        The 18-5-7 network.
    signals : dict
        Internal signals of the last step (SI; NED for a_*, body FRD for alpha_*): ``a_crm``,
        ``a_pd``, ``a_ad``, ``a_des``, ``a_hat``, ``a_h``, ``alpha_crm``, ``alpha_pd``,
        ``alpha_ad``, ``alpha_des``, ``alpha_h``, ``p_rm``, ``v_rm``, ``q_rm``, ``w_rm``,
        ``q_des``, ``roll_des``, ``pitch_des`` [rad], ``u_des`` (before limits), ``u``,
        ``u_hat`` (servo-model positions), ``u_trim`` (scheduled trim), ``nn_w_norm``,
        ``nn_v_norm``, ``guard_active``.
        Built from ``signal_values`` on first access after a step.
    signal_values : dict
        The same signals as lists of floats and floats (what the in-process loop records:
        cheaper than building the arrays every step).
    initialised : bool
        False until the first :meth:`step` or :meth:`reset`.

    """

    channels = CHANNELS

    def __init__(self, params: JkParams, plant: JkPlantModel):
        kn.warm_up()
        self.params = params
        self.plant = plant
        p = params
        wn_o = np.array([p.outer_wn_horizontal, p.outer_wn_horizontal, p.outer_wn_vertical])
        ze_o = np.array([p.outer_zeta_horizontal, p.outer_zeta_horizontal,
                         p.outer_zeta_vertical])
        wn_i = np.array([p.inner_wn_roll_pitch, p.inner_wn_roll_pitch, p.inner_wn_yaw])
        ze_i = np.array([p.inner_zeta_roll_pitch, p.inner_zeta_roll_pitch, p.inner_zeta_yaw])
        self.outer_rm = TranslationalReferenceModel(wn_o ** 2, 2.0 * ze_o * wn_o,
                                                    p.accel_max_horizontal,
                                                    p.accel_max_vertical)
        self.inner_rm = AttitudeReferenceModel(
            wn_i ** 2, 2.0 * ze_i * wn_i,
            [p.rate_max_roll_pitch, p.rate_max_roll_pitch, p.rate_max_yaw])
        s = p.pd_scale
        self.r_p, self.r_d = (s * wn_o) ** 2, 2.0 * ze_o * s * wn_o
        ze_pd = ze_i.copy()
        if p.inner_pd_zeta_roll_pitch > 0.0:
            ze_pd[:2] = p.inner_pd_zeta_roll_pitch
        self.k_q, self.k_w = (s * wn_i) ** 2, 2.0 * ze_pd * s * wn_i
        # Training-signal weights: r_i = e_i^T P_i B = P_i[0, 1] e_pos + P_i[1, 1] e_vel.
        pb = [_second_order_p(kp, kd, p.nn_q_outer)[:, 1] for kp, kd in zip(self.r_p, self.r_d)]
        pb += [_second_order_p(kp, kd, p.nn_q_inner)[:, 1] for kp, kd in zip(self.k_q, self.k_w)]
        self._pb = np.array(pb)        # (6, 2)
        self.nn = ShlNetwork(NN_INPUTS, np.linspace(p.nn_activation_min, p.nn_activation_max,
                                                    NN_HIDDEN),
                             NN_OUTPUTS, p.nn_gamma_w, p.nn_gamma_v, p.nn_w_max, p.nn_v_max)
        self._b_inv = np.linalg.inv(plant.b_hat)
        # Constants of the step as Python floats (its scalar form; the same values).
        diagonal = [_is_diagonal(m) for m in (plant.a_hat, self._b_inv, plant.b_hat)]
        # The compiled core's constants, trim schedule and matrices (jk_kernel layouts).
        cst = np.zeros(kn.N_CST)
        for at, value in ((kn.K_R_P, self.r_p), (kn.K_R_D, self.r_d), (kn.K_K_Q, self.k_q),
                          (kn.K_K_W, self.k_w), (kn.K_RM_KP, self.outer_rm.kp),
                          (kn.K_RM_KD, self.outer_rm.kd),
                          (kn.K_ACC_H, self.outer_rm.accel_max_horizontal),
                          (kn.K_ACC_V, self.outer_rm.accel_max_vertical),
                          (kn.K_ARM_RATIO, self.inner_rm._ratio),
                          (kn.K_RATE_MIN, self.inner_rm._rate_min),
                          (kn.K_RATE_MAX, self.inner_rm._rate_max),
                          (kn.K_ARM_KW, self.inner_rm._kw),
                          (kn.K_MAX_POS_ERR, p.max_position_error),
                          (kn.K_HEADING_ERR_MAX, p.heading_error_max),
                          (kn.K_TILT_MAX, p.tilt_max), (kn.K_Z_DC, plant.z_dc),
                          (kn.K_LOWER, plant._lower), (kn.K_UPPER, plant._upper),
                          (kn.K_HEDGE, float(p.hedge)), (kn.K_KAPPA, p.nn_kappa),
                          (kn.K_PB0, self._pb[:, 0]), (kn.K_PB1, self._pb[:, 1]),
                          (kn.K_DIAGONAL, diagonal),
                          (kn.K_TRIM_ROLL, plant.trim_roll), (kn.K_TRIM_PITCH, plant.trim_pitch),
                          (kn.K_TRIM, plant._trim)):
            value = np.atleast_1d(np.asarray(value, dtype=float))
            cst[at:at + value.size] = value
        self._cst = cst
        self._schedule = tuple(np.ascontiguousarray(a, dtype=float) for a in (
            plant.schedule_speed, plant.schedule_controls, plant.schedule_roll,
            plant.schedule_pitch))
        self._mats = np.ascontiguousarray([plant.a_hat, self._b_inv, plant.b_hat], dtype=float)
        self._in = np.zeros(kn.N_S)
        self._out = np.zeros(kn.N_O)
        self._decay = None
        self.initialised = False
        self.signal_values = {}
        self._signals = {}
        self.u_hat = list(plant._trim)           # servo-model positions (4 floats)
        self._nu_prev = [0.0] * 7
        self._a_pd_f = None                      # filtered a_pd (pd_filter_wn > 0)

    # ---------------------------------------------------------------- state
    def reset(self, nav_state, actuators=None):
        """
        Start the reference models at ``nav_state`` and the servo model at ``actuators``.

        Parameters
        ----------
        nav_state : aff_common.state.VehicleState (or any object with its attributes)
            The vehicle state the reference models start from.
        actuators : array_like, shape (4,), optional
            Servo positions (``CHANNELS`` order); hover trim by default.

        The NN weights are kept (call ``nn_reset`` to zero them).

        """
        p, v, q, w = self._nav(nav_state)
        self.outer_rm.reset(p, v)
        self.inner_rm.reset(q, w)
        self.u_hat = (list(self.plant._trim) if actuators is None
                      else _vector('actuators', actuators, 4))
        self._nu_prev = [0.0] * 7
        self._a_pd_f = None
        self.initialised = True

    def nn_reset(self):
        """Zero the NN weights."""
        self.nn.W[:] = 0.0
        self.nn.V[:] = 0.0

    @staticmethod
    def _nav(nav):
        """Return p, v (ndarray), q (normalised), w of ``nav`` as floats, checked."""
        p = _vector('nav_state.position_ned', nav.position_ned, 3)
        v = nav.velocity_ned
        if not (type(v) is np.ndarray and v.dtype == np.float64 and v.shape == (3,)):
            v = np.array(_vector('nav_state.velocity_ned', v, 3))
        elif not math.isfinite(sum(v.tolist())):
            _vector('nav_state.velocity_ned', v, 3)       # raises
        q = nav.quaternion
        if not (type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (4,)):
            q = np.array(_vector('nav_state.quaternion', q, 4))
        elif not math.isfinite(sum(q.tolist())):
            _vector('nav_state.quaternion', q, 4)        # raises
        w = _vector('nav_state.rates_frd', nav.rates_frd, 3)
        n = math.sqrt(float(q @ q))      # numpy's dot: the bits of the norm as before
        if not 0.5 < n < 1.5:
            raise ValueError(f'nav_state.quaternion: not a unit quaternion (norm {n:.3g})')
        qw, qx, qy, qz = q.tolist()
        return p, v, [qw / n, qx / n, qy / n, qz / n], w

    def _pd_filter_input(self, dt):
        """
        Return the kernel's a_pd low-pass input: gain 1 - exp(-wn dt), last output [m/s^2].

        Gain 0 (no filtering) when the filter is off and on its first step, which starts it
        at the first a_pd.
        """
        if self.params.pd_filter_wn <= 0.0 or self._a_pd_f is None:
            return 0.0, 0.0, 0.0, 0.0
        return (self._servo_decay(dt)[4], *self._a_pd_f)

    def _servo_decay(self, dt):
        """
        Return the factors that depend on the tick ``dt`` only, computed once per ``dt``.

        (dt, servo lag factor, servo rate steps down, up, a_pd low-pass gain 1 - exp(-wn dt)).
        """
        plant = self.plant
        if self._decay is None or self._decay[0] != dt:
            self._decay = (dt, 1.0 - math.exp(-dt / plant.time_constant),
                           [-r * dt for r in plant._rates], [r * dt for r in plant._rates],
                           1.0 - math.exp(-self.params.pd_filter_wn * dt))
        return self._decay

    # ---------------------------------------------------------------- step
    def step(self, t, dt, command, nav_state):
        """
        Run one autopilot tick; return the actuator commands.

        Parameters
        ----------
        t : float
            Time [s] (kept in ``signals``; the law is time-invariant).
        dt : float
            Tick period [s] (0.01 at 100 Hz), > 0.
        command : TrajectoryCommand (or any object with its attributes)
            Trajectory command (paper Eq. 23), NED SI.
        nav_state : aff_common.state.VehicleState (or any object with its attributes)
            Navigation state, NED / FRD SI.

        Returns
        -------
        ndarray, shape (4,)
            Commands in ``CHANNELS`` order and the helicopter model's units (collective
            [rad], lateral and longitudinal cyclic [-1, 1], pedal [rad]), within the limits.

        Raises
        ------
        ValueError
            If ``dt`` is not positive or a command or state value is not finite.

        """
        # The arithmetic after the NN's forward pass is jk_kernel.core, compiled: each
        # operation the one the Python form did, in its order, numpy's BLAS products as the
        # fused multiply-adds OpenBLAS does (the same bits, without the interpreter's cost).
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f'step: dt must be a positive finite time [s], got {dt!r}')
        prm = self.params
        p, v_arr, q, w = self._nav(nav_state)
        p_c = _vector('command.position_ned', command.position_ned, 3)
        v_c = _vector('command.velocity_ned', command.velocity_ned, 3)
        a_c = _vector('command.accel_ned', command.accel_ned, 3)
        psi_c = float(command.heading)
        psi_rate_c = float(getattr(command, 'heading_rate', 0.0))
        if not (math.isfinite(psi_c) and math.isfinite(psi_rate_c)):
            raise ValueError(f'command.heading / heading_rate: not finite: {psi_c!r}, '
                             f'{psi_rate_c!r}')
        if not self.initialised:
            self.reset(nav_state)
        c_bn = quat_to_dcm_floats(q)          # body -> NED, row-major

        # NN (input built with the previous step's pseudo-controls).
        v_body = (np.array(c_bn).reshape(3, 3).T @ v_arr).tolist()                  # BLAS
        nu = self._nu_prev
        vs, ws, acs, als = (prm.nn_velocity_scale, prm.nn_rate_scale, prm.nn_accel_scale,
                            prm.nn_alpha_scale)
        x_nn = np.array((1.0, v_body[0] / vs, v_body[1] / vs, v_body[2] / vs,
                         w[0] / ws, w[1] / ws, w[2] / ws, *q,
                         nu[0] / acs, nu[1] / acs, nu[2] / acs,
                         nu[3] / als, nu[4] / als, nu[5] / als, nu[6]))
        if prm.nn_enabled:
            y_nn, trace = self.nn.forward(x_nn)
            y_nn = y_nn.tolist()
        else:
            y_nn = [0.0] * NN_OUTPUTS

        # Everything up to the NN update, and the reference models' advance.
        rm, arm = self.outer_rm, self.inner_rm
        psi_rm = float(quat_to_yaw(arm.q))   # numpy's arctan2 (libm's differs in last bits)
        _, decay, low, high, _ = self._servo_decay(dt)
        self._in[:] = (*p, *v_arr.tolist(), *q, *w, *p_c, *v_c, *a_c, psi_c, psi_rate_c,
                       *y_nn, psi_rm, *c_bn, *rm.p, *rm.v, *arm.q, *arm.w, *self.u_hat, dt,
                       decay, *low, *high, *self._pd_filter_input(dt))
        out = self._out
        kn.core(self._in, self._cst, *self._schedule, self._mats, out)
        o = out.tolist()
        if prm.nn_enabled:
            self.nn.update(x_nn, np.array(o[kn.O_R:kn.O_R + 7]), dt, o[kn.O_DAMPING],
                           o[kn.O_DAMPING], trace)
        rm.p, rm.v = o[kn.O_P_RM:kn.O_P_RM + 3], o[kn.O_V_RM:kn.O_V_RM + 3]
        arm.q, arm.w = tuple(o[kn.O_Q_RM:kn.O_Q_RM + 4]), o[kn.O_W_RM:kn.O_W_RM + 3]
        self.u_hat = u_hat = o[kn.O_U_HAT:kn.O_U_HAT + 4]
        if prm.pd_filter_wn > 0.0:
            self._a_pd_f = o[kn.O_A_PD:kn.O_A_PD + 3]
        a_des, alpha_des = o[kn.O_A_DES:kn.O_A_DES + 3], o[kn.O_ALPHA_DES:kn.O_ALPHA_DES + 3]
        self._nu_prev = a_des + alpha_des + [0.0]
        u = o[kn.O_U:kn.O_U + 4]

        self._signals = None
        self.signal_values = {
            't': float(t), 'a_crm': o[kn.O_A_CRM:kn.O_A_CRM + 3],
            'a_pd': o[kn.O_A_PD:kn.O_A_PD + 3], 'a_ad': y_nn[0:3], 'a_des': a_des,
            'a_hat': o[kn.O_A_HAT:kn.O_A_HAT + 3], 'a_h': o[kn.O_A_H:kn.O_A_H + 3],
            'alpha_crm': o[kn.O_ALPHA_CRM:kn.O_ALPHA_CRM + 3],
            'alpha_pd': o[kn.O_ALPHA_PD:kn.O_ALPHA_PD + 3], 'alpha_ad': y_nn[3:6],
            'alpha_des': alpha_des, 'alpha_h': o[kn.O_ALPHA_H:kn.O_ALPHA_H + 3], 'p_rm': rm.p,
            'v_rm': rm.v, 'q_rm': arm.q, 'w_rm': arm.w,
            'q_des': tuple(o[kn.O_Q_DES:kn.O_Q_DES + 4]),
            'roll_des': o[kn.O_ROLL_DES], 'pitch_des': o[kn.O_PITCH_DES],
            'u_des': o[kn.O_U_DES:kn.O_U_DES + 4], 'u': u, 'u_hat': u_hat,
            'nn_w_norm': self.nn.w_norm, 'nn_v_norm': self.nn.v_norm,
            'guard_active': o[kn.O_GUARD] != 0.0, 'u_trim': o[kn.O_U_TRIM:kn.O_U_TRIM + 4],
        }
        return np.array(u)

    @property
    def signals(self):
        """Return the last step's signals, vectors as arrays (see the class docstring)."""
        if self._signals is None:
            self._signals = {key: np.array(value) if isinstance(value, (list, tuple)) else value
                             for key, value in self.signal_values.items()}
        return self._signals

    def command_dict(self, u=None):
        """Return ``{channel: value}`` of ``u`` (default: the last command)."""
        u = self.signal_values.get('u') if u is None else u
        return dict(zip(CHANNELS, (float(x) for x in u)))


def attitude_euler(quaternion):
    """Return (roll, pitch, yaw) [rad] of a body -> NED quaternion (ZYX)."""
    return tuple(float(a) for a in quat_to_euler(quaternion))


__all__ = ['attitude_euler', 'CHANNELS', 'JkAutopilot', 'JkParams', 'JkPlantModel',
           'TrajectoryCommand']
