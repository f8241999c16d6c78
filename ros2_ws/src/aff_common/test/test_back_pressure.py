"""A data publisher waits out a lagging reader instead of stopping the node."""

import pytest
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from aff_common.ros import simnode
from aff_common.ros.simnode import BackPressuredPublisher


class _Writer:
    """Refuses the first ``refusals`` writes as Fast DDS does when its history is full."""

    topic_name = '/follower/odom'

    def __init__(self, refusals, error='Failed to publish: cannot publish data'):
        self.refusals, self.error, self.sent = refusals, error, []

    def publish(self, msg):
        if self.refusals:
            self.refusals -= 1
            raise _rclpy.RCLError(self.error)
        self.sent.append(msg)


def test_a_refused_write_is_tried_again_and_sent_once():
    writer = _Writer(refusals=3)
    BackPressuredPublisher(writer).publish(b'sample')
    assert writer.sent == [b'sample'] and writer.refusals == 0
    assert BackPressuredPublisher(writer).topic_name == '/follower/odom'  # the rest: as is


def test_other_errors_and_a_reader_that_never_catches_up_still_fail(monkeypatch):
    with pytest.raises(_rclpy.RCLError, match='publisher is invalid'):
        BackPressuredPublisher(_Writer(1, 'publisher is invalid')).publish(b'x')
    monkeypatch.setattr(simnode, 'BACK_PRESSURE_LIMIT_S', 0.0)
    with pytest.raises(RuntimeError, match='/follower/odom: a reader took none of its messages'):
        BackPressuredPublisher(_Writer(10**9)).publish(b'x')
