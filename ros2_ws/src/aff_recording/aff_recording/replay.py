"""
``aff-sitl replay``: republish a recorded bag on its original topics, as ``ros2 bag play``.

What overlaps with ``ros2 bag play`` behaves the same: the raw CDR payloads of the bag on
their original topics and types, in log-time order, paced by the recorded times divided
by ``--rate``; ``--topics`` / ``--exclude`` (names), ``--start`` / ``--end`` (ros2 bag
play's ``--start-offset`` and ``--playback-until``, here in sim seconds of the bag),
``--loop``; each topic offered with the QoS it was recorded with (reliability and
durability adapted over the recorded publishers as rosbag2 does; reliable volatile topics
keep all samples, so a slow subscriber slows the player down instead of losing data);
at the end the player waits for reliable samples to be acknowledged
(``--wait-for-all-acked``).

``/clock``: the bag's own ``/clock`` is republished like any topic. When it is not among
the played topics, the player publishes its own ``/clock`` (the bag's time) at
``clock_hz``, so that ``use_sim_time`` nodes run on the recorded time.

Environment: the user's ``ROS_DOMAIN_ID`` if set (that is where the user's nodes are); if it
is unset, a free domain of its own, like every run of this project (printed, so that the
user can start nodes in it); ``domain_id`` overrides both. DDS
discovery on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) unless the user set
the variable.
"""

import math
import os
import sys
import time

from . import baginput, bag

NS_PER_S = 1_000_000_000
ACK_TIMEOUT_S = 10.0
WAIT_SUBSCRIBERS_TIMEOUT_S = 60.0


def select_topics(available, topics=None, exclude=None):
    """
    Return the played topics (sorted): ``topics`` (all if None) minus ``exclude``.

    Raises BadInput for a name that is not in the bag, or when nothing is left.

    """
    for name in list(topics or []) + list(exclude or []):
        if name not in available:
            raise baginput.BadInput(f'topic {name} is not in the bag; it has: '
                                    + ', '.join(sorted(available)))
    chosen = set(topics) if topics else set(available)
    chosen -= set(exclude or [])
    if not chosen:
        raise baginput.BadInput('no topic left to play (check --topics / --exclude)')
    return sorted(chosen)


def recorded_qos(opened):
    """
    Return ``{topic: QoSProfile}`` from the bag's offered QoS (metadata.yaml).

    Topics without recorded offers get reliable, volatile, keep-all.

    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    offers = {}
    info = opened.bag_info() or {}
    for entry in info.get('topics_with_message_count', []):
        meta = entry.get('topic_metadata', {})
        profiles = meta.get('offered_qos_profiles') or []
        if isinstance(profiles, str):  # older rosbag2: a YAML string
            import yaml
            profiles = yaml.safe_load(profiles) or []
        offers[meta.get('name')] = profiles
    result = {}
    for topic in opened.topics():
        profiles = offers.get(topic) or []
        reliable = not profiles or all(p.get('reliability') == 'reliable' for p in profiles)
        latched = bool(profiles) and all(p.get('durability') == 'transient_local'
                                         for p in profiles)
        if latched:  # late joiners get the last samples, as from the original publisher
            depth = max([int(p.get('depth') or 0) for p in profiles] + [0]) or 50
            history = dict(history=HistoryPolicy.KEEP_LAST, depth=depth)
        else:
            history = dict(history=HistoryPolicy.KEEP_ALL)
        result[topic] = QoSProfile(
            reliability=ReliabilityPolicy.RELIABLE if reliable
            else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
            else DurabilityPolicy.VOLATILE, **history)
    return result


def replay_environment(domain_id=None, environ=None):
    """Return ``(domain id, environment)`` of the player (see the module docstring)."""
    env = dict(os.environ if environ is None else environ)
    if domain_id is None:
        domain_id = int(env['ROS_DOMAIN_ID'])
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return domain_id, env


class Progress:
    """One status line: bag time, messages sent, wall pace (a carriage return on a terminal)."""

    def __init__(self, stream, total):
        self.stream = stream
        self.total = total
        self.tty = stream.isatty()
        self._last = -math.inf

    def update(self, t_ns, sent, loop, force=False):
        """Print the line if it is due (twice a second on a terminal, else every 5 s)."""
        now = time.monotonic()
        if not force and now - self._last < (0.5 if self.tty else 5.0):
            return
        self._last = now
        line = (f'[replay] bag time {t_ns / NS_PER_S:8.2f} s  {sent}/{self.total} messages'
                + (f'  loop {loop + 1}' if loop else ''))
        self.stream.write(('\r' + line) if self.tty else line + '\n')
        self.stream.flush()


def play(path, rate=1.0, topics=None, exclude=None, start=None, end=None, loop=False,
         domain_id=None, clock_hz=100.0, wait_for_subscribers=False, stream=sys.stdout):
    """
    Replay the bag at ``path``; return the number of messages published.

    Raises BadInput (before anything is published) for an unusable bag, an unknown
    topic, an empty time window or a bad rate. KeyboardInterrupt stops the playback
    after the message being sent.

    """
    if not rate > 0 or not math.isfinite(rate):
        raise baginput.BadInput(f'--rate: must be a number > 0, got {rate}')
    opened = baginput.open_input(path, (), 'replay')
    counts = opened.message_counts()
    available = {t for t, n in counts.items() if n}
    chosen = select_topics(available, topics, exclude)
    start_ns = None if start is None else round(start * NS_PER_S)
    end_ns = None if end is None else round(end * NS_PER_S)
    if start_ns is not None and end_ns is not None and end_ns < start_ns:
        raise baginput.BadInput(f'--end {end} is before --start {start}')

    def window():
        for topic, _, log_ns, _, data in opened.raw_messages(chosen):
            if start_ns is not None and log_ns < start_ns:
                continue
            if end_ns is not None and log_ns > end_ns:
                break
            yield topic, log_ns, data
    first = next(window(), None)
    if first is None:
        raise baginput.BadInput(f'no message of the chosen topics between --start {start} '
                                f'and --end {end}')

    lease = None
    if domain_id is None and not os.environ.get('ROS_DOMAIN_ID'):
        from aff_common.ros.domain import DomainLease
        lease = DomainLease()  # held until the process ends
        domain_id = lease.domain_id
        stream.write(f'[replay] ROS_DOMAIN_ID is not set: playing in domain {domain_id} of '
                     f'its own; start your nodes with ROS_DOMAIN_ID={domain_id}\n')
    domain, env = replay_environment(domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = env['ROS_AUTOMATIC_DISCOVERY_RANGE']
    import rclpy
    from rclpy.duration import Duration
    from rosgraph_msgs.msg import Clock
    from aff_common.ros.conversions import ns_to_stamp

    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=domain,
               signal_handler_options=rclpy.SignalHandlerOptions.NO)
    node = rclpy.create_node('aff_sitl_replay', context=context)
    qos = recorded_qos(opened)
    types = opened.topics()
    pubs = {t: node.create_publisher(bag.get_message_class(types[t]), t, qos[t])
            for t in chosen}
    clock_pub = None
    if '/clock' not in chosen and clock_hz and clock_hz > 0:
        from aff_common.ros.qos import DATA_QOS
        clock_pub = node.create_publisher(Clock, '/clock', DATA_QOS)
    clock_period = round(NS_PER_S / clock_hz) if clock_pub else None
    total = sum(1 for _ in window())
    stream.write(f'[replay] {path}: {len(chosen)} topics, {total} messages from '
                 f't = {first[1] / NS_PER_S:.2f} s, rate {rate:g}x, ROS_DOMAIN_ID {domain}'
                 f'{", own /clock at %g Hz" % clock_hz if clock_pub else ""}\n')
    stream.flush()
    sent = 0
    try:
        if wait_for_subscribers:
            waiting = dict(pubs, **({'/clock': clock_pub} if clock_pub else {}))
            deadline = time.monotonic() + WAIT_SUBSCRIBERS_TIMEOUT_S
            while any(p.get_subscription_count() < 1 for p in waiting.values()):
                if time.monotonic() > deadline:
                    lonely = [t for t, p in waiting.items() if p.get_subscription_count() < 1]
                    raise baginput.BadInput(f'no subscriber within '
                                            f'{WAIT_SUBSCRIBERS_TIMEOUT_S:.0f} s on: '
                                            + ', '.join(lonely))
                time.sleep(0.05)
        progress = Progress(stream, total)
        lap = 0
        while True:
            origin_ns, wall0 = first[1], time.monotonic()
            next_clock = origin_ns if clock_pub else None
            t_ns, lap_sent = origin_ns, 0
            for topic, t_ns, data in window():
                due = wall0 + (t_ns - origin_ns) / NS_PER_S / rate
                while True:
                    if next_clock is not None and next_clock <= t_ns:
                        clock_due = wall0 + (next_clock - origin_ns) / NS_PER_S / rate
                        _sleep_until(clock_due)
                        clock_pub.publish(Clock(clock=ns_to_stamp(next_clock)))
                        next_clock += clock_period
                        continue
                    break
                _sleep_until(due)
                pubs[topic].publish(data)
                sent += 1
                lap_sent += 1
                progress.update(t_ns, lap_sent, lap)
            progress.update(t_ns, lap_sent, lap, force=True)
            if not loop:
                break
            lap += 1
        if progress.tty:
            stream.write('\n')
        for topic, pub in pubs.items():
            if qos[topic].reliability.name == 'RELIABLE':
                pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return sent


def _sleep_until(wall):
    delay = wall - time.monotonic()
    if delay > 0:
        time.sleep(delay)
