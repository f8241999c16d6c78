"""
Nonlinear 6-DOF helicopter model (Gavrilets type, R-Max class), trim and linearisation.

ROS-free core (numpy/scipy/PyYAML). SI units; NED world frame and FRD body axes inside; the
attitude quaternion is ``[w, x, y, z]`` body -> NED. See ``model`` for the state and command
layouts and units, ``trim`` for trim/linearisation/inversion, ``atmosphere`` for ISA and wind.

Typical use::

    params = load_params('rmax')
    model = HelicopterModel(params)
    tr = trim(model, speed=0.0)
    x = tr.state
    x = model.step(x, tr.controls, 0.01)
    A, B, state_names, input_names = linearize(model, tr)
    inv = inversion_model(model, tr)   # a_hat, b_hat, z_dc, trim_controls
"""

from .atmosphere import DrydenTurbulence, isa_density, Wind, WindParams
from .model import (
    A1, ACT, B1, DivergenceError, DOWN, HelicopterModel, HelicopterState, INPUT_NAMES, N_INPUTS,
    N_STATES, pack_state, POS, QUAT, RATES, STATE_NAMES, state_from_euler, state_summary,
    STEP_MAX, unpack_state, VEL, vehicle_state,
)
from .params import available_params, DEFAULT_PARAMS, HelicopterParams, load_params
from .trim import (
    InversionModel, inversion_model, LINEAR_INPUT_NAMES, LINEAR_STATE_NAMES, linearize, Mode,
    modes, quasi_static, trim, TrimError, TrimResult,
)

__all__ = [
    'A1', 'ACT', 'B1', 'DOWN', 'POS', 'QUAT', 'RATES', 'VEL',
    'available_params', 'DEFAULT_PARAMS', 'DivergenceError', 'DrydenTurbulence',
    'HelicopterModel', 'HelicopterParams', 'HelicopterState', 'INPUT_NAMES', 'InversionModel',
    'inversion_model', 'isa_density', 'LINEAR_INPUT_NAMES', 'LINEAR_STATE_NAMES', 'linearize',
    'load_params', 'Mode', 'modes', 'N_INPUTS', 'N_STATES', 'pack_state', 'quasi_static',
    'STATE_NAMES', 'state_from_euler', 'state_summary', 'STEP_MAX', 'trim', 'TrimError',
    'TrimResult', 'unpack_state', 'vehicle_state', 'Wind', 'WindParams',
]
