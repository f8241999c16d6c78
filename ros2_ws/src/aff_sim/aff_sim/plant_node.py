"""
The follower plant node: owns ``/clock`` and publishes the follower's truth.

Two fidelity levels behind the same topics (:mod:`aff_sim.plant_backends`):
``point_mass`` (the paper's guidance-design model, a named simplification) and
``helicopter`` (the nonlinear 6-DOF R-Max-class model, trimmed in hover at the start).
The tick (:class:`aff_sim.plant_backends.PlantTick`) steps the model; the node adds the run
control: the start, realtime pacing, progress and the finish.

Topics
------
Relative names but ``/clock`` and ``/sim/*`` (global); shown as in the graph, which starts
the node in ``/follower``.
out ``/clock`` (rosgraph_msgs/Clock), ``/follower/odom`` (nav_msgs/Odometry, map ENU,
twist in ``follower/base_link`` FLU), ``/follower/rotor_state`` (helicopter only,
sensor_msgs/JointState: flapping, servo positions, thrust, torque, power, command
faults), ``/sim/status`` ('running <t>' every sim second, 'finished <t>' at the end,
'failed <reason>' on divergence; latched);
in ``/follower/actuators`` (sensor_msgs/JointState with the channels of the fidelity),
``/sim/start`` (the orchestrator's go).
"""

import math
from types import SimpleNamespace
import time

from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from aff_common.choices import plant_fidelities
from aff_common.config import check_choice, check_number, ConfigError
from aff_common.plugins import PLANTS
from aff_common.ros.conversions import (clock_writer, joint_state_reader,
                                        joint_state_writer, odometry_writer)
from aff_common.ros.qos import LATCHED_QOS
from aff_common.ros.simnode import NodeFailure, NS_PER_S, period_ns, run_node
from aff_common.ros.ticknode import Binding, In, Out, TickNode
from aff_common.schema import NodeSchema

from .helicopter.atmosphere import WindParams
from .plant_backends import PlantModelDiverged, PlantTick
from .point_mass import PointMassParams, substeps

SCHEMA = NodeSchema('plant', {
    'fidelity': ('point_mass', 'plant model: point_mass, helicopter or an installed plug-in'),
    'duration': (200.0, 'simulated time to run [s]'),
    'initial_north': (-60.96, 'initial position North of the map origin [m]'),
    'initial_east': (0.0, 'initial position East of the map origin [m]'),
    'initial_heading_deg': (0.0, 'initial heading [deg, from North, clockwise]'),
    'realtime_factor': (1.0, 'realtime mode: sim seconds per wall second'),
    'helicopter_params': ('rmax', 'helicopter parameter set: rmax, xcell or a YAML path'),
    'initial_altitude': (20.0, 'helicopter: initial height above the map origin [m]'),
    'publish_clock': (True, 'publish /clock (a formation has one clock source: the first '
                            "follower's plant)"),
}, {'point_mass.': PointMassParams, 'wind.': WindParams},
    plugin_sections=PLANTS.parameter_sections)


def build(values, rate_hz):
    """Validate the plant's parameters; return them resolved (raises ConfigError)."""
    schema = SCHEMA
    cfg = SimpleNamespace(
        fidelity=check_choice('plant', 'fidelity', schema.scalar(values, 'fidelity'),
                              plant_fidelities()),
        duration=check_number('plant', 'duration', schema.scalar(values, 'duration'),
                              0.0, None, True),
        north=check_number('plant', 'initial_north', schema.scalar(values, 'initial_north')),
        east=check_number('plant', 'initial_east', schema.scalar(values, 'initial_east')),
        heading=math.radians(check_number(
            'plant', 'initial_heading_deg', schema.scalar(values, 'initial_heading_deg'))),
        realtime_factor=check_number('plant', 'realtime_factor',
                                     schema.scalar(values, 'realtime_factor'), 0.0, 100.0, True),
        point_mass=PointMassParams.from_config(schema.section(values, 'point_mass.')),
        wind=WindParams.from_config(schema.section(values, 'wind.'), section='plant.wind'),
        helicopter_params=schema.scalar(values, 'helicopter_params'),
        altitude=check_number('plant', 'initial_altitude',
                              schema.scalar(values, 'initial_altitude'), 0.0, 10000.0),
        period_ns=period_ns(rate_hz),
        publish_clock=schema.scalar(values, 'publish_clock'),
    )
    if not isinstance(cfg.publish_clock, bool):
        raise ConfigError(f'plant.publish_clock: expected true or false, got '
                          f'{cfg.publish_clock!r}')
    model = PLANTS.get(cfg.fidelity, 'plant.fidelity')
    cfg.model_params = PLANTS.params_of(SCHEMA, values, cfg.fidelity, 'plant.fidelity')
    model.validate(cfg.model_params, cfg)
    try:
        # The check alone: a plant built here would load its compiled loop for nothing.
        substeps(cfg.point_mass, cfg.period_ns / NS_PER_S)
    except ValueError as exc:
        raise ConfigError(f'plant.rate_hz: {exc}') from None
    duration_ns = round(cfg.duration * NS_PER_S)
    cfg.end_tick = duration_ns // cfg.period_ns
    if cfg.end_tick * cfg.period_ns != duration_ns:
        raise ConfigError(f'plant.duration: {cfg.duration} s is not a whole number of '
                          f'exchange steps ({cfg.period_ns / NS_PER_S} s)')
    return cfg


def _clock_write():
    """Return the /clock port's writer: the clock message of the stamp (no value)."""
    clock = clock_writer()
    return lambda stamp_ns, _value: clock(stamp_ns)


def bind(values, rate_hz, vehicle):
    """
    Return the node's tick and ports (:mod:`aff_common.ros.ticknode`).

    The state of the end of a step is stamped one period on; ``/clock`` only with
    ``publish_clock``, ``rotor_state`` only for a model with one (the helicopter). Publish
    order: odometry and the clock first (what the loop waits for), the rotor state last.
    """
    cfg = build(values, rate_hz)
    tick = PlantTick(cfg)
    model = PLANTS.get(cfg.fidelity, 'plant.fidelity')
    body, period = f'{vehicle}/base_link', cfg.period_ns
    outputs = [Out('state', 'odom', Odometry, odometry_writer(body), period)]
    if cfg.publish_clock:
        outputs.append(Out('clock', '/clock', Clock, _clock_write(), period))
    if model.rotor_state:
        outputs.append(Out('rotor', 'rotor_state', JointState, joint_state_writer(body), period))
    return Binding(tick,
                   (In('actuators', 'actuators', JointState,
                       joint_state_reader(model.channels)),),
                   tuple(outputs))


class PlantDiverged(NodeFailure):
    """The model's state became invalid: the run stops with this one-line reason."""


class PlantNode(TickNode):
    """
    Integrates the follower (:class:`aff_sim.plant_backends.PlantTick`) and drives sim time.

    The node's own part is run control: it starts on ``/sim/start``, paces the ticks by the
    wall clock in realtime mode, reports progress on ``/sim/status`` and finishes the run.
    """

    def __init__(self, **kwargs):
        super().__init__('plant', 100.0, SCHEMA, bind, **kwargs)
        cfg = self.tick.params
        self.fidelity, self.duration = cfg.fidelity, cfg.duration
        self.realtime_factor = cfg.realtime_factor
        self.dt = self.period_ns / NS_PER_S
        self._started = False
        self._finished = False
        self._t_ns = 0  # the stamp of the last state published [ns]
        self._status_pub = self.create_publisher(String, '/sim/status', LATCHED_QOS)
        self.create_subscription(String, '/sim/start', self._on_start, LATCHED_QOS)

    def start_schedule(self):
        """Only the readiness handshake: the plant's own pace starts on /sim/start."""
        realtime, self.time_mode = self.time_mode, 'lockstep'
        super().start_schedule()
        self.time_mode = realtime

    def _on_start(self, _msg):
        if self._started:
            return
        self._started = True
        self._loop_start = time.monotonic()
        self.get_logger().info(f'start: {self.fidelity}, {self.time_mode}, {self.duration} s')
        # The ports stamp a state one period on: the start state is the stamp 0's.
        self.publish_outputs(-self.period_ns, self.tick.state_at_start())
        self._published(0)
        if self.time_mode == 'realtime':
            # Only this node reads the wall clock: it paces /clock for all the others.
            self._wall_start = time.monotonic()
            self.create_timer(self.dt / self.realtime_factor / 4, self._on_wall_timer,
                              clock=self._steady)

    def _published(self, stamp_ns):
        """Note that the state stamped ``stamp_ns`` [ns] is out; each sim second, say so."""
        self._t_ns = stamp_ns
        if stamp_ns % NS_PER_S == 0:  # progress for the orchestrator, once per sim second
            self._status_pub.publish(String(data=f'running {stamp_ns / NS_PER_S:.0f}'))

    def on_tick(self, t_ns, inputs):
        """Lockstep: the actuator command of tick t arrived; integrate to t + dt."""
        try:
            outputs = self.tick.tick(t_ns, inputs['actuators'])
        except PlantModelDiverged as exc:  # stop the run with one clear line; the bag is kept
            self._status_pub.publish(String(data=f'failed {exc.reason}'))
            raise PlantDiverged(str(exc)) from None
        if self.tick.finished:
            self._finish()
            return False
        self.publish_outputs(t_ns, outputs)
        self._published(t_ns + self.period_ns)
        return True

    def _on_wall_timer(self):
        if self._finished:
            return
        sim_due = (time.monotonic() - self._wall_start) * self.realtime_factor
        while not self._finished and (self._t_ns + self.period_ns) / NS_PER_S <= sim_due:
            item = self._inputs[0]
            self.ticks += 1
            self.on_tick(self._t_ns, {'actuators': item.latest if item.has_latest else None})

    def _finish(self):
        if not self._finished:
            self._finished = True
            drain_start = time.monotonic()
            self._loop_wall_s = drain_start - self._loop_start
            if self.time_mode == 'realtime':
                # Everything of ours acknowledged first, so 'finished' means all was delivered.
                # Lockstep needs no wait (up to a DDS heartbeat period, ~3 s): the recorder
                # waits for the last tick of every stamped topic after 'finished <t>'.
                for port, pub in self._out_ports:
                    if port.name in ('state', 'clock'):
                        pub.wait_for_all_acked(Duration(seconds=5.0))
            self._drain_s = time.monotonic() - drain_start
            self._status_pub.publish(String(data=f'finished {self._t_ns / NS_PER_S:.3f}'))
            self.get_logger().info(f'finished at t = {self._t_ns / NS_PER_S:.2f} s')

    def report_counters(self, **extra):
        """Add the loop's own wall time and the final delivery wait to the counters [s]."""
        super().report_counters(loop_wall_s=self._loop_wall_s, drain_s=self._drain_s, **extra)

    _loop_wall_s = None
    _drain_s = None


def main(args=None):
    """Run the plant node."""
    raise SystemExit(run_node(lambda: PlantNode(), args))


if __name__ == '__main__':
    main()
