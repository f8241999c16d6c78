"""
Configuration validation shared by every package (ROS-free).

A bad configuration must give one clear line naming the key, the bad value and what is
allowed, never a traceback. Cores raise :class:`ConfigError`; the CLI prints it and exits 2.
"""

import dataclasses
import math


class ConfigError(ValueError):
    """A configuration value is unknown, of the wrong type or out of range."""


def check_keys(section, mapping, allowed):
    """Raise ConfigError if ``mapping`` has a key that is not in ``allowed``."""
    unknown = sorted(set(mapping) - set(allowed))
    if unknown:
        raise ConfigError(
            f'{section}: unknown key {unknown[0]!r}; allowed keys: {", ".join(sorted(allowed))}')


def check_number(section, key, value, low=None, high=None, low_open=False):
    """
    Return ``value`` as a float after checking its type and range.

    ``low_open`` makes the lower bound exclusive (for time constants, rates, ...).
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f'{section}.{key}: expected a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f'{section}.{key}: must be finite, got {value!r}')
    if low is not None and (value <= low if low_open else value < low):
        sign = '>' if low_open else '>='
        raise ConfigError(f'{section}.{key}: must be {sign} {low}, got {value!r}')
    if high is not None and value > high:
        raise ConfigError(f'{section}.{key}: must be <= {high}, got {value!r}')
    return value


def check_choice(section, key, value, choices):
    """Return ``value`` if it is one of ``choices``, else raise ConfigError."""
    if value not in choices:
        raise ConfigError(
            f'{section}.{key}: {value!r} is not allowed; choose one of: {", ".join(choices)}')
    return value


def dataclass_from_config(cls, section, mapping, ranges=None):
    """
    Build frozen dataclass ``cls`` from ``mapping``, checking keys, types and ranges.

    Parameters
    ----------
    cls : type
        A dataclass whose fields all have defaults.
    section : str
        Name used in error messages (``guidance``, ``plant.point_mass``, ...).
    mapping : dict
        Values to override the defaults with.
    ranges : dict, optional
        ``{field: (low, high, low_open)}`` for numeric fields; missing entries accept any
        finite number. Non-numeric fields (str, bool) are type-checked against the default.

    """
    ranges = ranges or {}
    fields = {f.name: f for f in dataclasses.fields(cls)}
    check_keys(section, mapping, fields)
    values = {}
    for key, value in mapping.items():
        default = getattr(cls, key, None)
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ConfigError(f'{section}.{key}: expected true or false, got {value!r}')
        elif isinstance(default, (int, float)):
            low, high, low_open = ranges.get(key, (None, None, False))
            value = check_number(section, key, value, low, high, low_open)
            if isinstance(default, int) and not value.is_integer():
                raise ConfigError(f'{section}.{key}: expected a whole number, got {value!r}')
            value = int(value) if isinstance(default, int) else value
        elif isinstance(default, str) and not isinstance(value, str):
            raise ConfigError(f'{section}.{key}: expected a string, got {value!r}')
        values[key] = value
    return cls(**values)
