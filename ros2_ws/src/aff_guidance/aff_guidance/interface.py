"""
What every guidance law shares (ROS-free).

Measurement and output types, a delay line, and the base class with the common tick (LOS check,
start-up, lambda_A unwrapping), NN input vector, position-command integration and LOS-dropout
hold.

Frames and units: world NED horizontal ``(North, East)`` [m], [m/s], [m/s^2]; angles
[rad, from North, clockwise].
"""

import dataclasses
import math

import numpy as np

from aff_common.frames import unwrap_near
from aff_common.nn import with_bias

from .los_filter import LosTracker


@dataclasses.dataclass(frozen=True)
class GuidanceMeasurement:
    """
    What the follower knows at one guidance tick.

    Attributes
    ----------
    range : float
        Horizontal range R to the leader [m] (LOS sensor); NaN if the sample was dropped.
    los_angle : float
        LOS angle lambda_A [rad, from North, clockwise] (LOS sensor; any multiple of 2 pi,
        the law unwraps it); NaN if the sample was dropped.
    position_ne : numpy.ndarray, shape (2,)
        Own position [m; North, East] (navigation).
    velocity_ne : numpy.ndarray, shape (2,)
        Own velocity [m/s; North, East] (navigation).
    heading : float
        Own heading (yaw) [rad, from North, clockwise] (navigation).
    elevation : float
        LOS elevation [rad, positive when the leader is above] (LOS sensor); used only by
        the three-dimensional law (docs/guidance-3d.md), NaN if not given.
    down : float
        Own Down position [m; NED] (navigation); three-dimensional law only.
    velocity_down : float
        Own Down velocity [m/s; NED] (navigation); three-dimensional law only.

    """

    range: float
    los_angle: float
    position_ne: np.ndarray
    velocity_ne: np.ndarray
    heading: float
    elevation: float = math.nan
    down: float = math.nan
    velocity_down: float = math.nan

    @property
    def los_valid(self):
        """True if both LOS values are finite (the sample was not dropped)."""
        return math.isfinite(self.range) and math.isfinite(self.los_angle)

    @property
    def speed(self):
        """Speed along the heading ``V_F = v . [cos psi, sin psi]`` [m/s]."""
        v = np.asarray(self.velocity_ne, dtype=float)
        return float(v[0] * math.cos(self.heading) + v[1] * math.sin(self.heading))


@dataclasses.dataclass(frozen=True)
class GuidanceOutput:
    """
    The trajectory command of one guidance tick (paper Eq. 23) and internal signals.

    Attributes
    ----------
    position_cmd_ne : numpy.ndarray, shape (2,)
        Integrated position command P_com at the tick [m; North, East].
    velocity_cmd_ne : numpy.ndarray, shape (2,)
        Velocity command [m/s; North, East].
    accel_cmd_ne : numpy.ndarray, shape (2,)
        Acceleration feed-forward [m/s^2; North, East].
    heading_cmd : float
        Heading command = lambda_A, unwrapped (continuous) [rad, from North, clockwise].
    signals : dict of str to float
        Internal signals, SI (see each law's documentation).
    vertical : tuple of float or None
        The vertical channel's command ``(position, velocity, acceleration)`` [m, m/s,
        m/s^2; Down] (the three-dimensional law, docs/guidance-3d.md); None: the planar laws,
        whose users hold the initial altitude (docs/paper-notes.md §4.8).
    heading_rate : float
        Heading-rate feed-forward [rad/s, clockwise seen from above]: the low-passed LOS rate
        with a bearing offset and ``heading_rate_feedforward`` (docs/formations.md §4), else 0
        (paper Eq. 23).

    """

    position_cmd_ne: np.ndarray
    velocity_cmd_ne: np.ndarray
    accel_cmd_ne: np.ndarray
    heading_cmd: float
    signals: dict
    vertical: tuple = None
    heading_rate: float = 0.0


class DelayLine:
    """
    Fixed-length history of scalars; ``get(k)`` is the value pushed ``k`` pushes ago.

    Parameters
    ----------
    length : int
        Number of samples kept (``get`` accepts 0 .. length - 1).
    initial : float
        Value the history is filled with.

    """

    def __init__(self, length, initial=0.0):
        # A list of Python floats (what a float64 array would hold, cheaper to index).
        self._buf = [float(initial)] * max(int(length), 1)
        self._head = 0

    def push(self, value):
        """Store ``value`` as the newest sample."""
        self._head = (self._head + 1) % len(self._buf)
        self._buf[self._head] = float(value)

    def get(self, k):
        """Return the sample pushed ``k`` pushes ago (0 = newest)."""
        return self._buf[(self._head - k) % len(self._buf)]


class GuidanceLaw:
    """
    Base of the guidance laws: one :meth:`step` per tick, :meth:`hold` on a dropped sample.

    A law implements ``_initialise(meas)`` (which calls :meth:`_init_histories`),
    ``_tick(dt, meas)`` returning the :class:`GuidanceOutput` of a valid tick, and
    ``_held_velocity(meas)``, the velocity command kept through a dropout [m/s; North, East].
    ``lam`` is the unwrapped lambda_A [rad] and ``p_com`` the position command [m].

    Parameters
    ----------
    params : aff_guidance.params.GuidanceParams
        The law's parameters (``delay_steps``, ``n1``, ``nn_los_inputs``, ``norm_range``,
        ``position_leash`` are used here).

    """

    def __init__(self, params):
        self.params = params
        m = params.delay_steps
        self._u_taps = [j * m for j in range(params.n1 - 1)]      # u(t- - j d)
        self._r_taps = [j * m for j in range(params.n1)]          # R(t - j d)
        self.n_nn_inputs = (1 + len(self._u_taps) + len(self._r_taps)
                            + (2 if params.nn_los_inputs else 0))
        self._initialised = False
        self.last = None
        self.lam_rate = 0.0   # low-passed dlambda_A/dt [rad/s] (bearing offset only)
        self._rate_feedforward = bool(params.bearing_offset and params.heading_rate_feedforward)
        self.los_filter = (LosTracker(params.los_filter_bandwidth, params.los_filter_zeta)
                           if params.los_filter_bandwidth > 0.0 else None)

    def _init_histories(self, u0, r0):
        """Fill the delay lines of the NN inputs: pseudo-control ``u0``, range ``r0`` [m]."""
        self._u_hist = DelayLine(self._u_taps[-1] + 1 if self._u_taps else 1, u0)
        self._r_hist = DelayLine(self._r_taps[-1] + 1, r0)

    def _mu(self, u_norm):
        """Return the NN input vector: delayed pseudo-controls / ``u_norm``, ranges, LOS."""
        prm = self.params
        x = [self._u_hist.get(k) / u_norm for k in self._u_taps]
        x += [self._r_hist.get(k) / prm.norm_range for k in self._r_taps]
        if prm.nn_los_inputs:
            x += [math.sin(self.lam), math.cos(self.lam)]
        return with_bias(x)

    def _advance_position(self, position_ne, v_cmd, dt):
        """Return P_com at this tick (leashed to the own position) and advance it by dt."""
        leash = self.params.position_leash
        # Python floats, element by element: the 2-vector numpy operations' values.
        p0, p1 = np.asarray(position_ne, dtype=float).tolist()
        c0, c1 = self.p_com.tolist()
        d0, d1 = c0 - p0, c1 - p1
        n = math.hypot(d0, d1)
        if leash > 0.0 and n > leash:
            c0, c1 = p0 + d0 * (leash / n), p1 + d1 * (leash / n)
        v0, v1 = np.asarray(v_cmd, dtype=float).tolist()
        self.p_com = np.array((c0 + v0 * dt, c1 + v1 * dt))
        return np.array((c0, c1))

    def heading_command(self):
        """Return the heading command ``lambda_A - bearing_offset`` [rad] (Eq. 2 at 0)."""
        return self.lam - self.params.bearing_offset

    def heading_rate_command(self):
        """
        Return the heading-rate feed-forward [rad/s]: the filtered LOS rate, or 0.

        Only with a bearing offset and ``heading_rate_feedforward`` (docs/formations.md §4);
        pure pursuit sends 0, as the paper's Eq. 23.
        """
        return self.lam_rate if self._rate_feedforward else 0.0

    def _track_lam_rate(self, lam_prev, dt):
        """Low-pass (``los_rate_tau``) the LOS angle's difference quotient into lam_rate."""
        raw = (self.lam - lam_prev) / dt
        self.lam_rate += (raw - self.lam_rate) * (dt / (self.params.los_rate_tau + dt))

    def step(self, t, dt, meas):
        """
        Run one guidance tick.

        Parameters
        ----------
        t : float
            Tick time [s] (not used by the laws; kept for the common interface).
        dt : float
            Guidance step [s] (normally ``1 / params.rate_hz``; the delays are counted in steps).
        meas : GuidanceMeasurement
            Measurements at ``t``; a NaN range or LOS angle calls :meth:`hold`. With
            ``los_filter_bandwidth > 0`` the law sees the LOS tracker's range and angle
            (:mod:`aff_guidance.los_filter`) instead of the raw sample.

        Returns
        -------
        GuidanceOutput

        """
        if not meas.los_valid:
            if self.los_filter is not None:
                self.los_filter.predict(dt, meas.velocity_ne)
            return self.hold(t, dt, meas)
        if self.los_filter is not None:
            rng, lam = self.los_filter.update(dt, float(meas.range), float(meas.los_angle),
                                              meas.velocity_ne)
            meas = dataclasses.replace(meas, range=rng, los_angle=lam)
        if not self._initialised:
            self._initialise(meas)
            self._initialised = True
            self.lam_rate = 0.0
        lam_prev = self.lam
        self.lam = float(unwrap_near(meas.los_angle, self.lam))
        if self._rate_feedforward:
            self._track_lam_rate(lam_prev, dt)
        self._r_hist.push(float(meas.range))
        self.last = self._tick(dt, meas)
        return self.last

    def restart(self):
        """
        Start again at the next valid sample, as after a gap in the inputs.

        The next :meth:`step` re-initialises the command filter, the hedge, the position
        command and the NN input delay lines from that sample, as at the first one; the
        NN weights are kept (what the network learnt stays). Resuming from states seconds
        old instead would feed the filter and the NN a step of the whole gap. The LOS
        tracker starts again from that sample too.
        """
        self._initialised = False
        if self.los_filter is not None:
            self.los_filter.reset()

    def hold(self, t, dt, meas):
        """
        Handle a dropped LOS sample: keep the last commands, no NN or filter update.

        The law's held velocity command is kept, the position command keeps integrating, the
        heading command stays the last one (lambda_A - bearing offset), the acceleration and
        heading-rate feed-forwards are zero; the filter states, the weights and the delay
        lines are frozen.
        Before the first valid sample the command is: hold the own position, zero velocity,
        current heading.

        Parameters
        ----------
        t, dt : float
            Tick time and step [s].
        meas : GuidanceMeasurement
            Own-ship fields are used; ``range`` and ``los_angle`` are ignored.

        Returns
        -------
        GuidanceOutput

        """
        if not self._initialised:
            p = np.array(meas.position_ne, dtype=float)
            return GuidanceOutput(p, np.zeros(2), np.zeros(2), float(meas.heading),
                                  {'hold': 1.0})
        v_cmd = self._held_velocity(meas)
        p_out = self._advance_position(meas.position_ne, v_cmd, dt)
        signals = dict(self.last.signals) if self.last is not None else {}
        signals['hold'] = 1.0
        self.last = GuidanceOutput(p_out, v_cmd, self._held_acceleration(meas),
                                   self.heading_command(), signals)
        return self.last

    def _held_acceleration(self, meas):
        """Return the acceleration feed-forward held over a dropped sample [m/s^2; N, E]."""
        return np.zeros(2)
