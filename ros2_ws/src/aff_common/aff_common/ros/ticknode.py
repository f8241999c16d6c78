"""
The node as an adapter: wire -> inputs -> tick -> wire, and nothing else.

A node module says what its node is with one function, ``bind(values, rate_hz, vehicle)``:
from its validated parameters (``values``, as its ``SCHEMA`` declares them), its tick rate [Hz]
and its vehicle's name (``follower``: the first part of its namespace, for frame ids) it
returns a :class:`Binding`, the node's tick object (:mod:`aff_common.tick`) with its input and
output ports. :class:`TickNode` turns a binding into a ROS node; the in-process engine
(``aff_bringup.engine``) runs the same binding on the graph table's schedule, passing the
same CDR bytes between the same readers and writers, so both engines compute the same bits.

* :class:`In`: a topic the tick reads (as the node's code names it), its message type, the
  reader of its CDR bytes (a value, None to reject, ``NO_SAMPLE`` for a gap), the stamp rule
  and the producer's rate and latency (:mod:`aff_common.lockstep`).
* :class:`Out`: a topic the tick writes, its type, the writer ``write(stamp_ns, value) ->
  bytes`` and the offset of the message's stamp from the tick's (the plant's state is
  stamped one period on, a GPS fix at its measurement time).
"""

import dataclasses

from .simnode import SimNode


@dataclasses.dataclass(frozen=True)
class In:
    """One input port: the tick's keyword ``name`` reads ``topic`` (see the module doc)."""

    name: str
    topic: str
    msg_type: type
    read: object
    rule: str = 'same'
    rate_hz: float = None
    latency_ns: int = 0
    gates_realtime: bool = True


@dataclasses.dataclass(frozen=True)
class Out:
    """One output port: the tick's output ``name`` is published on ``topic``."""

    name: str
    topic: str
    msg_type: type
    write: object
    offset_ns: int = 0


@dataclasses.dataclass
class Binding:
    """A node's tick object and its ports (``bind``'s answer)."""

    tick: object
    inputs: tuple
    outputs: tuple


class TickNode(SimNode):
    """
    A graph node made from a node module's ``SCHEMA`` and ``bind`` (no behaviour of its own).

    Subclasses only name the node and its default rate, unless the node has run control of
    its own (the plant).
    """

    def __init__(self, name, default_rate_hz, schema, bind, **kwargs):
        super().__init__(name, default_rate_hz, **kwargs)
        self.binding = bind(self.declare_schema(schema), self.rate_hz, self.vehicle_name())
        self.tick = self.binding.tick
        self._in_ports = self.binding.inputs
        self._out_ports = [(port, self.add_output(port.topic, port.msg_type))
                           for port in self.binding.outputs]
        for port in self._in_ports:
            self.add_input(port.topic, port.msg_type, port.read, port.rule, port.rate_hz,
                           raw=True, latency_ns=port.latency_ns,
                           gates_realtime=port.gates_realtime)
        self.start_schedule()

    def on_tick(self, t_ns, inputs):
        """Run the tick on this tick's inputs; publish what it returns."""
        outputs = self.tick.tick(t_ns, **{p.name: inputs[p.topic] for p in self._in_ports})
        self.publish_outputs(t_ns, outputs)

    def publish_outputs(self, t_ns, outputs):
        """Publish each output the tick returned, in the order of the node's ports."""
        for port, publisher in self._out_ports:
            if port.name in outputs:
                publisher.publish(port.write(t_ns + port.offset_ns, outputs[port.name]))

    def report_counters(self, **extra):
        """Add the tick's counters."""
        super().report_counters(**self.tick.counters(), **extra)
