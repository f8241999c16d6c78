"""
The node graph of a run: which node publishes and reads which topic, at which rate.

The orchestrator derives everything from this one table: the processes it starts, the
subscriber counts of the start-up handshake, the recorder's topic list and the rate
checks of lockstep (a consumer that needs a producer's sample at exactly its own tick
must tick on a multiple of the producer's period).
"""

TOPIC_TYPES = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/leader/odom': 'nav_msgs/msg/Odometry',
    '/follower/odom': 'nav_msgs/msg/Odometry',
    '/follower/los': 'geometry_msgs/msg/PointStamped',
    '/follower/nav/odom': 'nav_msgs/msg/Odometry',
    '/follower/guidance/command': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    '/follower/guidance/state': 'sensor_msgs/msg/JointState',
    '/follower/actuators': 'sensor_msgs/msg/JointState',
    '/follower/rotor_state': 'sensor_msgs/msg/JointState',
    '/follower/autopilot/state': 'sensor_msgs/msg/JointState',
    '/sim/status': 'std_msgs/msg/String',
}
"""Every topic the graph records, with its type."""

HELICOPTER_ONLY = ('/follower/rotor_state', '/follower/autopilot/state')
"""Topics that only the helicopter fidelity publishes."""


def recorded_topics(fidelity):
    """Return ``{topic: type}`` of what a run with this plant fidelity publishes."""
    return {t: ty for t, ty in TOPIC_TYPES.items()
            if fidelity == 'helicopter' or t not in HELICOPTER_ONLY}


class NodeSpec:
    """One process of the graph."""

    def __init__(self, name, module, default_rate_hz, outputs, inputs):
        self.name = name
        self.module = module
        self.default_rate_hz = default_rate_hz
        self.outputs = outputs
        self.inputs = inputs  # {topic: 'same' | 'latest' | 'previous'}


NODES = [
    NodeSpec('plant', 'aff_sim.plant_node', 100.0,
             ['/clock', '/follower/odom', '/follower/rotor_state'],
             {'/follower/actuators': 'same'}),
    NodeSpec('leader', 'aff_sim.leader_node', 50.0, ['/leader/odom'], {'/clock': 'same'}),
    NodeSpec('los_sensor', 'aff_sensors.los_sensor_node', 50.0, ['/follower/los'],
             {'/leader/odom': 'same', '/follower/odom': 'same'}),
    NodeSpec('navigation', 'aff_sensors.navigation_node', 100.0, ['/follower/nav/odom'],
             {'/follower/odom': 'same'}),
    NodeSpec('guidance', 'aff_guidance.guidance_node', 50.0,
             ['/follower/guidance/command', '/follower/guidance/state'],
             {'/follower/los': 'latest', '/follower/nav/odom': 'same'}),
    NodeSpec('autopilot', 'aff_autopilot.autopilot_node', 100.0,
             ['/follower/actuators', '/follower/autopilot/state'],
             {'/follower/guidance/command': 'previous', '/follower/nav/odom': 'same'}),
]
RECORDER = NodeSpec('recorder', 'aff_recording.recorder_node', 0.0, [], {})
NODE_NAMES = [n.name for n in NODES]


def producer_of(topic):
    """Return the NodeSpec that publishes ``topic``."""
    return next(n for n in NODES if topic in n.outputs)


def expected_subscribers(node):
    """Return ``['topic=count', ...]`` for the handshake of ``node`` (the recorder counts)."""
    counts = []
    for topic in node.outputs:
        readers = sum(topic in other.inputs for other in NODES) + 1  # + recorder
        counts.append(f'{topic}={readers}')
    return counts


def rate_conflicts(rates):
    """
    Return a message per 'same' edge whose consumer does not tick on the producer's grid.

    ``rates`` maps node name to rate [Hz].
    """
    problems = []
    for node in NODES:
        for topic, rule in node.inputs.items():
            producer = producer_of(topic)
            if rule != 'same':
                continue
            ratio = rates[producer.name] / rates[node.name]
            if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
                problems.append(
                    f'{node.name}.rate_hz = {rates[node.name]:g} Hz: it needs {topic} from '
                    f'{producer.name} at each of its ticks, so {producer.name}.rate_hz = '
                    f'{rates[producer.name]:g} Hz must be a whole multiple of it')
    return problems
