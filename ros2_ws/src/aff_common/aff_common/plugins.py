"""
Guidance laws as plug-ins: the registry of the entry-point group ``aff_sitl.guidance_laws``.

A guidance law is one object, found through an entry point of the installed distributions
(``importlib.metadata``); nothing in the workspace has to change to fly a new one. The entry
point's name is the law's name: the value of the guidance node's ``mode`` parameter, of
``aff-sitl run --guidance`` and of a campaign's ``guidance`` factor. The object it points to
satisfies :class:`GuidanceLawPlugin`; the built-in laws (adaptive, proportional,
acceleration) are registered the same way, by ``aff_guidance``'s ``setup.py``
(docs/plugins.md).

A law's own parameters are the guidance node's parameters under the section ``<name>.``
(``pd_range.kp``), declared from its dataclass: settable in a ``--config`` parameter file and
as a campaign factor ``guidance.pd_range.kp``. The node's own parameters
(:class:`aff_guidance.params.GuidanceParams`: ``range_cmd``, ``v_min``, ``v_max``,
``accel_limit``, ...) are handed to every law too.

Only entry-point metadata is read to list the names (:func:`law_names`); a law's module is
imported when the law is asked for (:func:`guidance_law`) or its parameter section is needed
(:func:`parameter_sections`). ROS-free.
"""

import dataclasses
import functools
import importlib.metadata
from typing import Optional, Protocol, runtime_checkable

from .config import ConfigError

GROUP = 'aff_sitl.guidance_laws'
"""The entry-point group of the guidance laws."""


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


def _entry_points():
    """Return the entry points of :data:`GROUP` (a seam for the tests)."""
    return tuple(importlib.metadata.entry_points(group=GROUP))


def _distribution(ep):
    """Return 'name version' of the distribution that registers ``ep`` (if known)."""
    dist = getattr(ep, 'dist', None)
    if dist is None:
        return 'an unknown distribution'
    try:
        return f'distribution {dist.metadata["Name"]} {dist.version}'
    except Exception:  # noqa: BLE001 - naming the distribution is informative only
        return 'an unknown distribution'


@functools.lru_cache(maxsize=None)
def _registered():
    """Return ``{name: [entry point, ...]}`` of the group, in name order."""
    found = {}
    for ep in sorted(_entry_points(), key=lambda e: (e.name, e.value)):
        found.setdefault(ep.name, []).append(ep)
    return found


def law_names():
    """Return the names of the installed guidance laws, sorted (no law is imported)."""
    return tuple(_registered())


def clear_cache():
    """Forget the entry points and the loaded laws (after installing one in this process)."""
    _registered.cache_clear()
    _load.cache_clear()


@functools.lru_cache(maxsize=None)
def _load(name):
    """Load and check law ``name``; raise ConfigError (no traceback) if it cannot be used."""
    eps = _registered()[name]
    if len(eps) > 1:
        raise ConfigError(f'guidance law {name!r} is registered more than once ('
                          + '; '.join(f'{e.value} by {_distribution(e)}' for e in eps) + ')')
    ep = eps[0]
    where = f'guidance law {name!r} (entry point {ep.value} of {_distribution(ep)})'
    try:
        law = ep.load()
    except Exception as exc:  # noqa: BLE001 - any import error is the plug-in's, reported
        raise ConfigError(f'{where}: failed to load: {type(exc).__name__}: {exc}') from None
    missing = [attr for attr in ('name', 'params_type', 'schema_fields', 'params_from_config',
                                 'make_core') if not hasattr(law, attr)]
    if missing:
        raise ConfigError(f'{where}: does not provide {", ".join(missing)} '
                          '(aff_common.plugins.GuidanceLawPlugin, docs/plugins.md)')
    if law.name != name:
        raise ConfigError(f"{where}: its name is {law.name!r}, not its entry point's")
    if not name.isidentifier():
        raise ConfigError(f'{where}: the name must be letters, digits and _ (a parameter '
                          'prefix)')
    if law.params_type is not None:
        if not dataclasses.is_dataclass(law.params_type):
            raise ConfigError(f'{where}: params_type must be a dataclass, got '
                              f'{law.params_type!r}')
        fields = {f.name: f for f in dataclasses.fields(law.params_type)}
        for field in law.schema_fields:
            if field not in fields or (fields[field].default is dataclasses.MISSING
                                       and fields[field].default_factory
                                       is dataclasses.MISSING):
                raise ConfigError(f'{where}: schema field {field!r} is not a field with a '
                                  f'default of {law.params_type.__name__}')
    return law


def guidance_law(name, where='guidance.mode'):
    """
    Return the loaded guidance law ``name`` (a :class:`GuidanceLawPlugin`).

    Raises ConfigError: an unknown name (naming the installed laws), or a law that fails to
    load or does not provide the protocol (naming its distribution and the error).
    """
    if name not in _registered():
        from .choices import guidance_modes  # the paper's three first
        installed = ', '.join(guidance_modes()) or (f'none (the entry-point group {GROUP} is '
                                               'empty: is aff_guidance installed? make venv)')
        raise ConfigError(f'{where}: unknown guidance law {name!r}; installed: {installed}')
    return _load(name)


def parameter_sections():
    """
    Return ``{'<name>.': (params_type, schema_fields)}`` of every installed law with parameters.

    Laws that fail to load are left out here (an unrelated broken plug-in does not stop a
    run); :func:`guidance_law` reports them when they are flown.
    """
    sections = {}
    for name in law_names():
        try:
            law = _load(name)
        except ConfigError:
            continue
        if law.params_type is not None:
            sections[name + '.'] = (law.params_type, tuple(law.schema_fields))
    return sections
