"""
The live view of a run (``aff-sitl run --live``): a Foxglove WebSocket server in the recorder.

The recorder hands :class:`LiveView` every message it writes to the bag: its CDR bytes go,
unchanged, to a foxglove-sdk channel of the topic's name with the bag's schema (``ros2msg``,
the name and complete definition the bag stores), logged at the bag's log time (the message's
stamp). ``/clock`` sets the server's time (the SDK's ``Time`` capability). From the vehicles'
odometry it also publishes the 3-D scene (:mod:`aff_recording.scene`) on :data:`SCENE_TOPIC`
and the frames on :data:`TF_TOPIC`.

A slow client never holds the run up: ``log`` only queues, per client, up to
:data:`BACKLOG` messages, and the SDK drops that client's oldest when its queue is full. The
server only reads what it is given, so a lockstep bag is the same with and without clients
(docs/live.md). At the end the server is stopped without waiting for its clients
(:meth:`LiveView.close`).
"""

import dataclasses
import ipaddress
import json
import socket
import threading

from aff_common.config import ConfigError
from aff_common.ros.conversions import odometry_values_cdr
import foxglove
from foxglove import Channel, Schema
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.websocket import Capability

from . import scene
from .bag import message_definition, normalize_type

DEFAULT_HOST, DEFAULT_PORT = '127.0.0.1', 8765
SCENE_TOPIC = '/live/scene'
TF_TOPIC = '/live/tf'
SCENE_PERIOD_S = 0.1
"""The scene is rebuilt once per this much sim time [s] (the frames go with every odometry)."""
BACKLOG = 1024
"""Messages queued per client; a client this far behind loses its oldest (the SDK's rule)."""
CLOCK_TOPIC = '/clock'


def parse_address(text):
    """
    Return ``(host, port)`` of ``--live [HOST:]PORT``; ConfigError (one line) if bad.

    ``PORT`` alone is on :data:`DEFAULT_HOST`; an empty text (``--live`` alone) is
    :data:`DEFAULT_HOST`::data:`DEFAULT_PORT`; an IPv6 host is written in brackets
    (``[::1]:8765``).
    """
    if not text:
        return DEFAULT_HOST, DEFAULT_PORT
    host, sep, port_text = text.rpartition(':')
    if not sep:
        host = DEFAULT_HOST
    host = host.strip('[]') if host.startswith('[') and host.endswith(']') else host
    try:
        port = int(port_text)
    except ValueError:
        port = None
    if port is None or not 1 <= port <= 65535 or not host:
        raise ConfigError(f'--live: bad address {text!r}; expected [HOST:]PORT with a port '
                          f'1-65535, e.g. {DEFAULT_PORT} or {DEFAULT_HOST}:{DEFAULT_PORT}')
    return host, port


def url(host, port):
    """Return the WebSocket URL a client connects to (``ws://[::1]:8765`` for IPv6)."""
    return f'ws://[{host}]:{port}' if ':' in host else f'ws://{host}:{port}'


def is_loopback(host):
    """Return True if ``host`` is a loopback address or ``localhost``."""
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_free(host, port):
    """
    Raise ConfigError (one line) unless a server can listen on ``host:port`` now.

    Binds as the SDK's server does (SO_REUSEADDR: a port in TIME_WAIT is free), then lets go.
    """
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise ConfigError(f'--live: unknown host {host!r} ({exc.strerror})') from None
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
            probe.listen(1)
        except OSError as exc:
            raise ConfigError(f'--live: cannot listen on {host}:{port}: {exc.strerror}'
                              + (' (port in use; choose another with --live PORT)'
                                 if exc.errno == 98 else '')) from None


@dataclasses.dataclass(frozen=True)
class LiveVehicle:
    """A vehicle of the scene: its name, odometry topic, role, model, target and range."""

    name: str
    odom: str
    leader: bool = False
    rotor: bool = False
    target: str = None
    range_cmd: float = None


def parse_config(text):
    """
    Return ``(host, port, [LiveVehicle])`` of the recorder's ``live`` parameter, or None.

    ``text`` is JSON: ``{"host": ..., "port": ..., "vehicles": [{"name", "odom", "leader",
    "rotor", "target", "range_cmd"}, ...]}``; empty: no live view. ConfigError if bad.
    """
    if not text.strip():
        return None
    try:
        value = json.loads(text)
        vehicles = [LiveVehicle(**v) for v in value.get('vehicles', [])]
        return str(value['host']), int(value['port']), vehicles
    except (ValueError, TypeError, KeyError, AttributeError) as exc:
        raise ConfigError(f'live: expected a JSON object {{host, port, vehicles}} ({exc})') \
            from None


def config_json(host, port, vehicles):
    """Return the recorder's ``live`` parameter for ``vehicles`` (LiveVehicle)."""
    return json.dumps({'host': host, 'port': port,
                       'vehicles': [dataclasses.asdict(v) for v in vehicles]})


class LiveView:
    """The server, a channel per recorded topic, and the scene of the vehicles."""

    def __init__(self, host, port, vehicles=(), topics=(), name='aff-sitl'):
        """
        Advertise ``topics``, the scene and the frames, then serve on ``host:port``.

        ``topics``: ``(name, 'pkg/msg/Type')`` each. The channels come first, so a client sees
        them all in its first advertisement. ConfigError if it cannot listen there.

        """
        self._context = foxglove.Context()
        self._channels = {}
        self._schemas = {}
        for topic, type_name in topics:
            self.add_topic(topic, type_name)
        self._vehicles = list(vehicles)
        self._by_odom = {v.odom: v for v in self._vehicles}
        self._poses = {}  # vehicle name -> (position, orientation)
        self._trails = {v.name: scene.Trail() for v in self._vehicles}
        self._scene = SceneUpdateChannel(SCENE_TOPIC, context=self._context)
        self._tf = FrameTransformsChannel(TF_TOPIC, context=self._context)
        self._scene_period_ns = round(SCENE_PERIOD_S * 1e9)
        self._next_scene_ns = 0
        try:
            self.server = foxglove.start_server(
                name=name, host=host, port=port, capabilities=[Capability.Time],
                context=self._context, message_backlog_size=BACKLOG)
        except RuntimeError as exc:
            raise ConfigError(f'live: cannot serve on {host}:{port}: {exc}') from None

    def add_topic(self, topic, type_name):
        """Advertise ``topic`` with the bag's schema of ``type_name`` (once per topic)."""
        if topic in self._channels:
            return
        type_name = normalize_type(type_name)
        if type_name not in self._schemas:
            self._schemas[type_name] = Schema(
                name=type_name, encoding='ros2msg',
                data=message_definition(type_name).encode('utf-8'))
        self._channels[topic] = Channel(topic, schema=self._schemas[type_name],
                                        message_encoding='cdr', context=self._context)

    def on_message(self, topic, data, t_ns):
        """Pass one recorded message on (its CDR ``data``, log time ``t_ns`` [ns])."""
        self._channels[topic].log(data, log_time=t_ns)
        if topic == CLOCK_TOPIC:
            self.server.broadcast_time(t_ns)
            if t_ns >= self._next_scene_ns:
                self._publish_scene(t_ns)
                self._next_scene_ns = (t_ns // self._scene_period_ns + 1) * self._scene_period_ns
        vehicle = self._by_odom.get(topic)
        if vehicle is not None:
            values = odometry_values_cdr(data)
            position, orientation = values[0:3], values[3:7]
            self._poses[vehicle.name] = (position, orientation)
            self._trails[vehicle.name].add(t_ns, position)
            if self._tf.has_sinks():
                self._tf.log(scene.frame_transforms([self._view(vehicle)], t_ns),
                             log_time=t_ns)

    def _view(self, v):
        position, orientation = self._poses[v.name]
        return scene.VehicleView(v.name, position, orientation, v.leader, v.rotor,
                                 self._trails[v.name].points(), v.target, v.range_cmd)

    def subscribed(self, which=all):
        """Return whether ``which`` (``all`` or ``any``) of the bag's channels have a client."""
        return which(channel.has_sinks() for channel in self._channels.values())

    def views(self):
        """Return the VehicleView of every vehicle that has sent its odometry."""
        return [self._view(v) for v in self._vehicles if v.name in self._poses]

    def _publish_scene(self, t_ns):
        if not self._scene.has_sinks():
            return
        self._scene.log(scene.scene_update(scene.build_scene(self.views()), t_ns),
                        log_time=t_ns)

    def close(self):
        """
        Stop the server without waiting for its clients to close.

        The SDK's ``stop`` waits for each client's close handshake: 10-40 s for a client that
        reads nothing, which would hold up the recorder's exit. So it runs in a daemon thread;
        the end of the process closes what is left.

        """
        threading.Thread(target=self.server.stop, daemon=True).start()
