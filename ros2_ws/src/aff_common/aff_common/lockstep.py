"""
The lockstep schedule's arithmetic (ROS-free): tick periods and which input stamp a tick needs.

Shared by the node base (:mod:`aff_common.ros.simnode`) and the in-process loop
(``aff_bringup.loop``), so both run one schedule. Times are integer nanoseconds.
"""

from .config import ConfigError

NS_PER_S = 1_000_000_000


def period_ns(rate_hz):
    """Return the tick period [ns] of a rate [Hz], which must give a whole number of ns."""
    period = round(NS_PER_S / rate_hz)
    if abs(period * rate_hz - NS_PER_S) > 1e-6 * NS_PER_S:
        raise ConfigError(f'rate {rate_hz} Hz does not give a whole number of nanoseconds')
    return period


def needed_stamp(rule, t_ns, producer_period_ns):
    """
    Return the producer stamp [ns] an input with ``rule`` needs at tick ``t_ns``, or None.

    ``'same'``: exactly t; ``'latest'``: the producer's newest tick at or before t;
    ``'previous'``: its newest tick strictly before t (None before the first).
    """
    if rule == 'same':
        return t_ns
    p = producer_period_ns
    if rule == 'latest':
        return (t_ns // p) * p
    stamp = ((t_ns - 1) // p) * p
    return stamp if stamp >= 0 else None
