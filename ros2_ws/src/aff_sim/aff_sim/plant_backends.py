"""
The plant's dynamics backends: one class per fidelity level behind one small interface.

Each backend names its actuator channels, holds a command before the first one arrives,
advances by ``dt`` and reports its state in the cores' conventions (NED/FRD, SI). The plant
node does the ROS side; these classes never see a message.
"""

import numpy as np

from aff_common.frames import quat_from_euler, quat_to_dcm
from aff_common.ros.conversions import VehicleState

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
        """Return the VehicleState (level attitude at the heading)."""
        m = self.model
        return VehicleState(m.position_ned, m.velocity_ned,
                            quat_from_euler(0.0, 0.0, m.heading), (0.0, 0.0, m.yaw_rate))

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
        self.model = HelicopterModel(load_params(params_name), wind=wind_params)
        tr = trim(self.model, speed=0.0, heading=heading, altitude=altitude)
        self.trim = tr
        x = np.array(tr.state, dtype=float)
        x[0:3] = (north, east, -altitude)
        self.x = x

    def hold_command(self):
        """Before any command: the hover trim controls."""
        return dict(zip(self.channels, (float(v) for v in self.trim.controls)))

    def step(self, command, dt):
        """Advance by ``dt`` [s] (RK4, 2 ms sub-steps inside the model)."""
        self.x = self.model.step(self.x, [command[c] for c in self.channels], dt)

    def vehicle_state(self):
        """Return the VehicleState of the rigid body."""
        x = self.x
        q = x[6:10]
        return VehicleState(x[0:3], quat_to_dcm(q) @ x[3:6], q, x[10:13])

    def rotor_state(self):
        """Return the rotor and actuator channels for analysis (SI)."""
        out = self.model.outputs(self.x)
        x = self.x
        return {
            'a1': x[13], 'b1': x[14],
            'servo_collective': x[15], 'servo_lateral_cyclic': x[16],
            'servo_longitudinal_cyclic': x[17], 'servo_pedal': x[18],
            'thrust_main': out['thrust_main'], 'thrust_tail': out['thrust_tail'],
            'torque_main': out['torque_main'], 'power': out['power'],
            'command_faults': float(sum(self.model.command_faults.values())),
        }
