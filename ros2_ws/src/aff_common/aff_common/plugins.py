"""
Plug-ins: guidance laws and LOS sensor models, found through entry-point groups.

A plug-in is one object, found through an entry point of the installed distributions
(``importlib.metadata``); nothing in the workspace has to change to fly a new one. Each group
is a :class:`Registry`:

* :data:`GUIDANCE_LAWS` (group ``aff_sitl.guidance_laws``, :class:`GuidanceLawPlugin`): the
  entry point's name is the law's name, the guidance node's ``mode`` (``aff-sitl run
  --guidance``, a campaign's ``guidance`` factor). The built-in laws (adaptive, proportional,
  acceleration) are registered the same way, by ``aff_guidance``'s ``setup.py``.
* :data:`LOS_SENSORS` (group ``aff_sitl.los_sensors``, :class:`LosSensorPlugin`): the LOS
  sensor node's ``model`` (a campaign factor ``los_sensor.model``); the built-in world-frame
  and camera sensors are the model ``standard``, registered by ``aff_sensors``.
* :data:`PLANTS` and :data:`AUTOPILOTS` (groups ``aff_sitl.plants``, ``aff_sitl.autopilots``:
  :class:`PlantPlugin`, :class:`AutopilotPlugin`): a fidelity level is a plant model and the
  autopilot of the same name (``aff-sitl run --plant NAME``, ``plant.fidelity``); the point
  mass and the helicopter are registered by ``aff_sim`` and ``aff_autopilot``.

A plug-in's own parameters are its node's parameters under the section ``<name>.``
(``guidance.pd_range.kp``, ``los_sensor.<model>.<field>``), declared from its dataclass:
settable in a ``--config`` parameter file and as a campaign factor. Only entry-point
metadata is read to list the names; a plug-in's module is imported when it is asked for or
its parameter section is needed (docs/plugins.md). ROS-free.
"""

import dataclasses
import importlib.metadata
from typing import Optional, Protocol, runtime_checkable

from .config import ConfigError

GROUP = 'aff_sitl.guidance_laws'
"""The entry-point group of the guidance laws."""
LOS_GROUP = 'aff_sitl.los_sensors'
"""The entry-point group of the LOS sensor models."""
PLANT_GROUP = 'aff_sitl.plants'
"""The entry-point group of the follower's plant models (the fidelity levels)."""
AUTOPILOT_GROUP = 'aff_sitl.autopilots'
"""The entry-point group of the autopilots (one per plant model, of the same name)."""


@runtime_checkable
class GuidanceCore(Protocol):
    """
    What :class:`aff_guidance.guidance_tick.GuidanceTick` calls on a law's core each tick.

    ``step(t, dt, meas)``: ``t`` the tick time [s], ``dt`` the guidance step [s], ``meas`` an
    :class:`aff_guidance.interface.GuidanceMeasurement` (NED; a NaN range or LOS angle is a
    dropped LOS sample, which the law holds through); returns an
    :class:`aff_guidance.interface.GuidanceOutput` whose ``signals`` include ``R_com`` [m]
    (the summary's range error is ``R - R_com``). ``restart()``: the inputs were too old
    (the tick sent no command); the next ``step`` starts again from its sample.
    """

    def step(self, t, dt, meas):
        """Return the GuidanceOutput of one tick."""

    def restart(self):
        """Start again from the next valid sample (after a fall-back)."""


@runtime_checkable
class GuidanceLawPlugin(Protocol):
    """
    What a guidance law registered in :data:`GROUP` provides.

    Attributes
    ----------
    name : str
        The law's name, equal to its entry point's name (a valid parameter prefix: letters,
        digits and ``_``).
    params_type : type or None
        The frozen dataclass of the law's own parameters (SI; every field with a default of
        type bool, int, float, str or tuple of float), declared as the guidance node's
        parameters ``<name>.<field>``; None: the law has no parameters of its own (the
        built-in laws, whose parameters are the node's).
    schema_fields : tuple of str
        The fields of ``params_type`` that are node parameters (all, usually). A field's
        ``metadata['doc']``, if given, is its parameter's description.

    """

    name: str
    params_type: Optional[type]
    schema_fields: tuple

    def params_from_config(self, mapping, units):
        """
        Return ``params_type`` from ``{field: value}`` (the section's parameters given).

        ``units`` is the guidance node's ``units`` (``si`` or ``ft``: convert lengths here,
        once). Raise :class:`aff_common.config.ConfigError` naming
        ``guidance.<name>.<field>`` for an unknown field, a wrong type or a value out of range.
        """

    def make_core(self, params, guidance):
        """
        Return the law's core (:class:`GuidanceCore`) for one follower.

        ``params`` is the law's ``params_type`` (None if it has none), ``guidance`` the node's
        :class:`aff_guidance.params.GuidanceParams` (SI; ``rate_hz`` is the node's rate).
        """


@runtime_checkable
class LosSensorPlugin(Protocol):
    """
    What a LOS sensor model registered in :data:`LOS_GROUP` provides.

    ``name``, ``params_type`` and ``schema_fields`` as for :class:`GuidanceLawPlugin` (the
    parameters are the LOS sensor node's ``<name>.<field>``, SI).
    """

    name: str
    params_type: Optional[type]
    schema_fields: tuple

    def params_from_config(self, mapping):
        """Return ``params_type`` from ``{field: value}``; ConfigError naming a bad field."""

    def make_sensor(self, params, standard, seed):
        """
        Return the model's sensor for one follower, drawing from ``seed`` only.

        ``params`` is the model's ``params_type`` (None if it has none), ``standard`` the
        node's own :class:`aff_sensors.los_sensor.LosSensorParams` (its preset's figures).

        The sensor has ``measure(t_ns, leader, follower, nav)``: the two truths and the
        follower's held navigation state (:class:`aff_common.state.VehicleState`, NED/FRD;
        ``nav`` None before the first), returning the measured ``p_L - p_F`` [m; NED] as a
        sequence of three floats, or None for no measurement this tick; and ``counters()``,
        ``{name: count}`` for the run's summary.
        """


@runtime_checkable
class PlantPlugin(Protocol):
    """
    What a plant model registered in :data:`PLANT_GROUP` provides (a fidelity level).

    ``name`` (the plant node's and the autopilot's ``fidelity``, ``aff-sitl run --plant``),
    ``params_type``, ``schema_fields`` and ``params_from_config(mapping)`` as for
    :class:`LosSensorPlugin` (the plant node's ``<name>.<field>``). ``channels``: the names of
    the actuator channels its autopilot commands (``/follower/actuators``). ``rotor_state``:
    whether it publishes ``/follower/rotor_state`` (``backend.rotor_state()`` not None).
    ``wind``: whether it flies in the plant node's ``wind.`` (else a run with wind is refused).
    """

    name: str
    params_type: Optional[type]
    schema_fields: tuple
    channels: tuple
    rotor_state: bool
    wind: bool

    def params_from_config(self, mapping):
        """Return ``params_type`` from ``{field: value}``; ConfigError naming a bad field."""

    def validate(self, params, plant):
        """Raise ConfigError if ``plant`` (the node's resolved parameters) cannot be flown."""

    def make_backend(self, params, plant):
        """
        Return the model for one follower, from ``plant`` (``aff_sim.plant_node.build``).

        The backend has ``hold_command()`` (the actuators before the first command),
        ``step(command, dt)`` (advance ``dt`` [s] with ``{channel: value}`` held; raise
        :class:`aff_sim.helicopter.DivergenceError` if the state becomes invalid),
        ``vehicle_state()`` (:class:`aff_common.state.VehicleState`, NED/FRD) and
        ``rotor_state()`` (``{channel: value}`` or None).
        """


@runtime_checkable
class AutopilotPlugin(Protocol):
    """
    What an autopilot registered in :data:`AUTOPILOT_GROUP` provides, for the plant of its name.

    ``name``, ``params_type`` (the autopilot node's ``<name>.<field>``), ``schema_fields`` and
    ``params_from_config(mapping)`` as for :class:`LosSensorPlugin`. ``state_output``: whether
    it publishes ``autopilot/state`` (its ``state`` output). ``run_defaults``: ``{node:
    {param: value}}`` a run with this plant starts from (a parameter file overrides them).
    """

    name: str
    params_type: Optional[type]
    schema_fields: tuple
    state_output: bool
    run_defaults: dict

    def params_from_config(self, mapping):
        """Return ``params_type`` from ``{field: value}``; ConfigError naming a bad field."""

    def validate(self, params, autopilot):
        """Raise ConfigError if ``autopilot`` (the node's parameters) cannot be flown."""

    def make_law(self, params, autopilot):
        """
        Return the law for one follower (``autopilot``: the node's resolved parameters).

        The law has ``fly(t_ns, dt, command, nav)``: ``command`` the guidance command in force
        (:class:`aff_common.command.TrajectoryCommand`, NED; None before the first: hold),
        ``nav`` the navigation state; it returns ``{'actuators': {channel: value},
        'rate_command': (p, q, r) [rad/s; FRD] or None, 'flown': the command flown}`` and,
        with ``state_output``, ``'state': {signal: value}``.
        """


def _entry_points(group):
    """Return the entry points of ``group`` (a seam for the tests)."""
    return tuple(importlib.metadata.entry_points(group=group))


def _distribution(ep):
    """Return 'name version' of the distribution that registers ``ep`` (if known)."""
    dist = getattr(ep, 'dist', None)
    if dist is None:
        return 'an unknown distribution'
    try:
        return f'distribution {dist.metadata["Name"]} {dist.version}'
    except Exception:  # noqa: BLE001 - naming the distribution is informative only
        return 'an unknown distribution'


class Registry:
    """
    The plug-ins of one entry-point group: their names, each loaded and checked once.

    Parameters
    ----------
    group : str
        The entry-point group.
    kind : str
        What a plug-in is, for messages (``'guidance law'``).
    factory : str
        The name of the plug-in's method that makes its core (``'make_core'``).
    protocol : str
        The Protocol a plug-in satisfies, for messages.
    order : tuple of str
        Names listed first, in this order (the built-in ones); the others follow by name.

    """

    def __init__(self, group, kind, factory, protocol, order=()):
        self.group, self.kind, self.factory = group, kind, factory
        self.protocol, self.order = protocol, tuple(order)
        self.clear()

    def clear(self):
        """Forget the entry points and the loaded plug-ins (after installing one)."""
        self._found = None
        self._loaded = {}

    def _registered(self):
        """Return ``{name: [entry point, ...]}`` of the group, in name order."""
        if self._found is None:
            self._found = {}
            for ep in sorted(_entry_points(self.group), key=lambda e: (e.name, e.value)):
                self._found.setdefault(ep.name, []).append(ep)
        return self._found

    def names(self):
        """Return the installed names, ``order`` first (no plug-in is imported)."""
        found = self._registered()
        return (tuple(n for n in self.order if n in found)
                + tuple(n for n in sorted(found) if n not in self.order))

    def get(self, name, where):
        """
        Return the loaded plug-in ``name``; ``where`` names the parameter in messages.

        Raises ConfigError: an unknown name (naming the installed ones), or a plug-in that
        fails to load or does not provide the protocol (naming its distribution and error).
        """
        if name not in self._registered():
            installed = ', '.join(self.names()) or (
                f'none (the entry-point group {self.group} is empty: make venv)')
            raise ConfigError(f'{where}: unknown {self.kind} {name!r}; installed: {installed}')
        if name not in self._loaded:
            self._loaded[name] = self._load(name)
        return self._loaded[name]

    def _load(self, name):
        """Load and check ``name``; raise ConfigError (no traceback) if it cannot be used."""
        eps = self._registered()[name]
        if len(eps) > 1:
            raise ConfigError(f'{self.kind} {name!r} is registered more than once ('
                              + '; '.join(f'{e.value} by {_distribution(e)}' for e in eps)
                              + ')')
        ep = eps[0]
        where = f'{self.kind} {name!r} (entry point {ep.value} of {_distribution(ep)})'
        try:
            plugin = ep.load()
        except Exception as exc:  # noqa: BLE001 - any import error is the plug-in's, reported
            raise ConfigError(f'{where}: failed to load: {type(exc).__name__}: {exc}') from None
        missing = [attr for attr in ('name', 'params_type', 'schema_fields',
                                     'params_from_config', self.factory)
                   if not hasattr(plugin, attr)]
        if missing:
            raise ConfigError(f'{where}: does not provide {", ".join(missing)} '
                              f'(aff_common.plugins.{self.protocol}, docs/plugins.md)')
        if plugin.name != name:
            raise ConfigError(f"{where}: its name is {plugin.name!r}, not its entry point's")
        if not name.isidentifier():
            raise ConfigError(f'{where}: the name must be letters, digits and _ (a parameter '
                              'prefix)')
        if plugin.params_type is not None:
            if not dataclasses.is_dataclass(plugin.params_type):
                raise ConfigError(f'{where}: params_type must be a dataclass, got '
                                  f'{plugin.params_type!r}')
            fields = {f.name: f for f in dataclasses.fields(plugin.params_type)}
            for field in plugin.schema_fields:
                if field not in fields or (fields[field].default is dataclasses.MISSING
                                           and fields[field].default_factory
                                           is dataclasses.MISSING):
                    raise ConfigError(f'{where}: schema field {field!r} is not a field with '
                                      f'a default of {plugin.params_type.__name__}')
        return plugin

    def params_of(self, schema, values, name, where, *args):
        """
        Return plug-in ``name``'s own parameters from its node's ``values`` (None: it has none).

        ``schema`` is the node's :class:`aff_common.schema.NodeSchema`, whose plug-in
        sections are this registry's; ``where`` names the node's parameter that chose
        ``name``. Every plug-in section given is checked by its plug-in
        (``params_from_config(section, *args)``), flown or not: a campaign may cross one
        model's parameters with another model.
        """
        own = None
        for prefix in schema.plugin_sections():
            section = schema.section(values, prefix)
            if section or prefix[:-1] == name:
                checked = self.get(prefix[:-1], where).params_from_config(section, *args)
                own = checked if prefix[:-1] == name else own
        return own

    def parameter_sections(self):
        """
        Return ``{'<name>.': (params_type, schema_fields)}`` of the plug-ins with parameters.

        Plug-ins that fail to load are left out here (an unrelated broken plug-in does not
        stop a run); :meth:`get` reports them when they are flown.
        """
        sections = {}
        for name in self.names():
            try:
                plugin = self.get(name, self.group)
            except ConfigError:
                continue
            if plugin.params_type is not None:
                sections[name + '.'] = (plugin.params_type, tuple(plugin.schema_fields))
        return sections


GUIDANCE_LAWS = Registry(GROUP, 'guidance law', 'make_core', 'GuidanceLawPlugin',
                         ('adaptive', 'proportional', 'acceleration'))
"""The guidance laws (the paper's three first)."""

LOS_SENSORS = Registry(LOS_GROUP, 'LOS sensor model', 'make_sensor', 'LosSensorPlugin',
                       ('standard',))
"""The LOS sensor models (the built-in world-frame and camera sensors: ``standard``)."""

PLANTS = Registry(PLANT_GROUP, 'plant model', 'make_backend', 'PlantPlugin',
                  ('point_mass', 'helicopter'))
"""The plant models (the built-in point mass and 6-DOF helicopter first)."""

AUTOPILOTS = Registry(AUTOPILOT_GROUP, 'autopilot', 'make_law', 'AutopilotPlugin',
                      ('point_mass', 'helicopter'))
"""The autopilots, one per plant model (the point-mass tracker, the JK autopilot)."""


def law_names():
    """Return the names of the installed guidance laws (no law is imported)."""
    return GUIDANCE_LAWS.names()


def guidance_law(name, where='guidance.mode'):
    """Return the loaded guidance law ``name`` (:meth:`Registry.get`)."""
    return GUIDANCE_LAWS.get(name, where)


def parameter_sections():
    """Return the guidance laws' parameter sections (:meth:`Registry.parameter_sections`)."""
    return GUIDANCE_LAWS.parameter_sections()


def clear_cache():
    """Forget every registry's entry points and plug-ins (after installing one)."""
    for registry in (GUIDANCE_LAWS, LOS_SENSORS, PLANTS, AUTOPILOTS):
        registry.clear()
