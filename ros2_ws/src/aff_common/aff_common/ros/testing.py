"""
A node under test beside a peer node, in a private rclpy context and ROS domain (for tests).

:class:`NodeHarness` starts ``node_class`` in the namespace ``/follower`` with the given
parameters and a peer node (to publish its inputs and subscribe to its outputs) on one
single-threaded executor, in a domain of its own (:class:`aff_common.ros.domain.DomainLease`),
so tests running at once never see each other's traffic.
"""

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from .domain import DomainLease


class NodeHarness:
    """A node of ``node_class`` with ``params`` and a peer node named ``peer_name``."""

    def __init__(self, node_class, params, peer_name):
        self.lease = DomainLease()
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=self.lease.domain_id)
        self.node = node_class(context=self.context, namespace='/follower', parameter_overrides=[
            Parameter(name, value=value) for name, value in params.items()])
        self.peer = rclpy.create_node(peer_name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        for node in (self.node, self.peer):
            self.executor.add_node(node)

    def spin_until(self, condition, timeout=20.0):
        """Spin both nodes until ``condition()`` holds (AssertionError after ``timeout`` s)."""
        deadline = self.peer.get_clock().now().nanoseconds + timeout * 1e9
        while not condition():
            assert self.peer.get_clock().now().nanoseconds < deadline, 'timed out'
            self.executor.spin_once(timeout_sec=0.05)

    def spin_for(self, seconds):
        """Spin for a while (to show that something does NOT happen)."""
        end = self.peer.get_clock().now().nanoseconds + seconds * 1e9
        while self.peer.get_clock().now().nanoseconds < end:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        """Stop the executor and both nodes; give the domain back."""
        self.executor.shutdown()
        self.node.destroy_node()
        self.peer.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.lease.release()
