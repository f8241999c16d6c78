"""QoS profiles of every node of the graph (one place, so publishers and subscribers match)."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DATA_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_ALL,
)
"""Every simulation data topic: reliable and unbounded, so lockstep never loses a sample.

The orchestrator starts the clock only once every publisher has matched its subscribers,
so volatile durability loses nothing; KEEP_ALL gives back-pressure instead of drops.
"""

LATCHED_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
)
"""Control topics (/sim/ready, /sim/start, /sim/status): late joiners still get them."""

LATCHED_ALL_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_ALL,
)
"""A reader of a control topic that every node writes once (/sim/ready, /sim/done).

Each writer keeps its own sample for late joiners, but a reader's history is shared by all
writers: a reader of depth 50 that joined 65 such writers late got 59 of their samples
(in one of four tries; 65 with KEEP_ALL).
"""
