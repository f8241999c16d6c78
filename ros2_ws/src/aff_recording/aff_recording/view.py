"""
A recorded run in the live viewer (``aff-sitl view BAG``): the bag served as the run was.

Every message of the bag goes to the live view's server (:class:`aff_recording.live.LiveView`:
the bag's CDR bytes and schemas, ``/clock`` as the server's time, the 3-D scene of the
vehicles the bag's metadata names), paced by its log times at ``rate`` times real time from
``start`` [s of bag time]. Playback begins once a client has subscribed (a bag served to
nobody would be gone before the app connects), and with ``loop`` begins again at the end.
"""

import time

from aff_common.plugins import PLANTS
from aff_common.topics import FOLLOWER_NS, LEADER_NS, odom_topic

from . import baginput
from .formation_summary import follower_config, formation_info
from .live import LiveVehicle, LiveView
from .summary import recorded_config

SUBSCRIBE_GRACE_S = 1.0
"""After the first subscription, how long playback waits for the client's others [s]."""
LINGER_S = 1.0
"""After the last message, how long the server stays up so clients receive their queues [s]
(the SDK's stop does not flush them)."""


def bag_vehicles(source):
    """
    Return the LiveVehicle of each vehicle of a recorded run (leader first), from its metadata.

    A formation's followers and their targets are its record's; each follower's commanded
    range is its guidance's (built from the recorded parameters, SI) and its model (a rotor
    disc or not) its plant's.
    """
    from aff_guidance.guidance_node import build
    config = recorded_config(source)
    info = formation_info(source)
    namespaces, targets = ((info['namespaces'], info['targets']) if info else
                           ([FOLLOWER_NS], [LEADER_NS]))
    vehicles = [LiveVehicle(LEADER_NS.strip('/'), odom_topic(LEADER_NS), leader=True)]
    for namespace, target in zip(namespaces, targets):
        own = follower_config(config, namespace) if info else config  # by node name
        guidance = own.get('guidance', {})
        range_cmd = build(guidance, guidance.get('rate_hz', 50.0)).range_cmd if guidance \
            else None
        fidelity = own.get('plant', {}).get('fidelity', 'point_mass')
        vehicles.append(LiveVehicle(namespace.strip('/'), odom_topic(namespace),
                                    rotor=PLANTS.get(fidelity, 'plant.fidelity').rotor_state,
                                    target=target.strip('/'), range_cmd=range_cmd))
    return vehicles


def serve(path, host, port, rate=1.0, start=0.0, loop=False, say=print,
          clock=time.monotonic, sleep=time.sleep):
    """
    Serve the bag at ``path`` on ``host:port``; return the number of messages sent.

    Raises :class:`aff_recording.baginput.BadInput` for an unusable bag or a rate that is not
    > 0, ConfigError if the server cannot listen there; KeyboardInterrupt ends it (the
    caller's Ctrl-C).
    """
    if not rate > 0:
        raise baginput.BadInput(f'--rate {rate!r}: must be > 0')
    source = baginput.open_input(path, (), 'view')
    topics = sorted(source.topics().items())  # (topic, type name), the bag's channels
    view = LiveView(host, port, bag_vehicles(source), topics=topics, name='aff-sitl view')
    sent = 0
    try:
        say(f'[view] serving {len(topics)} topics of {path} on ws://{host}:{port}; waiting '
            'for a client (Foxglove or Lichtblick: Open connection)')
        _wait_for_client(view, clock, sleep)
        while True:
            sent += _play(source, view, rate, round(start * 1e9), clock, sleep)
            if not loop:
                break
            say('[view] from the start again (--loop)')
        sleep(LINGER_S)
    finally:
        view.close()
    return sent


def _wait_for_client(view, clock, sleep):
    """Return once a client has subscribed (to every channel, or a grace period after one)."""
    while not view.subscribed(any):
        sleep(0.05)
    deadline = clock() + SUBSCRIBE_GRACE_S
    while not view.subscribed(all) and clock() < deadline:
        sleep(0.05)


def _play(source, view, rate, start_ns, clock, sleep):
    """Send the messages logged at or after ``start_ns``, paced by their log times."""
    first = wall0 = None
    sent = 0
    for topic, _, log_time, _, data in source.raw_messages():
        if log_time < start_ns:
            continue
        if first is None:
            first, wall0 = log_time, clock()
        ahead = wall0 + (log_time - first) / 1e9 / rate - clock()
        if ahead > 0:
            sleep(ahead)
        view.on_message(topic, data, log_time)
        sent += 1
    return sent
