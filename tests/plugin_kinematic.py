"""
A plant model and its autopilot as plug-ins, for tests/test_plugins.py (not installed).

``kinematic``: the follower's velocity is the commanded one at once (no dynamics at all), at
the commanded heading; its autopilot is the point-mass tracker with a gain of its own
(``autopilot.kinematic.gain_scale`` scales the tracker's position gain). NED, SI.
"""

import dataclasses

import numpy as np

from aff_autopilot.autopilot_tick import PointMassLaw
from aff_common.config import dataclass_from_config
from aff_common.state import VehicleState


class KinematicBackend:
    """Position integrates the commanded velocity exactly; the heading is the commanded one."""

    def __init__(self, north, east, heading):
        self.position = np.array([north, east, 0.0])
        self.velocity = np.zeros(3)
        self.heading = heading

    def hold_command(self):
        return {'velocity_north': 0.0, 'velocity_east': 0.0, 'heading': self.heading}

    def step(self, command, dt):
        self.velocity = np.array([command['velocity_north'], command['velocity_east'], 0.0])
        self.position = self.position + self.velocity * dt
        self.heading = command['heading']

    def vehicle_state(self):
        return VehicleState.from_euler(self.position, self.velocity, (0.0, 0.0, self.heading),
                                       (0.0, 0.0, 0.0))

    def rotor_state(self):
        return None


class _Plant:
    name = 'kinematic'
    params_type = None
    schema_fields = ()
    channels = ('velocity_north', 'velocity_east', 'heading')
    rotor_state = False
    wind = False

    def params_from_config(self, mapping):
        return None

    def validate(self, params, plant):
        pass

    def make_backend(self, params, plant):
        return KinematicBackend(plant.north, plant.east, plant.heading)


@dataclasses.dataclass(frozen=True)
class KinematicAutopilotParams:
    gain_scale: float = 1.0

    @classmethod
    def from_config(cls, mapping):
        return dataclass_from_config(cls, 'autopilot.kinematic', mapping,
                                     ranges={'gain_scale': (0.0, None, True)})


class _Autopilot:
    name = 'kinematic'
    params_type = KinematicAutopilotParams
    schema_fields = ('gain_scale',)
    state_output = False
    run_defaults = {}

    def params_from_config(self, mapping):
        return KinematicAutopilotParams.from_config(mapping)

    def validate(self, params, autopilot):
        pass

    def make_law(self, params, autopilot):
        tracker = dataclasses.replace(autopilot.tracker,
                                      position_gain=autopilot.tracker.position_gain
                                      * params.gain_scale)
        return PointMassLaw(tracker)


PLANT = _Plant()
AUTOPILOT = _Autopilot()
