"""
The node graph of a run: which node publishes and reads which topic, at which rate.

The orchestrator derives everything from this one table: the processes it starts (with
their namespaces and remappings), the subscriber counts of the start-up handshake, the
recorder's topic list and the rate checks of lockstep (a consumer that needs a producer's
sample at exactly its own tick must tick on a multiple of the producer's period).

Nodes name their topics relative to their namespace, as ROS 2 nodes do. The follower is
the vehicle ``/follower`` (the plant: ``odom`` is ``/follower/odom``) with two flight
computers, ``/follower/primary`` (navigation, autopilot) and ``/follower/secondary`` (LOS
sensor, guidance), joined by a datalink node per direction in ``/follower``: nothing on
the secondary reads a primary topic. The leader runs in ``/leader``; the LOS sensor's
``leader/odom`` is the vehicle it measures, remapped to ``/leader/odom``.
Here each node is listed with the names its code uses; the table resolves them to the
fully-qualified names that the handshake, the recorder and the bag use, the names of
:mod:`aff_common.topics` (the recorded topics and their types, the namespaces).
"""

from aff_common.topics import (AUTOPILOT_STATE, CLOCK, EKF_ONLY, FOLLOWER_NS, in_namespace,
                                LEADER_NS, odom_topic, PRIMARY, ROTOR_STATE, SECONDARY,
                                TOPIC_TYPES)


def recorded_topics(fidelity, navigation='truth', namespaces=(FOLLOWER_NS,)):
    """
    Return ``{topic: type}`` of what a run with this plant and navigation publishes.

    ``namespaces`` are the followers' vehicle namespaces (:func:`follower_namespaces`):
    each follower's topics are those of ``/follower`` in its namespace; ``/clock``, the
    leader's and ``/sim/*`` are there once.
    """
    from aff_common.plugins import AUTOPILOTS, PLANTS
    # The topics of some fidelity levels only: a plant's rotor state, an autopilot's state.
    own = {ROTOR_STATE: PLANTS.get(fidelity, 'plant.fidelity').rotor_state,
           AUTOPILOT_STATE: AUTOPILOTS.get(fidelity, 'autopilot.fidelity').state_output}
    topics = {}
    for t, ty in TOPIC_TYPES.items():
        if not own.get(t, True) or (navigation != 'ekf' and t in EKF_ONLY):
            continue
        if t.startswith(FOLLOWER_NS + '/'):
            for namespace in namespaces:
                topics[in_namespace(t, namespace)] = ty
        else:
            topics[t] = ty
    return topics


LINK_NODES = ('downlink', 'uplink')
VEHICLE = '{vehicle}'
"""In a remapping target: the vehicle's namespace (``/follower``), wherever it is placed."""


def resolve_name(name, namespace):
    """Return the fully-qualified name of topic or node ``name`` in ``namespace`` (as rcl)."""
    return name if name.startswith('/') else namespace.rstrip('/') + '/' + name


class NodeSpec:
    """
    One process of the graph.

    Parameters
    ----------
    name, module : str
        The node's name and the module that runs it (``python -m module``).
    default_rate_hz : float
        Its tick rate unless configured [Hz].
    outputs : list of str
        Topics it publishes, named as in its code (relative or global).
    inputs : dict
        ``{topic: 'same' | 'latest' | 'previous'}``, named as in its code.
    namespace : str
        The vehicle's namespace (``/follower``).
    remaps : dict
        ``{name in its code: name in the graph}``, standard ``-r from:=to`` remappings;
        ``{vehicle}`` in a target stands for the vehicle's namespace.
    computer : str
        The flight computer it runs on, a sub-namespace of the vehicle's (``primary``);
        empty for what is not flight software (the plant, the datalink). The node is
        started in the namespace ``vehicle/computer`` (``-r __ns:=``).

    key : str, optional
        The node's name in the run's tables (parameters, processes, counters, the bag's
        recorded configuration): its ``name`` in a one-follower graph, its full name in a
        formation (:func:`formation_nodes`), where names repeat.

    Attributes ``outputs`` and ``inputs`` hold the fully-qualified names (remapped, in the
    namespace); ``local_outputs`` and ``local_inputs`` the names of the node's code.

    """

    def __init__(self, name, module, default_rate_hz, outputs, inputs, namespace='/',
                 remaps=None, computer='', key=None):
        self.name = name
        self.key = key or name
        self.module = module
        self.default_rate_hz = default_rate_hz
        self.vehicle = namespace
        self.computer = computer
        self.namespace = resolve_name(computer, namespace) if computer else namespace
        self.local_remaps = dict(remaps or {})
        self.remaps = {k: v.replace(VEHICLE, namespace.rstrip('/'))
                       for k, v in self.local_remaps.items()}
        self.local_outputs = list(outputs)
        self.local_inputs = dict(inputs)
        self.outputs = [self.resolve(t) for t in outputs]
        self.inputs = {self.resolve(t): rule for t, rule in inputs.items()}

    @property
    def fqn(self):
        """The fully-qualified node name, e.g. ``/follower/guidance``."""
        return resolve_name(self.name, self.namespace)

    def resolve(self, topic):
        """Return the fully-qualified name of the node's ``topic`` (remapped, in its namespace)."""
        return resolve_name(self.remaps.get(topic, topic), self.namespace)

    def ros_arguments(self):
        """Return the ``--ros-args`` rules that place the node: name, namespace, remappings."""
        args = ['-r', f'__node:={self.name}', '-r', f'__ns:={self.namespace}']
        for source, target in self.remaps.items():
            args += ['-r', f'{source}:={target}']
        return args

    def in_namespace(self, namespace, key=None):
        """Return this node placed on another vehicle ``namespace`` (e.g. a second follower)."""
        return NodeSpec(self.name, self.module, self.default_rate_hz, self.local_outputs,
                        self.local_inputs, namespace, self.local_remaps, self.computer, key)

    def placed(self, namespace, key=None, outputs=None, remaps=None):
        """Return it in ``namespace`` with other outputs or remappings (a formation's nodes)."""
        return NodeSpec(self.name, self.module, self.default_rate_hz,
                        self.local_outputs if outputs is None else outputs,
                        self.local_inputs, namespace,
                        {**self.local_remaps, **(remaps or {})}, self.computer, key)

    def default_topic(self, topic):
        """Return the name ``topic`` of this node has in the one-follower graph."""
        if self.vehicle != FOLLOWER_NS and topic.startswith(self.vehicle + '/'):
            return FOLLOWER_NS + topic[len(self.vehicle):]
        return topic


NODES = [
    NodeSpec('plant', 'aff_sim.plant_node', 100.0, [CLOCK, 'odom', 'rotor_state'],
             {'actuators': 'same'}, FOLLOWER_NS),
    NodeSpec('leader', 'aff_sim.leader_node', 50.0, ['odom'], {CLOCK: 'same'}, LEADER_NS),
    # The primary flight computer: navigation and the autopilot.
    NodeSpec('navigation', 'aff_sensors.navigation_node', 100.0, ['nav/odom'],
             {'odom': 'same'}, FOLLOWER_NS, {'odom': VEHICLE + '/odom'}, PRIMARY),
    NodeSpec('autopilot', 'aff_autopilot.autopilot_node', 100.0,
             ['actuators', 'autopilot/state', 'autopilot/rate_command'],
             {'guidance/command': 'previous', 'nav/odom': 'same'}, FOLLOWER_NS,
             {'actuators': VEHICLE + '/actuators'}, PRIMARY),
    # The secondary flight computer: the LOS sensor's processing and guidance. The sensor
    # sees the world (the leader's and the vehicle's truth: the geometry of the image);
    # everything else, the navigation attitude included, comes over the downlink.
    NodeSpec('los_sensor', 'aff_sensors.los_sensor_node', 50.0, ['los'],
             {'leader/odom': 'same', 'odom': 'same', 'nav/odom': 'latest'}, FOLLOWER_NS,
             {'leader/odom': odom_topic(LEADER_NS), 'odom': VEHICLE + '/odom'}, SECONDARY),
    NodeSpec('guidance', 'aff_guidance.guidance_node', 50.0,
             ['guidance/command', 'guidance/state'],
             {'los': 'latest', 'nav/odom': 'same'}, FOLLOWER_NS, computer=SECONDARY),
    # The datalink, one node per direction, between the two computers.
    # The downlink carries the navigation state and the autopilot's body-rate command.
    NodeSpec('downlink', 'aff_sim.downlink_node', 50.0, ['rx', 'rx_rate_command', 'status'],
             {'tx': 'same', 'tx_rate_command': 'same'}, FOLLOWER_NS,
             {'tx': 'primary/nav/odom', 'rx': 'secondary/nav/odom',
              'tx_rate_command': 'primary/autopilot/rate_command',
              'rx_rate_command': 'secondary/autopilot/rate_command',
              'status': 'downlink/status'}),
    NodeSpec('uplink', 'aff_sim.uplink_node', 50.0, ['rx', 'status'], {'tx': 'latest'},
             FOLLOWER_NS, {'tx': 'secondary/guidance/command', 'rx': 'primary/guidance/command',
                           'status': 'uplink/status'}),
]
# The ekf navigation: the emulated sensors (the vehicle's hardware) and the filter on the
# primary in place of 'navigation' (docs/navigation.md). The filter reads the truth at its
# first tick only (its initial alignment).
SENSORS = NodeSpec('sensors', 'aff_sensors.sensors_node', 100.0,
                   ['imu', 'gps/pose', 'gps/twist', 'mag', 'altimeter'], {'odom': 'same'},
                   FOLLOWER_NS)
EKF = NodeSpec('ekf', 'aff_sensors.ekf_node', 100.0, ['nav/odom'],
               {'imu': 'same', 'gps/pose': 'latest', 'gps/twist': 'latest', 'mag': 'latest',
                'altimeter': 'latest', 'odom': 'same'}, FOLLOWER_NS,
               {topic: VEHICLE + '/' + topic
                for topic in ('imu', 'gps/pose', 'gps/twist', 'mag', 'altimeter', 'odom')},
               PRIMARY)
OPTIONAL_NODES = [SENSORS, EKF]
NAVIGATIONS = ('truth', 'ekf')
"""The navigation choices: truth (plus noise, the 'navigation' node) or the sensors + EKF."""


def navigation_nodes(navigation='truth'):
    """Return the graph's NodeSpecs with the navigation chain of ``navigation``."""
    if navigation == 'truth':
        return list(NODES)
    nodes = []
    for node in NODES:
        nodes += [SENSORS, EKF] if node.name == 'navigation' else [node]
    return nodes


PROCESS_LAYOUTS = ('per-node', 'one')
"""How the nodes are placed in OS processes: each its own (default), or one container."""

RECORDER = NodeSpec('recorder', 'aff_recording.recorder_node', 0.0, [], {})
NODE_NAMES = [n.name for n in NODES]


def follower_nodes(namespace=FOLLOWER_NS, nodes=NODES):
    """Return the follower's NodeSpecs (all but the leader) placed in ``namespace``."""
    return [n.in_namespace(namespace) for n in nodes if n.vehicle == FOLLOWER_NS]


def output_types(node, fidelity):
    """Return ``{topic: type}`` of what ``node`` (in any namespace) publishes with a plant."""
    recorded = recorded_topics(fidelity, 'ekf')
    return {topic: recorded[node.default_topic(topic)] for topic in node.outputs
            if node.default_topic(topic) in recorded}


# --- formations: several followers (docs/formations.md) -----------------------------------

TOPOLOGIES = ('string', 'leader')
"""Who each follower's LOS sensor looks at: the vehicle ahead of it, or the leader."""


def follower_namespaces(count):
    """Return the vehicle namespaces of ``count`` followers: ``/follower`` for one."""
    if count == 1:
        return [FOLLOWER_NS]
    return [f'{FOLLOWER_NS}_{k}' for k in range(1, count + 1)]


def formation_targets(count, topology):
    """Return the namespace each follower tracks: the one ahead (``string``) or the leader."""
    namespaces = follower_namespaces(count)
    if topology == 'leader':
        return [LEADER_NS] * count
    return [LEADER_NS] + namespaces[:-1]


def formation_nodes(count, topology='string', navigation='truth'):
    """
    Return the NodeSpecs of a formation: the leader, then each follower's chain.

    Follower k runs in ``follower_namespaces(count)[k]``; its LOS sensor measures the
    ``odom`` of its target (:func:`formation_targets`). Only the first follower's plant
    publishes ``/clock``: one clock source, which the leader ticks on; every other plant
    ticks on its own actuator command alone, as in the one-follower graph (lockstep keeps
    each a function of its inputs, whichever plant runs ahead). With one follower this is
    :func:`navigation_nodes` itself (names, keys and order).
    """
    if count == 1 and topology in TOPOLOGIES:
        return navigation_nodes(navigation)
    nodes = [producer_of(odom_topic(LEADER_NS)).in_namespace(LEADER_NS, key='/leader/leader')]
    for k, (namespace, target) in enumerate(zip(follower_namespaces(count),
                                                formation_targets(count, topology))):
        for spec in navigation_nodes(navigation):
            if spec.vehicle != FOLLOWER_NS:
                continue
            key = resolve_name(spec.name, resolve_name(spec.computer, namespace)
                               if spec.computer else namespace)
            outputs = remaps = None
            if spec.name == 'plant' and k > 0:
                outputs = [t for t in spec.local_outputs if t != CLOCK]
            if spec.name == 'los_sensor':
                remaps = {'leader/odom': odom_topic(target)}
            nodes.append(spec.placed(namespace, key, outputs, remaps))
    return nodes


def producer_of(topic, nodes=NODES):
    """Return the NodeSpec of ``nodes`` that publishes ``topic``."""
    return next(n for n in nodes if topic in n.outputs)


def expected_subscribers(node, nodes=NODES):
    """
    Return ``['topic=count', ...]`` for the handshake of ``node`` (the recorder counts).

    ``nodes`` is the graph it runs in; a topic's count is its readers there plus one.
    """
    counts = []
    for topic in node.outputs:
        readers = sum(topic in other.inputs for other in nodes) + 1  # + recorder
        counts.append(f'{topic}={readers}')
    return counts


def rate_conflicts(rates, nodes=NODES):
    """
    Return a message per 'same' edge whose consumer does not tick on the producer's grid.

    ``rates`` maps node name to rate [Hz]; ``nodes`` is the graph.
    """
    problems = []
    for node in nodes:
        for topic, rule in node.inputs.items():
            producer = producer_of(topic, nodes)
            if rule != 'same':
                continue
            ratio = rates[producer.name] / rates[node.name]
            if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
                problems.append(
                    f'{node.name}.rate_hz = {rates[node.name]:g} Hz: it needs {topic} from '
                    f'{producer.name} at each of its ticks, so {producer.name}.rate_hz = '
                    f'{rates[producer.name]:g} Hz must be a whole multiple of it')
    return problems
