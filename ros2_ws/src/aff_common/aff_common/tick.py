"""
One node's tick, ROS-free: the convention every node's core follows.

Each node of the graph has one tick class (``GuidanceTick``, ``NavigationTick``, ...) that owns
everything the node does in a tick: its core, holds, age limits, fall-backs and restarts, NaN
handling and its seeded draws. Both engines run it: the node (:mod:`aff_common.ros.ticknode`,
wire -> inputs -> tick -> wire) and the in-process engine (``aff_bringup.engine``), which
calls the same objects on the graph table's schedule. The convention:

* ``tick(t_ns, **inputs)`` runs tick ``t_ns`` [ns] (the cores see ``t_ns / NS_PER_S``
  seconds). Each keyword is one input, decoded from the wire: the core value (SI, NED/FRD),
  None (rejected, or no sample exists for this tick's rule) or :data:`NO_SAMPLE` (a datalink
  gap: nothing arrived this tick).
* It returns a ``dict`` of outputs, keyed by the names of the node's output ports; an output
  that is absent is not published this tick (a port may ask for its None: a gap, a NaN
  sample).
* ``counters()`` returns the counters the node reports at its end (a dict of numbers).

:class:`Held` is the hold every consumer of a lossy input needs.
"""


class _NoSample:
    __slots__ = ()

    def __repr__(self):
        return 'NO_SAMPLE'


NO_SAMPLE = _NoSample()
"""What a reader returns for a datalink gap: no sample this tick (not a rejected input)."""


class Held:
    """
    The last valid value of one input and its age in ticks.

    ``update(value)`` returns this tick's value, or the last valid one if this tick has
    none: None (rejected) and :data:`NO_SAMPLE` (a gap) keep the last valid value, and
    ``age`` counts the ticks since it (0: this tick). None before the first valid value.
    """

    __slots__ = ('value', 'age')

    def __init__(self):
        self.value = None
        self.age = 0

    def update(self, value):
        """Return ``value`` if it is one, else the last valid value (and age it)."""
        if value is None or value is NO_SAMPLE:
            self.age += 1
            return self.value
        self.value = value
        self.age = 0
        return value
