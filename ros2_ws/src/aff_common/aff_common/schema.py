"""
Parameter schemas: one description of a node's parameters for the node and the orchestrator.

A :class:`NodeSchema` lists a node's scalar parameters (name, default, description) and
its parameter sections (a prefix and a frozen dataclass with ``from_config``). The node
declares exactly these ROS parameters; the orchestrator validates a run's configuration
against the same schema and the same ``build`` function before it starts anything, so
a bad value is one clear line and exit code 2 rather than a crashed process.
"""

import dataclasses

from .config import ConfigError, check_keys

COMMON_KEYS = ('time_mode', 'rate_hz', 'expected_subscribers', 'use_sim_time')
"""Parameters every simulation node has (declared by the SimNode base and by rclpy)."""


class NodeSchema:
    """
    The parameters of one node.

    Parameters
    ----------
    node : str
        Node name (the key of the ROS 2 parameter file).
    scalars : dict
        ``{name: (default, description)}``; the default fixes the type.
    sections : dict, optional
        ``{prefix: dataclass}``; parameter ``prefix + field`` feeds ``dataclass.from_config``.
    skip : tuple of str, optional
        Dataclass fields that are not parameters of their own (set by the node, e.g. the
        guidance ``rate_hz``, which is the node's common ``rate_hz``).
    plugin_sections : callable, optional
        ``plugin_sections() -> {prefix: (dataclass, field names)}``: sections that depend on
        what is installed (the guidance node's plug-in laws, :mod:`aff_common.plugins`),
        asked for when needed. They are parameters like the fixed ``sections`` (not
        in the package's ``config/`` file, which lists those only).

    """

    def __init__(self, node, scalars, sections=None, skip=(), plugin_sections=None):
        self.node = node
        self.scalars = dict(scalars)
        self.sections = dict(sections or {})
        self.skip = tuple(skip)
        self._plugin_sections = plugin_sections

    def plugin_sections(self):
        """Return ``{prefix: (dataclass, field names)}`` of the installed plug-in sections."""
        # Asked each time: the registry caches the plug-ins, and forgets them when told to.
        return dict(self._plugin_sections()) if self._plugin_sections else {}

    def all_prefixes(self):
        """Return the prefixes of the fixed sections, then those of the plug-in sections."""
        return list(self.sections) + [p for p in self.plugin_sections()
                                      if p not in self.sections]

    def declarations(self):
        """
        Return ``[(name, default, description)]`` of every parameter the node declares.

        The default fixes the ROS parameter's type (a tuple: a double array).
        """
        entries = [(name, default, doc) for name, (default, doc) in self.scalars.items()]
        for prefix in self.all_prefixes():
            for field in self.section_fields(prefix):
                default = field.default
                if default is dataclasses.MISSING:
                    default = field.default_factory()
                entries.append((prefix + field.name, default,
                                field.metadata.get('doc', field.name)))
        return entries

    def declared_values(self, values):
        """
        Return the values a node declaring this schema gets from a parameter file of ``values``.

        What rcl hands the node: only the parameters it declares (not ``rate_hz`` and the
        other common keys), arrays as tuples, and a value of another type than its default's
        a ConfigError (as :meth:`aff_common.ros.simnode.SimNode.declare_schema` raises).
        """
        declared = {}
        for name, default, _ in self.declarations():
            if name not in values:
                continue
            value = values[name]
            if isinstance(default, tuple):
                value = tuple(value)
            elif type(value) is not type(default):
                raise ConfigError(f'{self.node}.{name}: wrong type, expected '
                                  f'{type(default).__name__} like {default!r}, got {value!r}')
            declared[name] = value
        return declared

    def section_fields(self, prefix):
        """Return the dataclass fields of section ``prefix`` that are parameters."""
        if prefix in self.sections:
            return [f for f in dataclasses.fields(self.sections[prefix])
                    if f.name not in self.skip]
        cls, names = self.plugin_sections()[prefix]
        return [f for f in dataclasses.fields(cls) if f.name in names]

    def keys(self):
        """Return every parameter name this node accepts."""
        names = set(COMMON_KEYS) | set(self.scalars)
        for prefix in self.all_prefixes():
            names |= {prefix + f.name for f in self.section_fields(prefix)}
        return names

    def check_keys(self, values):
        """Raise ConfigError if ``values`` has a parameter this node does not know."""
        check_keys(self.node, values, self.keys())

    def scalar(self, values, name):
        """Return scalar ``name`` from ``values`` (or its default), type-checked."""
        default = self.scalars[name][0]
        value = values.get(name, default)
        if isinstance(default, bool) != isinstance(value, bool) or (
                isinstance(default, str) and not isinstance(value, str)) or (
                isinstance(default, (int, float)) and not isinstance(value, (int, float))):
            raise ConfigError(f'{self.node}.{name}: expected a {type(default).__name__} '
                              f'like {default!r}, got {value!r}')
        if isinstance(default, float):
            value = float(value)
        return value

    def section(self, values, prefix):
        """Return the ``{field: value}`` mapping given for section ``prefix``."""
        fields = {f.name for f in self.section_fields(prefix)}
        return {k[len(prefix):]: v for k, v in values.items()
                if k.startswith(prefix) and k[len(prefix):] in fields}
