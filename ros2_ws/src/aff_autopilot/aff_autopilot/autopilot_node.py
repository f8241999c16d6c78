"""
The autopilot node (the paper's primary flight computer).

Ticks at its rate (default 100 Hz) on ``/follower/primary/nav/odom`` (same tick) and
``/follower/primary/guidance/command`` (from the uplink; the newest command stamped
strictly before the tick: a real computer's one-sample delay, which also lets guidance and
autopilot run in parallel) and publishes ``/follower/actuators`` (sensor_msgs/JointState).
The names are relative (``nav/odom``, ``guidance/command``, ``actuators``); the graph
starts the node in ``/follower/primary`` and remaps ``actuators`` to the vehicle's
``/follower/actuators``.

``fidelity`` selects the law, matching the plant:

* ``point_mass``: the tracking law of :mod:`aff_autopilot.point_mass_tracker`; channels
  ``velocity_north``, ``velocity_east`` [m/s], ``heading`` [rad, from North, clockwise].
* ``helicopter``: the Johnson-Kannan adaptive autopilot of
  :mod:`aff_autopilot.jk_autopilot` (dynamic inversion, reference models, PD, 18-5-7 NN,
  PCH); its inversion model is computed at start-up from the linearisation of the
  helicopter parameter set ``helicopter_params`` at hover trim, never typed in. Channels
  ``collective`` [rad], ``lateral_cyclic``, ``longitudinal_cyclic`` [-1..1], ``pedal``
  [rad]. It also publishes ``/follower/primary/autopilot/state`` (JointState: pseudo-controls,
  hedges, NN outputs and weight norms, SI; ``_x/_y/_z`` = NED for accelerations, FRD for
  angular accelerations).

Each tick it also publishes ``/follower/primary/autopilot/rate_command``
(geometry_msgs/Vector3Stamped in the vehicle's ``base_link``, FLU on the wire): the body
angular-rate command (p, q, r) [rad/s] that the paper's downlink carries to the secondary.
Helicopter: the rate of the attitude reference model after the tick's step (``w_rm``), the
body rate the inner loop is commanded to follow. Point mass: NaN, its law commands a
velocity and a heading, no body rates.

Before the first command it holds (point mass: zero velocity, current heading;
helicopter: the current position and heading). A rejected command (NaN/Inf) or one that
does not arrive (a datalink gap, or guidance's own fallback) is replaced by the last valid
one for up to ``command_age_limit_s``; then the autopilot falls back to a hover hold: the
position and heading of the vehicle at that moment, zero velocity and acceleration
command, until a fresh command arrives (docs/datalink.md).
"""

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from aff_common.choices import PLANT_FIDELITIES
from aff_common.command import TrajectoryCommand
from aff_common.config import check_choice, check_number
from aff_common.ros.conversions import (command_from_trajectory_cdr, gap_aware,
                                        joint_state_writer, rate_command_writer,
                                        state_from_odometry_cdr)
from aff_common.ros.simnode import NS_PER_S, run_node, SimNode
from aff_common.schema import NodeSchema

from .jk_autopilot import JkParams
from .point_mass_tracker import PointMassTracker, TrackerParams

FIDELITIES = PLANT_FIDELITIES
_SIGNALS = ('a_crm', 'a_pd', 'a_ad', 'a_des', 'a_h', 'alpha_crm', 'alpha_pd', 'alpha_ad',
            'alpha_des', 'alpha_h')

SCHEMA = NodeSchema('autopilot', {
    'fidelity': ('point_mass', 'plant the law is for: ' + ', '.join(FIDELITIES)),
    'command_rate_hz': (50.0, 'rate of the guidance command [Hz]'),
    'helicopter_params': ('rmax', 'helicopter: parameter set of the inversion model'),
    'command_age_limit_s': (0.5, 'hold the last guidance command this long, then hover [s]'),
}, {'': TrackerParams, 'jk.': JkParams})


def build(values):
    """Validate the autopilot parameters; return (fidelity, TrackerParams, JkParams)."""
    fidelity = check_choice('autopilot', 'fidelity', SCHEMA.scalar(values, 'fidelity'),
                            FIDELITIES)
    check_number('autopilot', 'command_age_limit_s',
                 SCHEMA.scalar(values, 'command_age_limit_s'), 0.0)
    if fidelity == 'helicopter':
        from aff_sim.helicopter import load_params
        load_params(SCHEMA.scalar(values, 'helicopter_params'))
    return (fidelity, TrackerParams.from_config(SCHEMA.section(values, '')),
            JkParams.from_config(SCHEMA.section(values, 'jk.')))


class AutopilotNode(SimNode):
    """Turns the guidance command into actuator commands."""

    def __init__(self, **kwargs):
        super().__init__('autopilot', 100.0, **kwargs)
        values = self.declare_schema(SCHEMA)
        self.fidelity, tracker, jk = build(values)
        self.dt = self.period_ns / NS_PER_S
        if self.fidelity == 'helicopter':
            from aff_sim.helicopter import HelicopterModel, load_params
            from .jk_autopilot import JkAutopilot, JkPlantModel
            model = HelicopterModel(load_params(SCHEMA.scalar(values, 'helicopter_params')))
            self.jk = JkAutopilot(jk, JkPlantModel.from_helicopter(model))
            self._state_pub = self.add_output('autopilot/state', JointState)
        else:
            self.tracker = PointMassTracker(tracker)
        self._command = None  # the guidance command in force (None before the first)
        self._age_limit = SCHEMA.scalar(values, 'command_age_limit_s') / self.dt  # [ticks]
        self._hover = None  # the hover hold of the fallback: (position [m; NED], heading)
        self.fallback_ticks = 0
        self._pub = self.add_output('actuators', JointState)
        self._cdr, self._state_cdr = joint_state_writer(), joint_state_writer()
        self._rates_pub = self.add_output('autopilot/rate_command', Vector3Stamped)
        self._rates_cdr = rate_command_writer(self.vehicle_frame('base_link'))
        self.add_input('guidance/command', MultiDOFJointTrajectory,
                       gap_aware(command_from_trajectory_cdr), 'previous',
                       SCHEMA.scalar(values, 'command_rate_hz'), raw=True)
        self.add_input('nav/odom', Odometry, state_from_odometry_cdr, raw=True)
        self.start_schedule()

    def on_tick(self, t_ns, inputs):
        """Publish the actuator command of tick t."""
        nav = self.held(inputs, 'nav/odom')
        if nav is None:  # only if the very first sample was rejected
            return
        self._command = self.held(inputs, 'guidance/command')
        if self._command is not None and self.held_age('guidance/command') > self._age_limit:
            self._command = self._hover_command(nav)
        else:
            self._hover = None  # fresh commands: the fallback is over
        if self.fidelity == 'helicopter':
            channels = self._helicopter(t_ns, nav)
        else:
            channels = self._point_mass(nav)
        # The actuators first: the plant waits for them, nobody in the loop waits for the state.
        self._pub.publish(self._cdr(t_ns, channels))
        if self.fidelity == 'helicopter':
            self._rates_pub.publish(self._rates_cdr(t_ns, self.jk.signal_values['w_rm']))
            self._publish_state(t_ns)
        else:
            self._rates_pub.publish(self._rates_cdr(t_ns, None))

    def _hover_command(self, nav):
        """Return the fallback's command: hover where the vehicle was when it began."""
        self.fallback_ticks += 1
        if self._hover is None:
            self._hover = TrajectoryCommand(nav.position_ned.copy(), np.zeros(3), np.zeros(3),
                                            nav.heading)
        return self._hover

    def _point_mass(self, nav):
        c = self._command
        if c is None:
            velocity, heading = (0.0, 0.0), nav.heading
        else:
            velocity, heading = self.tracker.step(
                c.position_ned[:2], c.velocity_ned[:2], c.heading,
                nav.position_ned[:2], nav.velocity_ned[:2], nav.heading, c.heading_rate)
        return {'velocity_north': velocity[0], 'velocity_east': velocity[1],
                'heading': heading}

    def _helicopter(self, t_ns, nav):
        if self._command is None:  # hold where we are until guidance speaks
            if self._hold is None:
                self._hold = TrajectoryCommand(nav.position_ned.copy(), (0.0, 0.0, 0.0),
                                               heading=nav.heading)
            command = self._hold
        else:
            command = self._command
        self.jk.step(t_ns / NS_PER_S, self.dt, command, nav)
        return self.jk.command_dict()

    def _publish_state(self, t_ns):
        signals = {}
        for name in _SIGNALS:
            for axis, value in zip('xyz', self.jk.signals[name]):
                signals[f'{name}_{axis}'] = value
        signals['nn_w_norm'] = self.jk.signals['nn_w_norm']
        signals['nn_v_norm'] = self.jk.signals['nn_v_norm']
        signals['roll_des'] = self.jk.signals['roll_des']
        signals['pitch_des'] = self.jk.signals['pitch_des']
        self._state_pub.publish(self._state_cdr(t_ns, signals))

    _hold = None

    def report_counters(self, **extra):
        """Add the count of ticks flown in the fallback hover."""
        super().report_counters(fallback_ticks=self.fallback_ticks, **extra)


def main(args=None):
    """Run the autopilot node."""
    raise SystemExit(run_node(lambda: AutopilotNode(), args))


if __name__ == '__main__':
    main()
