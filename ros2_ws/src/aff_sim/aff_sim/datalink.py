"""
A radio datalink between the follower's two flight computers, one direction (ROS-free).

The link is clocked by its own ticks (the link's rate): at each tick the sender offers one
sample, which the link loses (a seeded Bernoulli draw, or an outage window covering the
tick) or delivers ``latency_ticks + j`` ticks later, ``j`` a seeded jitter uniform in
``0..jitter_ticks``. At each tick the receiver gets the newest sample that has arrived by
then and is newer than the last one it got (a sample overtaken by a newer one is discarded,
counted ``stale``), or nothing.

Determinism: every tick draws exactly two numbers from ``numpy.random.default_rng(seed)``
(the loss uniform, then the jitter integer), whatever the parameters and the outcome, so
the stream layout is fixed and two runs with one seed drop and delay the same samples.
Times are integer ticks and nanoseconds; the caller passes the tick's time ``t_ns``.

:class:`DatalinkTick` is the tick of a link node (one direction, one frame of channels per
tick).
"""

import dataclasses
import heapq
import math

import numpy as np

from aff_common.config import ConfigError, check_choice, check_number, dataclass_from_config
from aff_common.lockstep import NS_PER_S


@dataclasses.dataclass(frozen=True)
class LinkParams:
    """
    One direction of the link (defaults: the ideal link, every sample at once).

    Attributes
    ----------
    latency_ticks : int
        Fixed delay from offer to delivery [link ticks], >= 0.
    jitter_ticks : int
        Extra delay, uniform in ``0..jitter_ticks`` per sample [link ticks], >= 0.
    loss_probability : float
        Probability that a sample is lost [-], in [0, 1].
    outages : tuple of float
        ``(t0, t1, t0, t1, ...)`` [s of sim time]: windows ``t0 <= t < t1`` in which every
        offered sample is lost (tests, a link that drops out).

    """

    latency_ticks: int = 0
    jitter_ticks: int = 0
    loss_probability: float = 0.0
    outages: tuple = ()

    @classmethod
    def from_config(cls, mapping, section='datalink'):
        """Build from a mapping, raising ConfigError on unknown keys, bad types or ranges."""
        mapping = dict(mapping)
        outages = tuple(mapping.pop('outages', ()))
        params = dataclass_from_config(cls, section, mapping, ranges={
            'latency_ticks': (0, None, False), 'jitter_ticks': (0, None, False),
            'loss_probability': (0.0, 1.0, False)})
        if len(outages) % 2:
            raise ConfigError(f'{section}.outages: expected pairs t0, t1 [s], got {outages!r}')
        for i in range(0, len(outages), 2):
            t0 = check_number(section, 'outages', outages[i], 0.0)
            t1 = check_number(section, 'outages', outages[i + 1], 0.0)
            if not t1 > t0:
                raise ConfigError(f'{section}.outages: window [{t0:g}, {t1:g}) s is empty; '
                                  'each pair needs t1 > t0')
        return dataclasses.replace(params, outages=tuple(float(t) for t in outages))


PRESETS = {
    'ideal': {},
    'default': {'latency_ticks': 1, 'jitter_ticks': 1, 'loss_probability': 0.001},
    'lossy': {'latency_ticks': 1, 'loss_probability': 0.3},
    'outage': {'latency_ticks': 1, 'outages': (60.0, 63.0)},
}
"""Named link configurations (the link's rate is its node's ``rate_hz``).

``ideal`` delivers every sample in its own tick (today's direct topics, the paper's
numbers); ``default`` a healthy link (one to two ticks of delay at 50 Hz, 0.1 % loss);
``lossy`` loses 30 % of the samples and ``outage`` every sample for 3 s (from 60 s), the
test cases of the hold and fallback behaviour.
"""

def preset_params(name, overrides=None, section='datalink'):
    """Return the LinkParams of preset ``name`` with ``overrides`` (a mapping) applied."""
    check_choice(section, 'preset', name, tuple(PRESETS))
    return LinkParams.from_config({**PRESETS[name], **dict(overrides or {})}, section)


class Datalink:
    """
    One direction of the link, with its counters.

    Parameters
    ----------
    params : LinkParams
        Latency, jitter, loss and outages.
    seed : int or numpy.random.SeedSequence
        Seed of this link's own random stream.

    Attributes
    ----------
    sent, dropped, delivered, stale : int
        Samples offered, lost (random or outage), handed to the receiver, and discarded
        because a newer one arrived first.
    last_age_ticks : int or None
        Delay of the last delivered sample [link ticks] (its delivery tick minus its
        offer tick); None before the first.

    """

    def __init__(self, params, seed):
        self.params = params
        self._rng = np.random.default_rng(seed)
        self._pending = []  # heap of (arrival tick, offer tick, sample)
        self._newest_offer = -1
        self.sent = self.dropped = self.delivered = self.stale = 0
        self.last_age_ticks = None

    def _in_outage(self, t_ns):
        t = t_ns * 1e-9
        w = self.params.outages
        return any(w[i] <= t < w[i + 1] for i in range(0, len(w), 2))

    def step(self, tick, t_ns, sample):
        """
        Offer ``sample`` at link tick ``tick`` (time ``t_ns`` [ns]); return what arrives.

        ``sample`` None offers nothing (the sender had nothing valid). Returns
        ``(sample, offer_tick)`` of the newest sample delivered at this tick, or None.
        """
        prm = self.params
        u = self._rng.random()  # both draws every tick: a fixed stream layout
        jitter = int(self._rng.integers(0, prm.jitter_ticks + 1))
        if sample is not None:
            self.sent += 1
            if u < prm.loss_probability or self._in_outage(t_ns):
                self.dropped += 1
            else:
                heapq.heappush(self._pending, (tick + prm.latency_ticks + jitter, tick, sample))
        newest = None
        while self._pending and self._pending[0][0] <= tick:
            _, offer, item = heapq.heappop(self._pending)
            if offer <= self._newest_offer or (newest is not None and offer < newest[1]):
                self.stale += 1  # overtaken: the receiver already has something newer
                continue
            if newest is not None:
                self.stale += 1
            newest = (item, offer)
        if newest is None:
            return None
        self._newest_offer = newest[1]
        self.delivered += 1
        self.last_age_ticks = tick - newest[1]
        return newest


class DatalinkTick:
    """
    A link node's tick: this tick's frame into the link, what arrives, and the link's status.

    Parameters
    ----------
    params : LinkParams
    seed : int or numpy.random.SeedSequence
        The link's seed (:class:`Datalink`).
    period_ns : int
        The link's tick [ns] (the node's period).
    channels : sequence of (str, str)
        Per channel of the frame, the names of its input (sent) and its output (received);
        the first channel's stamp is the status's ``source_time``.

    ``tick(t_ns, **samples)``: one keyword per input, ``(stamp [ns], payload)`` (the payload
    is opaque: the node's CDR bytes), or None if nothing valid was sent. Returns, per output,
    the payload delivered at this tick, or None (a gap: no delivery, or the delivered frame
    lacks that channel), and ``'status'``: ``{'sent', 'dropped', 'delivered', 'stale'}``
    [count], ``'age'`` (the delivered frame's delay [s]) and ``'source_time'`` (its first
    channel's stamp [s]), both NaN without one.
    """

    def __init__(self, params, seed, period_ns, channels):
        self.link = Datalink(params, seed)
        self.channels = tuple(channels)
        self.period_ns = period_ns
        self._period_s = period_ns / NS_PER_S

    def tick(self, t_ns, **samples):
        """Offer tick ``t_ns``'s [ns] frame to the link; return what arrives (see the class)."""
        frame = tuple(samples[sent] for sent, _ in self.channels)
        out = self.link.step(t_ns // self.period_ns, t_ns,
                             None if all(x is None for x in frame) else frame)
        outputs = {received: None for _, received in self.channels}  # gaps unless delivered
        age = source = math.nan
        if out is not None:
            frame, _ = out
            age = self.link.last_age_ticks * self._period_s
            for sample, (_, received) in zip(frame, self.channels):
                if sample is not None:
                    outputs[received] = sample[1]
            if frame[0] is not None:
                source = frame[0][0] / NS_PER_S
        link = self.link
        outputs['status'] = {
            'sent': float(link.sent), 'dropped': float(link.dropped),
            'delivered': float(link.delivered), 'stale': float(link.stale),
            'age': age, 'source_time': source}
        return outputs

    def counters(self):
        """Return the link's counters: samples sent, dropped, delivered and stale."""
        link = self.link
        return {'sent': link.sent, 'dropped': link.dropped, 'delivered': link.delivered,
                'stale': link.stale}
