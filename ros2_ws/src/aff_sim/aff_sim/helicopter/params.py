"""
Parameter sets of the 6-DOF helicopter model (ROS-free).

A parameter set is a YAML file with one mapping per section (``body``, ``main_rotor``,
``tail_rotor``, ``fuselage``, ``vertical_fin``, ``horizontal_fin``, ``actuators``,
``atmosphere``) plus a ``name``. Every key of every section must be given: a set is a complete
description of a vehicle, so a missing key is as much an error as an unknown one. Both raise
:class:`aff_common.config.ConfigError` naming the key. Shipped sets live in ``params/``:
``rmax`` (the R-Max-class set of docs/paper-notes.md §5.7, the default) and ``xcell`` (Gavrilets'
X-Cell 60, docs/paper-notes.md §5.6/§5.9).

Units are SI; angles in rad. Body axes are FRD with the origin at the centre of gravity;
``*_arm`` lengths are measured aft of the CG and ``*_height`` lengths above it.
"""

import dataclasses
import math
import os
import typing

import yaml

from aff_common.config import check_choice, check_keys, check_number, ConfigError

PARAMS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'params')
"""Directory of the shipped parameter files."""

DEFAULT_PARAMS = 'rmax'
"""Name of the default parameter set."""

_POS = (0.0, None, True)       # > 0
_NONNEG = (0.0, None, False)   # >= 0
_FRACTION = (0.0, 1.0, False)  # [0, 1]
_ANY = (None, None, False)


def _section_from_config(cls, section, mapping):
    """Build the frozen dataclass ``cls`` from ``mapping``: every field required, none unknown."""
    if not isinstance(mapping, dict):
        raise ConfigError(f'{section}: expected a mapping, got {mapping!r}')
    fields = dataclasses.fields(cls)
    names = [f.name for f in fields]
    check_keys(section, mapping, names)
    missing = [n for n in names if n not in mapping]
    if missing:
        raise ConfigError(f'{section}: missing key {missing[0]!r}; required keys: '
                          f'{", ".join(names)}')
    values = {}
    for f in fields:
        value = mapping[f.name]
        meta = f.metadata
        if 'choices' in meta:
            values[f.name] = check_choice(section, f.name, value, meta['choices'])
        elif f.type in (int, 'int'):
            value = check_number(section, f.name, value, *meta.get('range', _ANY))
            if not value.is_integer():
                raise ConfigError(f'{section}.{f.name}: expected a whole number, got {value!r}')
            values[f.name] = int(value)
        else:
            values[f.name] = check_number(section, f.name, value, *meta.get('range', _ANY))
    obj = cls(**values)
    check = getattr(obj, '_check', None)
    if check is not None:
        check(section)
    return obj


def _num(low_high_open=_ANY):
    """Declare a numeric field with its allowed range ``(low, high, low_open)``."""
    return dataclasses.field(metadata={'range': low_high_open})


@dataclasses.dataclass(frozen=True)
class BodyParams:
    """
    Rigid-body mass properties.

    Attributes
    ----------
    mass : float
        Take-off mass [kg], > 0.
    ixx, iyy, izz : float
        Principal moments of inertia about the CG [kg m^2; FRD], > 0 (I_xz neglected).

    """

    mass: float = _num(_POS)
    ixx: float = _num(_POS)
    iyy: float = _num(_POS)
    izz: float = _num(_POS)

    def _check(self, section):
        # Triangle inequality of principal inertias: otherwise the body is unphysical.
        a, b, c = self.ixx, self.iyy, self.izz
        if a > b + c or b > a + c or c > a + b:
            raise ConfigError(f'{section}: inertias ({a}, {b}, {c}) violate the triangle '
                              'inequality (each must be <= the sum of the other two)')


@dataclasses.dataclass(frozen=True)
class MainRotorParams:
    """
    Main rotor, Gavrilets-type (docs/paper-notes.md §5.3, §5.9).

    Attributes
    ----------
    radius : float
        Blade radius R [m], > 0.
    blades : int
        Number of blades N_b, >= 1.
    chord : float
        Blade chord c [m], > 0.
    omega : float
        Rotor speed Omega, held by the ideal governor [rad/s], > 0.
    lift_slope : float
        Blade lift-curve slope a [1/rad], > 0.
    cd0 : float
        Blade profile-drag coefficient C_D0 [-], >= 0.
    twist : float
        Linear blade twist theta_tw, tip minus root [rad].
    ct_max : float
        Thrust-coefficient clip |C_T| <= ct_max [-], > 0.
    wake_factor : float
        Non-ideal wake contraction eta_w in lambda0 = C_T / (2 eta_w sqrt(...)) [-], > 0.
    induced_power_factor : float
        kappa_i multiplying the induced torque C_T lambda0 [-], > 0 (1.15 typical).
    hub_height : float
        Hub above the CG, h_mr [m].
    hub_x : float
        Hub forward of the CG [m].
    hub_stiffness : float
        Effective hub (plus stabiliser-bar) spring K_beta [N m/rad], >= 0.
    flap_time_constant : float
        Tip-path-plane time constant tau_e = 16/(gamma_fb Omega) [s], > 0.
    lon_gain : float
        A_lon: TPP tilt per unit of normalised longitudinal cyclic [rad], > 0.
    lat_gain : float
        B_lat: TPP tilt per unit of normalised lateral cyclic [rad], > 0.
    speed_flap_gain : float
        K_mu, stabiliser-bar scaling of the speed (advance-ratio) flapping terms [-], >= 0.
    rotation : str
        ``cw`` or ``ccw`` seen from above. ``cw`` gives a nose-left torque reaction
        (N = -Q) and a tail-rotor thrust to the left.

    """

    radius: float = _num(_POS)
    blades: int = _num((1.0, None, False))
    chord: float = _num(_POS)
    omega: float = _num(_POS)
    lift_slope: float = _num(_POS)
    cd0: float = _num(_NONNEG)
    twist: float = _num((-0.5, 0.5, False))
    ct_max: float = _num(_POS)
    wake_factor: float = _num(_POS)
    induced_power_factor: float = _num(_POS)
    hub_height: float = _num()
    hub_x: float = _num()
    hub_stiffness: float = _num(_NONNEG)
    flap_time_constant: float = _num(_POS)
    lon_gain: float = _num(_POS)
    lat_gain: float = _num(_POS)
    speed_flap_gain: float = _num(_NONNEG)
    rotation: str = dataclasses.field(metadata={'choices': ('cw', 'ccw')})

    @property
    def solidity(self):
        """Solidity sigma = N_b c / (pi R) [-]."""
        return self.blades * self.chord / (math.pi * self.radius)


@dataclasses.dataclass(frozen=True)
class TailRotorParams:
    """
    Tail rotor, same thrust/inflow iteration as the main rotor (docs/paper-notes.md §5.4, §5.9).

    Attributes
    ----------
    radius, chord : float
        Blade radius and chord [m], > 0.
    blades : int
        Number of blades, >= 1.
    gear_ratio : float
        n_tr = Omega_tr / Omega_mr [-], > 0.
    lift_slope, cd0, ct_max, wake_factor, induced_power_factor : float
        As for the main rotor (no twist).
    arm : float
        Hub aft of the CG, l_tr [m], > 0.
    height : float
        Hub above the CG, h_tr [m].
    blockage : float
        Fin-blockage factor f_t multiplying the thrust [-], in (0, 1]
        (Gavrilets: 1 - 3/4 S_vf/(pi R_tr^2); 1 for no blockage).

    """

    radius: float = _num(_POS)
    blades: int = _num((1.0, None, False))
    chord: float = _num(_POS)
    gear_ratio: float = _num(_POS)
    lift_slope: float = _num(_POS)
    cd0: float = _num(_NONNEG)
    ct_max: float = _num(_POS)
    wake_factor: float = _num(_POS)
    induced_power_factor: float = _num(_POS)
    arm: float = _num(_POS)
    height: float = _num()
    blockage: float = _num((0.0, 1.0, True))

    @property
    def solidity(self):
        """Solidity sigma_tr [-]."""
        return self.blades * self.chord / (math.pi * self.radius)


@dataclasses.dataclass(frozen=True)
class FuselageParams:
    """
    Fuselage flat-plate drag areas acting at the CG.

    Attributes
    ----------
    area_x, area_y, area_z : float
        Effective frontal, side and vertical drag areas S_x, S_y, S_z [m^2], >= 0.

    """

    area_x: float = _num(_NONNEG)
    area_y: float = _num(_NONNEG)
    area_z: float = _num(_NONNEG)


@dataclasses.dataclass(frozen=True)
class VerticalFinParams:
    """
    Vertical fin.

    Attributes
    ----------
    area : float
        Fin area S_vf [m^2], >= 0.
    lift_slope : float
        C_L,alpha of the fin [1/rad], >= 0.
    arm, height : float
        Fin centre aft of and above the CG [m].
    wash_fraction : float
        Fraction epsilon of the fin immersed in the tail-rotor wash [-], in [0, 1].

    """

    area: float = _num(_NONNEG)
    lift_slope: float = _num(_NONNEG)
    arm: float = _num()
    height: float = _num()
    wash_fraction: float = _num(_FRACTION)


@dataclasses.dataclass(frozen=True)
class HorizontalFinParams:
    """
    Horizontal stabiliser (outside the main-rotor wake in this model).

    Attributes
    ----------
    area : float
        Stabiliser area S_ht [m^2], >= 0.
    lift_slope : float
        C_L,alpha [1/rad], >= 0.
    arm : float
        Centre aft of the CG, l_ht [m].

    """

    area: float = _num(_NONNEG)
    lift_slope: float = _num(_NONNEG)
    arm: float = _num()


@dataclasses.dataclass(frozen=True)
class ActuatorParams:
    """
    Servo actuators: first-order lag with rate and position limits, per channel.

    Channels and units: collective = main-rotor blade pitch [rad]; lateral and longitudinal
    cyclic = normalised stick in [-1, 1] (TPP tilt = gain x stick, see ``MainRotorParams``);
    pedal = tail-rotor blade pitch [rad].

    Attributes
    ----------
    time_constant : float
        Servo lag tau [s], > 0 (2 zeta / omega_n of the second-order servo).
    collective_min, collective_max : float
        Collective range [rad].
    pedal_min, pedal_max : float
        Tail-rotor pitch range [rad].
    collective_rate, cyclic_rate, pedal_rate : float
        Rate limits [rad/s], [1/s], [rad/s], > 0.

    """

    time_constant: float = _num(_POS)
    collective_min: float = _num()
    collective_max: float = _num()
    pedal_min: float = _num()
    pedal_max: float = _num()
    collective_rate: float = _num(_POS)
    cyclic_rate: float = _num(_POS)
    pedal_rate: float = _num(_POS)

    def _check(self, section):
        for lo, hi in (('collective_min', 'collective_max'), ('pedal_min', 'pedal_max')):
            if getattr(self, lo) >= getattr(self, hi):
                raise ConfigError(f'{section}.{lo}: must be < {hi} ({getattr(self, hi)}), '
                                  f'got {getattr(self, lo)}')

    @property
    def lower(self):
        """Lower command limits ``(collective, lateral, longitudinal, pedal)``."""
        return (self.collective_min, -1.0, -1.0, self.pedal_min)

    @property
    def upper(self):
        """Upper command limits ``(collective, lateral, longitudinal, pedal)``."""
        return (self.collective_max, 1.0, 1.0, self.pedal_max)

    @property
    def rates(self):
        """Rate limits ``(collective, lateral, longitudinal, pedal)``."""
        return (self.collective_rate, self.cyclic_rate, self.cyclic_rate, self.pedal_rate)


@dataclasses.dataclass(frozen=True)
class AtmosphereParams:
    """
    ISA troposphere.

    Attributes
    ----------
    origin_altitude : float
        Altitude of the NED origin above mean sea level [m], in [-500, 10000].
    temperature_offset : float
        ISA temperature deviation [K], in [-60, 60].

    """

    origin_altitude: float = _num((-500.0, 10000.0, False))
    temperature_offset: float = _num((-60.0, 60.0, False))


_SECTIONS = {
    'body': BodyParams,
    'main_rotor': MainRotorParams,
    'tail_rotor': TailRotorParams,
    'fuselage': FuselageParams,
    'vertical_fin': VerticalFinParams,
    'horizontal_fin': HorizontalFinParams,
    'actuators': ActuatorParams,
    'atmosphere': AtmosphereParams,
}


@dataclasses.dataclass(frozen=True)
class HelicopterParams:
    """
    A complete helicopter parameter set (see the section classes for fields and units).

    Use ``dataclasses.replace`` on a section and on this object to derive variants.

    """

    name: str
    body: BodyParams
    main_rotor: MainRotorParams
    tail_rotor: TailRotorParams
    fuselage: FuselageParams
    vertical_fin: VerticalFinParams
    horizontal_fin: HorizontalFinParams
    actuators: ActuatorParams
    atmosphere: AtmosphereParams

    @classmethod
    def from_config(cls, mapping, section='helicopter'):
        """
        Build a parameter set from a mapping (a parsed YAML file).

        Raises
        ------
        ConfigError
            On an unknown, missing, mistyped or out-of-range key (the message names it).

        """
        if not isinstance(mapping, dict):
            raise ConfigError(f'{section}: expected a mapping, got {type(mapping).__name__}')
        allowed = ['name'] + list(_SECTIONS)
        check_keys(section, mapping, allowed)
        missing = [k for k in allowed if k not in mapping]
        if missing:
            raise ConfigError(f'{section}: missing key {missing[0]!r}; required keys: '
                              f'{", ".join(allowed)}')
        name = mapping['name']
        if not isinstance(name, str):
            raise ConfigError(f'{section}.name: expected a string, got {name!r}')
        values = {key: _section_from_config(kind, f'{section}.{key}', mapping[key])
                  for key, kind in _SECTIONS.items()}
        return cls(name=name, **values)


def available_params():
    """Return the names of the shipped parameter sets (sorted)."""
    return sorted(f[:-5] for f in os.listdir(PARAMS_DIR) if f.endswith('.yaml'))


def load_params(name_or_path: typing.Union[str, os.PathLike] = DEFAULT_PARAMS):
    """
    Load a parameter set by shipped name (``rmax``, ``xcell``) or by YAML file path.

    A string without a path separator or ``.yaml``/``.yml`` suffix is taken as a name.

    Raises
    ------
    ConfigError
        If the name is unknown, the file is missing or unreadable, or its content is invalid.

    """
    text = os.fspath(name_or_path)
    is_path = (os.sep in text or '/' in text or text.endswith(('.yaml', '.yml')))
    if is_path:
        path = text
    else:
        names = available_params()
        if text not in names:
            raise ConfigError(f'helicopter.params: unknown parameter set {text!r}; choose one '
                              f'of: {", ".join(names)}, or give a path to a YAML file')
        path = os.path.join(PARAMS_DIR, text + '.yaml')
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except OSError as exc:
        raise ConfigError(f'helicopter.params: cannot read {path!r}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        raise ConfigError(f'helicopter.params: {path!r} is not valid YAML: '
                          f'{str(exc).splitlines()[0]}') from None
    return HelicopterParams.from_config(data, section=os.path.basename(path))
