"""
Parameters of the formation guidance laws (SI), with validation and feet conversion.

Defaults are the paper's gains (Moon et al. 2007, Eqs. 24-26, Sec. V) and the design table of
``docs/paper-notes.md`` §2.10 / §3.2. The paper works in feet; the values below are the same
numbers converted once to SI. Note ``gamma_v`` and ``k_v``: the V-update
``Vdot = -Gamma_V [2 mu e~ P W^T sigma' + k_V V]`` has ``e~ W`` (length^2) in its first term
while V is unit-free, so the paper's law is unit-invariant only if ``Gamma_V`` scales with
1/length^2 (docs/paper-notes.md §2.9: ``0.5 / 0.3048**2`` in SI) **and** ``k_V`` with length^2
(``0.1 * 0.3048**2`` in SI), keeping the damping rate ``Gamma_V k_V`` of the paper. (The
W-update is invariant: ``k_W`` is in seconds.)
"""

import dataclasses
import math

import numpy as np

from aff_common.choices import guidance_modes, UNIT_SYSTEMS
from aff_common.config import check_choice, check_keys, check_number, ConfigError
from aff_common.units import FT

SECTION = 'guidance'
VELOCITY_DIRECTIONS = ('heading', 'los')
VERTICAL_MODES = ('hold', 'offset')

# Fields converted by from_config(units='ft'), by dimension.
_LENGTH = ('range_cmd', 'norm_range', 'position_leash', 'height_offset_cmd', 'nn_dead_zone')
_SPEED = ('v_min', 'v_max', 'norm_speed', 'climb_rate_max')
_ACCEL = ('accel_limit', 'accel_norm')
_INV_LENGTH2 = ('gamma_v',)
_LENGTH2 = ('k_v',)


@dataclasses.dataclass(frozen=True)
class GuidanceParams:
    """
    Guidance-law parameters, SI.

    Attributes
    ----------
    mode : str
        ``'adaptive'`` (velocity law + NN, Fig. 10), ``'proportional'`` (velocity law, NN off,
        Fig. 9) or ``'acceleration'`` (Ref. [10] reconstruction, Fig. 12), or the name of
        another installed guidance law (a plug-in, docs/plugins.md).
    rate_hz : float
        Guidance rate [Hz]; delays are counted in guidance steps of ``1 / rate_hz``.
    range_cmd : float
        Commanded range R_com [m] (100 ft).
    alpha : float
        Error-dynamics gain alpha [1/s] (Eq. 8).
    tau : float
        Command-filter time constant [s] (Eq. 26).
    lyap_q : float
        Q of the scalar Lyapunov equation [1/s]; P = Q / (2 alpha) (Q = 2 alpha gives P = 1).
    gamma_w : float
        Gamma_W [1/s^2] (Eq. 25; length-invariant).
    gamma_v : float
        Gamma_V [1/(m^2 s)] (Eq. 25: 0.5 in feet -> 0.5 / 0.3048^2 in SI).
    k_w : float
        Sigma-modification gain of W [s] (Eq. 25; length-invariant).
    k_v : float
        Sigma-modification gain of V [m^2] (Eq. 25: 0.1 in feet -> 0.1 * 0.3048^2 in SI).
    activation : tuple of float
        Sigmoid activation potentials a_i [-], one per hidden neuron (Eq. 24), distinct.
    n1 : int
        Number of delayed outputs in mu; the inputs get ``n1 - 1`` delayed samples (r = 1).
    delay : float
        Delay d between samples in mu [s]; a whole number of guidance steps.
    norm_range, norm_speed : float
        NN input normalisations for R [m] and u [m/s] (100 ft, 30 ft/s).
    nn_los_inputs : bool
        Also feed ``sin(lambda_A), cos(lambda_A)`` to the NN.
    nn_w_max, nn_v_max : float
        Bounds on ``|W| / output_norm`` and ``|V|`` [-]; 0 disables.
    freeze_nn_in_remark1 : bool
        Stop adaptation while Remark 1 holds the speed.
    nn_rate_lead : float
        Lead T [s] of the NN output's adaptation rate in the pseudo-control,
        ``nu = -h + alpha e + V_ad + T dV_ad/dt`` (velocity laws; the acceleration law adds
        ``T da_ad/dt`` to a_R); it damps the adaptation loop (docs/flight-quality.md). 0 is the
        paper's Eq. 8.
    nn_dead_zone : float
        Dead-zone of the NN update on the range error [m] (velocity laws): no adaptation while
        ``|e| <= nn_dead_zone`` (the weights and V_ad hold, no sigma-modification either), and
        the training signal uses ``sign(e) (|e| - nn_dead_zone)`` outside it, so that
        measurement noise in e does not drive the weights (docs/flight-quality.md). 0 (default)
        is the paper's Eq. 12.
    los_filter_bandwidth : float
        Bandwidth of the LOS tracker in front of the law [rad/s]
        (:mod:`aff_guidance.los_filter`); 0 (default) uses the raw LOS samples.
    los_filter_zeta : float
        Damping ratio of the LOS tracker [-].
    accel_feedforward : bool
        Velocity laws: send the speed command's rate of change as the acceleration
        feed-forward (True, the earlier behaviour) or zero (False, paper Eq. 23: P_com, V_com,
        psi_com only). With a noisy LOS sensor the rate-limited speed command's difference is
        bang-bang noise at the rate limit (docs/flight-quality.md).
    command_filter_wn : float
        Velocity laws: bandwidth of a second-order filter on the sent velocity command
        [rad/s], whose derivative is sent as the acceleration feed-forward (a consistent
        trajectory P_com, V_com, a_com); its lag is hedged like the autopilot's, so it costs
        range error (docs/flight-quality.md §4.1). 0 (default): no filter, the paper's Eq. 23.
    command_filter_zeta : float
        Damping ratio of that filter [-] (1: critically damped, no overshoot).
    command_filter_lead : float
        Lead of the filtered command [s]: ``V_com = v_f + T a_f``, ``a_com = a_f + T da_f/dt``
        (still consistent with P_com); it takes back the filter's and the autopilot's lag on
        ramps at the price of high-frequency gain (docs/flight-quality.md §4.1). 0 (default).
    speed_prefilter_wn : float
        Velocity laws: natural frequency of the target speed response of the speed pre-filter
        [rad/s]; 0 (default) sends V_com_sat unfiltered; 5 with the helicopter
        (``aff_autopilot.jk_autopilot.GUIDANCE_LOOP``). The pre-filter is
        ``F = (w_d^2/w_p^2) (s^2 + 2 z_p w_p s + w_p^2) / (s^2 + 2 z_d w_d s + w_d^2)``: the
        target response over the modelled response of autopilot and vehicle
        (docs/flight-quality.md §4.2).
    speed_prefilter_zeta : float
        Damping ratio z_d of the target response [-].
    speed_lead : float
        Velocity laws: low-frequency lead T_c [s] of the sent speed, ``T_c D V_com_sat`` with
        D the smooth differentiator ``s w_a^2 / (s^2 + 2 z_a w_a s + w_a^2)``; T_c =
        2 z_d/w_d - 2 z_p/w_p gives back the speed pre-filter's ramp lag while D keeps the
        noise at the autopilot's resonance out (docs/flight-quality.md §6.5). 0 (default): off.
    speed_lead_wn, speed_lead_zeta : float
        w_a [rad/s] (> 0 when ``speed_lead`` > 0) and z_a [-] of that differentiator.
    speed_feedforward_wn : float
        Velocity laws: send ``D_f V_com_sat`` along the velocity command as the acceleration
        feed-forward [m/s^2], D_f the smooth differentiator with w_f = this [rad/s] and z 1;
        it takes the autopilot reference model's lag out of a long acceleration of the
        leader (docs/flight-quality.md §6.5). 0 (default): off; not with
        ``accel_feedforward`` or the command filter.
    speed_model_wn, speed_model_zeta : float
        Natural frequency w_p [rad/s] and damping ratio z_p [-] of the modelled speed response
        (speed command to vehicle speed); 2.2 rad/s, 0.25: the Johnson-Kannan autopilot on the
        R-Max-class helicopter at 9 m/s (a lighter z_p than the fitted 0.33 deepens the
        notch). ``speed_model_wn = 0``: no model, F is the target response alone.
    c_min : float
        Remark 1 threshold on ``cos(psi_F - lambda_A)`` [-]; below it the speed is held.
    v_min, v_max : float
        Speed-command saturation [m/s] (-15 ft/s, 60 ft/s).
    accel_limit : float
        Rate limit of the speed command / norm limit of the acceleration command [m/s^2].
    velocity_direction : str
        Direction of the velocity command vector: ``'heading'`` (docs/paper-notes.md §4.8
        reading (a), along the current heading) or ``'los'`` (reading (b)).
    bearing_offset : float
        Commanded bearing offset beta [rad, positive: the target to the right of the nose]:
        the heading command is ``lambda_A - beta`` instead of ``lambda_A`` (deviated pursuit,
        docs/formations.md); 0 is the paper's pure pursuit. Within +-acos(c_min) (c =
        cos(beta) in steady flight stays out of Remark 1); velocity
        laws with ``velocity_direction='heading'`` only.
    heading_rate_feedforward : bool
        With a bearing offset: send the LOS rate dlambda_A/dt (low-passed, ``los_rate_tau``)
        as the heading-rate feed-forward of the command [rad/s], so that the heading keeps up
        with the turning LOS (docs/formations.md §4). Without an offset the command's heading
        rate is 0 (paper Eq. 23), whatever this says.
    los_rate_tau : float
        Time constant of the first-order low-pass on the LOS angle's difference quotient
        that gives the heading-rate feed-forward [s].
    position_leash : float
        Max distance of the integrated position command from the own position [m]; 0 disables.
    literal_eq12_sign : bool
        Use the printed Eq. 12 sign (e = R - R_c); diverges. Only for the sign-trap test.
    literal_hedged_derivative : bool
        Use the hedged ``R_c_dot = h - V_h`` (previous V_h) as the Eq. 8 feed-forward instead
        of the unhedged h; the loop V_h -> R_c_dot -> V_com -> V_h has gain -1 and rings at
        period 2 (docs/paper-notes.md §0.2). Only for the PCH-trap test.
    accel_omega_c, accel_zeta_c : float
        Second-order range reference model [rad/s], [-] (acceleration mode).
    accel_omega_n, accel_zeta : float
        PD error dynamics ``K_p = omega_n^2``, ``K_d = 2 zeta omega_n`` [rad/s], [-].
    accel_k_psi : float
        Pure-pursuit lateral gain [1/s].
    accel_deriv_tau : float
        Time constant of the filtered derivatives of R, lambda_A and own velocity [s].
    accel_norm : float
        NN input normalisation of the acceleration pseudo-control [m/s^2] (10 ft/s^2).
    accel_lyap_q : float
        Q = accel_lyap_q * I of the 2x2 Lyapunov equation [-].
    accel_lateral_on_command : bool
        The lateral pure-pursuit channel acts on the commanded velocity (True) or on the
        measured one (False, the original reconstruction; limit-cycles on the helicopter).
    vertical_mode : str
        ``'hold'`` (the paper: planar guidance, the initial altitude held;
        docs/paper-notes.md §4.8) or ``'offset'``: the three-dimensional extension
        (docs/guidance-3d.md), a second joint performance variable, the leader's height above
        the follower from the LOS elevation, kept at ``-height_offset_cmd`` by the paper's
        scalar law (its own NN in the adaptive and acceleration modes), so that the slant
        range is ``sqrt(range_cmd^2 + height_offset_cmd^2)``.
    height_offset_cmd : float
        Commanded height of the follower above the leader H_com [m] (``'offset'`` only;
        0: level with the leader, the slant range equals ``range_cmd``).
    climb_rate_max : float
        Saturation of the climb-rate command [m/s] (``'offset'`` only; its rate limit is
        ``accel_limit``).
    law_params : object
        The parameters of a plug-in law of ``mode`` (its own dataclass, from the node's
        parameters ``<mode>.<field>``; docs/plugins.md), set by the node's ``build``; None:
        none, or that law's defaults. Not a node parameter of its own.

    """

    mode: str = 'adaptive'
    rate_hz: float = 50.0
    range_cmd: float = 100.0 * FT
    alpha: float = 0.25
    tau: float = 3.0
    lyap_q: float = 0.5
    gamma_w: float = 0.5
    gamma_v: float = 0.5 / FT ** 2
    k_w: float = 0.2
    k_v: float = 0.1 * FT ** 2
    activation: tuple = tuple(float(a) for a in np.linspace(0.2, 1.6, 8))
    n1: int = 3
    delay: float = 0.5
    norm_range: float = 100.0 * FT
    norm_speed: float = 30.0 * FT
    nn_los_inputs: bool = False
    nn_w_max: float = 0.0
    nn_v_max: float = 0.0
    freeze_nn_in_remark1: bool = False
    nn_rate_lead: float = 0.5
    nn_dead_zone: float = 0.0
    los_filter_bandwidth: float = 0.0
    los_filter_zeta: float = 0.7
    accel_feedforward: bool = False
    command_filter_wn: float = 0.0
    command_filter_zeta: float = 1.0
    command_filter_lead: float = 0.0
    speed_prefilter_wn: float = 0.0
    speed_prefilter_zeta: float = 1.0
    speed_lead: float = 0.0
    speed_lead_wn: float = 0.0
    speed_lead_zeta: float = 0.7
    speed_feedforward_wn: float = 0.0
    speed_model_wn: float = 2.2
    speed_model_zeta: float = 0.25
    c_min: float = 0.3
    v_min: float = -15.0 * FT
    v_max: float = 60.0 * FT
    accel_limit: float = 9.0 * FT
    velocity_direction: str = 'heading'
    bearing_offset: float = 0.0
    heading_rate_feedforward: bool = True
    los_rate_tau: float = 0.1
    position_leash: float = 50.0 * FT
    literal_eq12_sign: bool = False
    literal_hedged_derivative: bool = False
    accel_omega_c: float = 0.25
    accel_zeta_c: float = 1.0
    accel_omega_n: float = 0.5
    accel_zeta: float = 0.8
    accel_k_psi: float = 1.0
    accel_deriv_tau: float = 0.2
    accel_norm: float = 10.0 * FT
    accel_lyap_q: float = 1.0
    accel_lateral_on_command: bool = True
    vertical_mode: str = 'hold'
    height_offset_cmd: float = 0.0
    climb_rate_max: float = 10.0 * FT
    law_params: object = None

    def __post_init__(self):
        """Check ranges; raise ConfigError naming the field."""
        check_choice(SECTION, 'mode', self.mode, guidance_modes())
        check_choice(SECTION, 'velocity_direction', self.velocity_direction,
                     VELOCITY_DIRECTIONS)
        check_choice(SECTION, 'vertical_mode', self.vertical_mode, VERTICAL_MODES)
        check_number(SECTION, 'height_offset_cmd', self.height_offset_cmd)
        positive = ('rate_hz', 'range_cmd', 'alpha', 'tau', 'lyap_q', 'delay', 'norm_range',
                    'norm_speed', 'accel_limit', 'accel_omega_c', 'accel_zeta_c',
                    'accel_omega_n', 'accel_zeta', 'accel_deriv_tau', 'accel_norm',
                    'accel_lyap_q', 'v_max', 'climb_rate_max', 'los_filter_zeta',
                    'los_rate_tau', 'command_filter_zeta', 'speed_prefilter_zeta',
                    'speed_lead_zeta')
        for key in positive:
            check_number(SECTION, key, getattr(self, key), 0.0, low_open=True)
        for key in ('gamma_w', 'gamma_v', 'k_w', 'k_v', 'nn_w_max', 'nn_v_max', 'nn_rate_lead',
                    'position_leash', 'accel_k_psi', 'nn_dead_zone', 'los_filter_bandwidth',
                    'command_filter_wn', 'command_filter_lead', 'speed_prefilter_wn',
                    'speed_model_wn', 'speed_model_zeta', 'speed_lead', 'speed_lead_wn',
                    'speed_feedforward_wn'):
            check_number(SECTION, key, getattr(self, key), 0.0)
        check_number(SECTION, 'c_min', self.c_min, 0.0, 1.0, low_open=True)
        check_number(SECTION, 'v_min', self.v_min)
        # In steady formation c = cos(beta): it must stay above the Remark 1 threshold.
        limit = math.acos(self.c_min)
        check_number(SECTION, 'bearing_offset', self.bearing_offset, -limit, limit)
        if self.bearing_offset and (self.mode == 'acceleration'
                                    or self.velocity_direction != 'heading'):
            raise ConfigError(f'{SECTION}.bearing_offset: {self.bearing_offset!r} needs a '
                              "velocity law (mode adaptive or proportional) with "
                              "velocity_direction 'heading'")
        if self.speed_lead > 0.0 and self.speed_lead_wn == 0.0:
            raise ConfigError(f'{SECTION}.speed_lead_wn: must be > 0 with speed_lead = '
                              f'{self.speed_lead!r} (its differentiator), got 0.0')
        if self.speed_feedforward_wn > 0.0 and (self.accel_feedforward
                                                or self.command_filter_wn > 0.0):
            raise ConfigError(f'{SECTION}.speed_feedforward_wn: {self.speed_feedforward_wn!r} '
                              'needs accel_feedforward false and command_filter_wn 0 (one '
                              'acceleration feed-forward)')
        if self.v_min >= self.v_max:
            raise ConfigError(f'{SECTION}.v_min: must be < v_max = {self.v_max!r}, '
                              f'got {self.v_min!r}')
        if isinstance(self.n1, bool) or not isinstance(self.n1, int) or self.n1 < 1:
            raise ConfigError(f'{SECTION}.n1: expected a whole number >= 1, got {self.n1!r}')
        steps = self.delay * self.rate_hz
        if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
            raise ConfigError(
                f'{SECTION}.delay: must be a whole number of guidance steps '
                f'(1/rate_hz = {1.0 / self.rate_hz!r} s), got {self.delay!r} s')
        act = self.activation
        if isinstance(act, (list, np.ndarray)):
            act = tuple(float(a) for a in act)
            object.__setattr__(self, 'activation', act)
        if not isinstance(act, tuple) or not act:
            raise ConfigError(f'{SECTION}.activation: expected a non-empty list of numbers, '
                              f'got {act!r}')
        for a in act:
            check_number(SECTION, 'activation', a, 0.0, low_open=True)
        if len(set(act)) != len(act):
            raise ConfigError(f'{SECTION}.activation: values must be distinct (identical '
                              f'neurons never separate from V = 0), got {list(act)!r}')

    @property
    def dt(self):
        """Guidance step [s]."""
        return 1.0 / self.rate_hz

    @property
    def delay_steps(self):
        """Delay d in guidance steps."""
        return int(round(self.delay * self.rate_hz))

    @classmethod
    def from_config(cls, mapping, units='si'):
        """
        Build from a mapping (e.g. a YAML section), checking keys, types and ranges.

        Parameters
        ----------
        mapping : dict
            Overrides of the defaults; keys are the field names.
        units : str
            ``'si'`` or ``'ft'``. With ``'ft'`` the lengths [ft], speeds [ft/s],
            accelerations [ft/s^2], ``gamma_v`` [1/(ft^2 s)] and ``k_v`` [ft^2] are converted to SI
            here, once;
            all other fields are unit-free or in seconds.

        Raises
        ------
        aff_common.config.ConfigError
            Unknown key, wrong type, value out of range.

        """
        check_choice(SECTION, 'units', units, UNIT_SYSTEMS)
        fields = {f.name: f for f in dataclasses.fields(cls)}
        check_keys(SECTION, mapping, fields)
        values = {}
        for key, value in mapping.items():
            default = fields[key].default
            if isinstance(default, bool):
                if not isinstance(value, bool):
                    raise ConfigError(f'{SECTION}.{key}: expected true or false, got {value!r}')
            elif isinstance(default, int):
                if (isinstance(value, bool) or not isinstance(value, (int, float))
                        or not float(value).is_integer()):
                    raise ConfigError(f'{SECTION}.{key}: expected a whole number, got {value!r}')
                value = int(value)
            elif isinstance(default, float):
                value = check_number(SECTION, key, value)
            elif isinstance(default, str):
                if not isinstance(value, str):
                    raise ConfigError(f'{SECTION}.{key}: expected a string, got {value!r}')
            elif isinstance(default, tuple):
                if isinstance(value, (str, bytes)) or not hasattr(value, '__iter__'):
                    raise ConfigError(f'{SECTION}.{key}: expected a list of numbers, '
                                      f'got {value!r}')
                value = tuple(check_number(SECTION, key, v) for v in value)
            values[key] = value
        if units == 'ft':
            for key in values:
                if key in _LENGTH or key in _SPEED or key in _ACCEL:
                    values[key] = values[key] * FT
                elif key in _INV_LENGTH2:
                    values[key] = values[key] / FT ** 2
                elif key in _LENGTH2:
                    values[key] = values[key] * FT ** 2
        return cls(**values)

