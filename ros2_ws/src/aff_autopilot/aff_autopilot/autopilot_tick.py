"""
The autopilot node's tick, ROS-free (:mod:`aff_common.tick`): guidance command -> actuators.

``fidelity`` selects the law, matching the plant, from the registry ``aff_sitl.autopilots``
(:data:`aff_common.plugins.AUTOPILOTS`, :class:`aff_common.plugins.AutopilotPlugin`): the two
here, registered by this package's ``setup.py``, are ``point_mass``, the tracking law of
:mod:`aff_autopilot.point_mass_tracker` (:class:`PointMassLaw`), and ``helicopter``, the
Johnson-Kannan adaptive autopilot of :mod:`aff_autopilot.jk_autopilot` (:class:`JkLaw`), its
inversion model computed from the linearisation of the helicopter parameter set at hover trim.

Before the first command it holds (point mass: zero velocity, current heading; helicopter:
the current position and heading). A rejected command or one that does not arrive (a
datalink gap) is replaced by the last valid one for up to ``command_age_limit_s``; then it
falls back to a hover hold: the position and heading of the vehicle at that moment, zero
velocity and acceleration command, until a fresh command arrives (docs/datalink.md).
"""

import numpy as np

from aff_common.command import TrajectoryCommand
from aff_common.lockstep import NS_PER_S
from aff_common.tick import Held

from .point_mass_tracker import PointMassTracker

STATE_SIGNALS = ('a_crm', 'a_pd', 'a_ad', 'a_des', 'a_h', 'alpha_crm', 'alpha_pd', 'alpha_ad',
                 'alpha_des', 'alpha_h')
"""The JK autopilot's vector signals in its state output (``<name>_x/_y/_z``)."""


class PointMassLaw:
    """
    The point mass's law (:mod:`aff_autopilot.point_mass_tracker`): velocity and heading.

    Before the first command: zero velocity, the current heading (the flown command
    recorded as a hold at the current position).
    """

    def __init__(self, tracker):
        self.tracker = PointMassTracker(tracker)

    def fly(self, t_ns, dt, command, nav):
        """Return the actuators of ``command`` (None: the hold) from ``nav``."""
        flown = command if command is not None else TrajectoryCommand(  # the hold, recorded
            nav.position_ned, (0.0, 0.0, 0.0), heading=nav.heading)
        return {'actuators': self._actuators(command, nav), 'rate_command': None,
                'flown': flown}

    def _actuators(self, c, nav):
        if c is None:
            velocity, heading = (0.0, 0.0), nav.heading
        else:
            velocity, heading = self.tracker.step(
                c.position_ned[:2], c.velocity_ned[:2], c.heading,
                nav.position_ned[:2], nav.velocity_ned[:2], nav.heading, c.heading_rate)
        return {'velocity_north': velocity[0], 'velocity_east': velocity[1],
                'heading': heading}


class JkLaw:
    """
    The helicopter's law: the Johnson-Kannan autopilot (:mod:`aff_autopilot.jk_autopilot`).

    Its inversion model is that of the helicopter parameter set ``helicopter_params`` at
    hover trim. Before the first command it holds where the vehicle was at the first tick.
    """

    def __init__(self, jk, helicopter_params):
        from aff_sim.helicopter import HelicopterModel, load_params
        from .jk_autopilot import JkAutopilot, JkPlantModel
        model = HelicopterModel(load_params(helicopter_params))
        self.jk = JkAutopilot(jk, JkPlantModel.from_helicopter(model))
        self._hold = None  # the hold before the first command (TrajectoryCommand)

    def fly(self, t_ns, dt, command, nav):
        """Return the actuators, rate command and state of one JK step on ``command``."""
        if command is None:  # hold where we are until guidance speaks
            if self._hold is None:
                self._hold = TrajectoryCommand(nav.position_ned.copy(), (0.0, 0.0, 0.0),
                                               heading=nav.heading)
            command = self._hold
        jk = self.jk
        jk.step(t_ns / NS_PER_S, dt, command, nav)
        return {'actuators': jk.command_dict(), 'rate_command': jk.signal_values['w_rm'],
                'state': self._state(), 'flown': command, 'signals': jk.signal_values}

    def _state(self):
        signals = {}
        jk_signals = self.jk.signals
        for name in STATE_SIGNALS:
            for axis, value in zip('xyz', jk_signals[name]):
                signals[f'{name}_{axis}'] = value
        for name in ('nn_w_norm', 'nn_v_norm', 'roll_des', 'pitch_des'):
            signals[name] = jk_signals[name]
        return signals


class _BuiltinAutopilot:
    """An autopilot of this package: its parameters are the autopilot node's own sections."""

    params_type = None
    schema_fields = ()

    def __init__(self, name, state_output):
        self.name, self.state_output = name, state_output

    @property
    def run_defaults(self):
        """The helicopter: the paper's loop gains and guidance's speed pre-filter."""
        if self.name != 'helicopter':
            return {}
        from .jk_autopilot import GUIDANCE_LOOP, PAPER_LOOP
        return {'autopilot': {f'jk.{key}': value for key, value in PAPER_LOOP.items()},
                'guidance': dict(GUIDANCE_LOOP)}

    def params_from_config(self, mapping):
        """Return None: the law's parameters are the node's own."""
        return None

    def validate(self, params, autopilot):
        """Check the helicopter's parameter set (a missing or bad one: ConfigError now)."""
        if self.name == 'helicopter':
            from aff_sim.helicopter import load_params
            load_params(autopilot.helicopter_params)

    def make_law(self, params, autopilot):
        """Return the law of ``autopilot`` (``aff_autopilot.autopilot_node.build``)."""
        if self.name == 'helicopter':
            return JkLaw(autopilot.jk, autopilot.helicopter_params)
        return PointMassLaw(autopilot.tracker)


POINT_MASS = _BuiltinAutopilot('point_mass', state_output=False)
"""The point-mass tracker (its gains: the autopilot node's own parameters)."""
HELICOPTER = _BuiltinAutopilot('helicopter', state_output=True)
"""The JK autopilot (its gains: the autopilot node's ``jk.`` section)."""


class AutopilotTick:
    """
    The autopilot node's tick: the actuator command of the guidance command in force.

    ``tick(t_ns, command, nav)``: ``command`` the guidance command
    (:class:`~aff_common.command.TrajectoryCommand`, NED), None if rejected or NO_SAMPLE for
    a datalink gap (both hold the last valid one); ``nav`` the navigation estimate
    (:class:`~aff_common.state.VehicleState`; None if rejected: the last valid one). Returns,
    nothing before a first valid ``nav``, else the law's outputs
    (:class:`aff_common.plugins.AutopilotPlugin`):

    * ``actuators``: ``{channel: value}``. Point mass: ``velocity_north``, ``velocity_east``
      [m/s], ``heading`` [rad, from North, clockwise]; helicopter: ``collective`` [rad],
      ``lateral_cyclic``, ``longitudinal_cyclic`` [-1..1], ``pedal`` [rad].
    * ``rate_command``: the body angular-rate command (p, q, r) [rad/s; FRD]. Helicopter:
      the rate of the attitude reference model after the step (``w_rm``); point mass: None
      (its law commands a velocity and a heading, no body rates).
    * ``state`` (helicopter): ``{signal: value}``, the pseudo-controls, hedges, NN
      outputs and weight norms (SI; ``_x/_y/_z`` = NED for accelerations, FRD for angular
      accelerations) and the desired roll and pitch [rad].
    * not published, for a study's record: ``flown``, the command flown (after the holds and
      the fallback), and (helicopter) ``signals``, the JK autopilot's ``signal_values``.

    Parameters
    ----------
    law : object
        The law (``fly(t_ns, dt, command, nav)``; :class:`PointMassLaw`, :class:`JkLaw` or a
        plug-in's).
    period_ns : int
        The tick period [ns].
    command_age_limit_s : float
        How long the last valid command is held before the hover fallback [s].

    """

    def __init__(self, law, period_ns, command_age_limit_s):
        self.law = law
        self.dt = period_ns / NS_PER_S  # [s]
        self.age_limit = command_age_limit_s / self.dt  # [ticks]
        self._nav = Held()
        self._command = Held()
        self._hover = None  # the hover hold of the fallback (TrajectoryCommand)
        self.fallback_ticks = 0

    def tick(self, t_ns, command, nav):
        """Return the outputs of tick ``t_ns`` [ns] (see the class)."""
        nav = self._nav.update(nav)
        if nav is None:  # only if the very first sample was rejected
            return {}
        command = self._command.update(command)
        if command is not None and self._command.age > self.age_limit:
            command = self._hover_command(nav)
        else:
            self._hover = None  # fresh commands: the fallback is over
        return self.law.fly(t_ns, self.dt, command, nav)

    def counters(self):
        """Return the node's counters: the ticks flown in the fallback hover."""
        return {'fallback_ticks': self.fallback_ticks}

    def _hover_command(self, nav):
        """Return the fallback's command: hover where the vehicle was when it began."""
        self.fallback_ticks += 1
        if self._hover is None:
            self._hover = TrajectoryCommand(nav.position_ned.copy(), np.zeros(3), np.zeros(3),
                                            nav.heading)
        return self._hover
