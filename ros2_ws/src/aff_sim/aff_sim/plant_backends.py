"""
The plant's dynamics backends: one class per fidelity level behind one small interface.

Each backend names its actuator channels, holds a command before the first one arrives,
advances by ``dt`` and reports its state in the cores' conventions (NED/FRD, SI). A fidelity
level is a plant model of the registry ``aff_sitl.plants`` (:data:`aff_common.plugins.PLANTS`,
:class:`aff_common.plugins.PlantPlugin`); the two here, :data:`POINT_MASS` and
:data:`HELICOPTER`, are registered by this package's ``setup.py``. :class:`PlantTick` is the
plant node's tick (:mod:`aff_common.tick`): the backend of the chosen model, the command
hold, the end of the run and the outputs. The plant node does the ROS side and the run
control; these classes never see a message.
"""

import numpy as np

from aff_common.lockstep import NS_PER_S
from aff_common.plugins import PLANTS
from aff_common.state import VehicleState
from aff_common.tick import Held

from .helicopter.model import A1, ACT, B1, DivergenceError, POS, vehicle_state
from .point_mass import PointMassPlant


class PointMassBackend:
    """
    Fidelity ``point_mass``: the paper's guidance-design model (a named simplification).

    Channels: ``velocity_north``, ``velocity_east`` [m/s], ``heading`` [rad, from North].
    """

    channels = ('velocity_north', 'velocity_east', 'heading')

    def __init__(self, params, north, east, heading):
        self.model = PointMassPlant(params, (north, east, 0.0), heading)

    def hold_command(self):
        """Before any command: zero velocity, keep the heading."""
        return {'velocity_north': 0.0, 'velocity_east': 0.0, 'heading': self.model.heading}

    def step(self, command, dt):
        """Advance by ``dt`` [s] with ``command`` held."""
        self.model.step((command['velocity_north'], command['velocity_east']),
                        command['heading'], dt)

    def vehicle_state(self):
        """Return the VehicleState (level attitude at the heading, kept exact)."""
        m = self.model
        return VehicleState.from_euler(m.position_ned, m.velocity_ned, (0.0, 0.0, m.heading),
                                       (0.0, 0.0, m.yaw_rate))

    def rotor_state(self):
        """No rotor: nothing to publish."""
        return None


class HelicopterBackend:
    """
    Fidelity ``helicopter``: the nonlinear 6-DOF R-Max-class model (:mod:`aff_sim.helicopter`).

    Starts trimmed in hover at the initial position, altitude and heading. Channels
    ``collective`` [rad blade pitch], ``lateral_cyclic``, ``longitudinal_cyclic``
    [normalised stick, -1..1], ``pedal`` [rad tail-rotor blade pitch]. Out-of-range or
    non-finite channels are clipped or held by the model and counted (``command_faults``);
    a divergent state raises :class:`aff_sim.helicopter.DivergenceError`.
    """

    channels = ('collective', 'lateral_cyclic', 'longitudinal_cyclic', 'pedal')

    def __init__(self, params_name, wind_params, north, east, altitude, heading):
        from .helicopter import HelicopterModel, load_params, trim
        model = HelicopterModel(load_params(params_name), wind=wind_params)
        x = np.array(trim(model, speed=0.0, heading=heading, altitude=altitude).state)
        x[POS] = (north, east, -altitude)
        self._start(model, x)

    @classmethod
    def from_state(cls, model, x0):
        """Return a backend flying ``model`` from the state vector ``x0`` (for studies)."""
        backend = cls.__new__(cls)
        backend._start(model, np.array(x0, dtype=float))
        return backend

    def _start(self, model, x):
        self.model, self.x = model, x
        self._hold = dict(zip(self.channels, (float(v) for v in x[ACT])))

    def hold_command(self):
        """Before any command: the servo positions at the start (the hover trim controls)."""
        return self._hold

    def step(self, command, dt):
        """Advance by ``dt`` [s] (RK4, 2 ms sub-steps inside the model)."""
        self.x = self.model.step(self.x, [command[c] for c in self.channels], dt)

    def vehicle_state(self):
        """Return the VehicleState of the rigid body."""
        return vehicle_state(self.x)

    def rotor_state(self):
        """Return the rotor and actuator channels for analysis (SI)."""
        out = self.model.outputs(self.x)
        x = self.x
        return {
            'a1': x[A1], 'b1': x[B1],
            **{f'servo_{name}': value for name, value in zip(self.channels, x[ACT])},
            'thrust_main': out['thrust_main'], 'thrust_tail': out['thrust_tail'],
            'torque_main': out['torque_main'], 'power': out['power'],
            'command_faults': float(sum(self.model.command_faults.values())),
        }


class _BuiltinPlant:
    """A plant model of this package (its parameters are the plant node's own sections)."""

    params_type = None
    schema_fields = ()

    def __init__(self, name, backend, rotor_state, wind):
        self.name, self._backend = name, backend
        self.channels = backend.channels
        self.rotor_state, self.wind = rotor_state, wind

    def params_from_config(self, mapping):
        """Return None: the model's parameters are the node's own."""
        return None

    def validate(self, params, plant):
        """Check the helicopter's parameter set (a missing or bad one: ConfigError now)."""
        if self._backend is HelicopterBackend:
            from .helicopter import load_params
            load_params(plant.helicopter_params)

    def make_backend(self, params, plant):
        """Return the backend at the start ``plant`` (``aff_sim.plant_node.build``) names."""
        if self._backend is HelicopterBackend:
            return HelicopterBackend(plant.helicopter_params, plant.wind, plant.north,
                                     plant.east, plant.altitude, plant.heading)
        return PointMassBackend(plant.point_mass, plant.north, plant.east, plant.heading)


POINT_MASS = _BuiltinPlant('point_mass', PointMassBackend, rotor_state=False, wind=False)
"""The paper's guidance-design model (``point_mass.`` its parameters; no wind)."""
HELICOPTER = _BuiltinPlant('helicopter', HelicopterBackend, rotor_state=True, wind=True)
"""The 6-DOF R-Max-class model (``helicopter_params``, ``initial_altitude``, ``wind.``)."""


class PlantModelDiverged(Exception):
    """
    The plant's model diverged at a tick: the run stops (the node's ``PlantDiverged``).

    ``str()`` is the one-line reason of the run (fidelity, sim time); ``reason`` is the
    model's own (:class:`aff_sim.helicopter.DivergenceError`), for ``failed <reason>``.
    """

    def __init__(self, message, reason):
        super().__init__(message)
        self.reason = reason


class PlantTick:
    """
    The plant node's tick: integrate the vehicle one period on the actuator command.

    ``params`` are the plant node's validated parameters (``aff_sim.plant_node.build``:
    ``fidelity``, the model's own ``model_params``, the start, ``period_ns``, ``end_tick``,
    ``publish_clock``, ...).

    ``tick(t_ns, actuators)``: ``actuators`` the command of tick ``t_ns`` [ns] (``{channel:
    value}`` in the backend's channels; None if rejected, then the last valid command is
    held, before any the backend's :meth:`hold_command`). Advances the model from ``t_ns``
    to ``t_ns + period`` and returns the state at the end of the step (the node stamps it
    one period on): ``{'state': VehicleState}`` (NED/FRD), ``'clock': None`` with
    ``publish_clock``, and ``'rotor': {channel: value}`` if the model has one. At the end
    tick (``t_ns >= end_tick * period``) it does not step, returns ``{}`` and
    :attr:`finished` becomes True. A divergent model raises :class:`PlantModelDiverged`.
    """

    def __init__(self, params):
        self.params = params
        self.backend = PLANTS.get(params.fidelity, 'plant.fidelity').make_backend(
            params.model_params, params)
        self.period_ns = params.period_ns
        self.dt = params.period_ns / NS_PER_S
        self.end_ns = params.end_tick * params.period_ns
        self.finished = False
        self._command = Held()

    def state_at_start(self):
        """Return the outputs of the initial state, stamped 0 (what the run starts with)."""
        return self._outputs()

    def tick(self, t_ns, actuators):
        """Step tick ``t_ns`` [ns] to ``t_ns + period``; return its outputs (see the class)."""
        command = self._command.update(actuators)
        if t_ns >= self.end_ns:
            self.finished = True
            return {}
        try:
            self.backend.step(command or self.backend.hold_command(), self.dt)
        except DivergenceError as exc:
            raise PlantModelDiverged(
                f'plant: the {self.params.fidelity} model diverged at t = '
                f'{t_ns / NS_PER_S:.2f} s: {exc}', str(exc)) from None
        return self._outputs()

    def _outputs(self):
        outputs = {'state': self.backend.vehicle_state()}
        if self.params.publish_clock:
            outputs['clock'] = None  # the clock is the stamp itself
        rotor = self.backend.rotor_state()
        if rotor is not None:
            outputs['rotor'] = rotor
        return outputs

    def counters(self):
        """Return the tick's counters (none of its own)."""
        return {}
