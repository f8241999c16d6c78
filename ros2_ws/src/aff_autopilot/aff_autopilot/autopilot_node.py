"""
The autopilot node (the paper's primary flight computer).

Ticks at its rate (default 100 Hz) on ``/follower/primary/nav/odom`` (same tick) and
``/follower/primary/guidance/command`` (from the uplink; the newest command stamped
strictly before the tick: a real computer's one-sample delay, which also lets guidance and
autopilot run in parallel) and publishes ``/follower/actuators`` (sensor_msgs/JointState).
The names are relative (``nav/odom``, ``guidance/command``, ``actuators``); the graph
starts the node in ``/follower/primary`` and remaps ``actuators`` to the vehicle's
``/follower/actuators``.

``fidelity`` selects the law, matching the plant (an autopilot of the registry
``aff_sitl.autopilots`` of the plant model's name, docs/plugins.md; its own parameters under
``<fidelity>.``):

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
command, until a fresh command arrives (docs/datalink.md). All of this is the node's tick,
:class:`aff_autopilot.autopilot_tick.AutopilotTick`; the node only reads and writes the wire.
"""

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from types import SimpleNamespace

from aff_common.choices import plant_fidelities
from aff_common.config import check_choice, check_number
from aff_common.plugins import AUTOPILOTS
from aff_common.ros.conversions import (command_from_trajectory_cdr, gap_aware,
                                        joint_state_writer, rate_command_writer,
                                        state_from_odometry_cdr)
from aff_common.ros.simnode import period_ns, run_node
from aff_common.ros.ticknode import Binding, In, Out, TickNode
from aff_common.schema import NodeSchema

from .autopilot_tick import AutopilotTick
from .jk_autopilot import JkParams
from .point_mass_tracker import TrackerParams

SCHEMA = NodeSchema('autopilot', {
    'fidelity': ('point_mass', 'plant the law is for: point_mass, helicopter or a plug-in'),
    'command_rate_hz': (50.0, 'rate of the guidance command [Hz]'),
    'helicopter_params': ('rmax', 'helicopter: parameter set of the inversion model'),
    'command_age_limit_s': (0.5, 'hold the last guidance command this long, then hover [s]'),
}, {'': TrackerParams, 'jk.': JkParams}, plugin_sections=AUTOPILOTS.parameter_sections)


def build(values):
    """
    Validate the autopilot parameters; return (fidelity, TrackerParams, JkParams, resolved).

    ``resolved`` holds them with the law's registry entry (``plugin``,
    :data:`aff_common.plugins.AUTOPILOTS`) and its own parameters (``model_params``, section
    ``<fidelity>.``; None for the built-in two).
    """
    fidelity = check_choice('autopilot', 'fidelity', SCHEMA.scalar(values, 'fidelity'),
                            plant_fidelities())
    check_number('autopilot', 'command_age_limit_s',
                 SCHEMA.scalar(values, 'command_age_limit_s'), 0.0)
    cfg = SimpleNamespace(
        fidelity=fidelity, tracker=TrackerParams.from_config(SCHEMA.section(values, '')),
        jk=JkParams.from_config(SCHEMA.section(values, 'jk.')),
        helicopter_params=SCHEMA.scalar(values, 'helicopter_params'),
        command_age_limit_s=SCHEMA.scalar(values, 'command_age_limit_s'),
        plugin=AUTOPILOTS.get(fidelity, 'autopilot.fidelity'),
        model_params=AUTOPILOTS.params_of(SCHEMA, values, fidelity, 'autopilot.fidelity'))
    cfg.plugin.validate(cfg.model_params, cfg)
    return fidelity, cfg.tracker, cfg.jk, cfg


def bind(values, rate_hz, vehicle):
    """Return the node's tick and ports (:mod:`aff_common.ros.ticknode`)."""
    cfg = build(values)[3]
    tick = AutopilotTick(cfg.plugin.make_law(cfg.model_params, cfg), period_ns(rate_hz),
                         cfg.command_age_limit_s)
    inputs = (In('command', 'guidance/command', MultiDOFJointTrajectory,
                 gap_aware(command_from_trajectory_cdr), 'previous',
                 SCHEMA.scalar(values, 'command_rate_hz')),
              In('nav', 'nav/odom', Odometry, state_from_odometry_cdr))
    # The actuators first: the plant waits for them, nobody in the loop waits for the rest.
    outputs = (Out('actuators', 'actuators', JointState, joint_state_writer()),
               Out('rate_command', 'autopilot/rate_command', Vector3Stamped,
                   rate_command_writer(f'{vehicle}/base_link')))
    if cfg.plugin.state_output:
        outputs += (Out('state', 'autopilot/state', JointState, joint_state_writer()),)
    return Binding(tick, inputs, outputs)


class AutopilotNode(TickNode):
    """Turns the guidance command into actuator commands."""

    def __init__(self, **kwargs):
        super().__init__('autopilot', 100.0, SCHEMA, bind, **kwargs)


def main(args=None):
    """Run the autopilot node."""
    raise SystemExit(run_node(lambda: AutopilotNode(), args))


if __name__ == '__main__':
    main()
