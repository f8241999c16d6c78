"""
The full names of the node graph's topics, each spelled once (ROS-free).

The one-follower graph: the leader is the vehicle :data:`LEADER_NS`, the follower the vehicle
:data:`FOLLOWER_NS` with its two flight computers, the sub-namespaces :data:`PRIMARY`
(navigation, autopilot) and :data:`SECONDARY` (LOS sensor, guidance). A formation's followers
(``/follower_1``, ``/follower_2``, ...) have the same topics with the vehicle's namespace in
place of ``/follower`` (:func:`in_namespace`). ``aff_bringup.graph`` places the nodes, whose
code names its topics relative (``odom``, ``nav/odom``), on these names; the recorder, the
bag readers, the summaries and the figures read them.
"""

LEADER_NS = '/leader'
"""The leader's vehicle namespace."""
FOLLOWER_NS = '/follower'
"""The follower's vehicle namespace in the one-follower graph."""
PRIMARY, SECONDARY = 'primary', 'secondary'
"""The follower's two flight computers: sub-namespaces of its vehicle namespace."""

TOPIC_TYPES = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/leader/odom': 'nav_msgs/msg/Odometry',
    '/follower/odom': 'nav_msgs/msg/Odometry',
    '/follower/actuators': 'sensor_msgs/msg/JointState',
    '/follower/rotor_state': 'sensor_msgs/msg/JointState',
    '/follower/primary/nav/odom': 'nav_msgs/msg/Odometry',
    '/follower/primary/guidance/command': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    '/follower/primary/autopilot/state': 'sensor_msgs/msg/JointState',
    '/follower/primary/autopilot/rate_command': 'geometry_msgs/msg/Vector3Stamped',
    '/follower/secondary/autopilot/rate_command': 'geometry_msgs/msg/Vector3Stamped',
    '/follower/secondary/nav/odom': 'nav_msgs/msg/Odometry',
    '/follower/secondary/los': 'geometry_msgs/msg/PointStamped',
    '/follower/secondary/guidance/command': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    '/follower/secondary/guidance/state': 'sensor_msgs/msg/JointState',
    '/follower/downlink/status': 'sensor_msgs/msg/JointState',
    '/follower/uplink/status': 'sensor_msgs/msg/JointState',
    '/sim/status': 'std_msgs/msg/String',
    '/follower/imu': 'sensor_msgs/msg/Imu',
    '/follower/gps/pose': 'geometry_msgs/msg/PoseWithCovarianceStamped',
    '/follower/gps/twist': 'geometry_msgs/msg/TwistWithCovarianceStamped',
    '/follower/mag': 'sensor_msgs/msg/MagneticField',
    '/follower/altimeter': 'sensor_msgs/msg/Range',
}
"""Every topic the one-follower graph records, with its ROS type name (``pkg/msg/Type``)."""

ROTOR_STATE = '/follower/rotor_state'
"""The plant's rotor state: only a plant model with one publishes it (the helicopter)."""
AUTOPILOT_STATE = '/follower/primary/autopilot/state'
"""The autopilot's state: only an autopilot with one publishes it (the helicopter's JK)."""
FIDELITY_ONLY = (ROTOR_STATE, AUTOPILOT_STATE)
"""Topics that only some fidelity levels publish (aff_common.plugins.PLANTS, AUTOPILOTS)."""

EKF_ONLY = ('/follower/imu', '/follower/gps/pose', '/follower/gps/twist', '/follower/mag',
            '/follower/altimeter')
"""Topics that only the ``ekf`` navigation publishes (its sensors)."""

CLOCK = '/clock'
"""The simulation clock (published by the first follower's plant)."""
NAV = '/follower/primary/nav/odom'
"""The navigation's estimate, on the primary computer."""
LOS = '/follower/secondary/los'
"""The LOS sensor's measurement, on the secondary computer."""
GUIDANCE_COMMAND = '/follower/secondary/guidance/command'
"""What guidance sends over the uplink (the link nodes tick at its rate unless set)."""
GUIDANCE_STATE = '/follower/secondary/guidance/state'
"""The guidance's internal signals."""
LINK_STATUS = {'downlink': '/follower/downlink/status', 'uplink': '/follower/uplink/status'}
"""``{link node: its status topic}`` of the datalink, one node per direction."""


def in_namespace(topic, namespace):
    """
    Return the one-follower graph's ``topic`` as the follower in ``namespace`` has it.

    ``'/follower/secondary/los'`` in ``'/follower_2'`` is ``'/follower_2/secondary/los'``.
    A topic outside :data:`FOLLOWER_NS` (``/clock``, the leader's, ``/sim/*``) is the same for
    every follower and is returned as it is.
    """
    if topic.startswith(FOLLOWER_NS + '/'):
        return namespace + topic[len(FOLLOWER_NS):]
    return topic


def odom_topic(namespace):
    """Return the truth odometry topic of the vehicle in ``namespace`` (``/leader/odom``)."""
    return namespace + '/odom'
