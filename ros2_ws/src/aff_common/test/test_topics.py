"""The topic table: its named topics are recorded ones, and a follower's names in a namespace."""

import ast
from pathlib import Path

from aff_common import topics


def test_the_named_topics_and_sets_are_recorded_topics_of_the_follower():
    named = [topics.CLOCK, topics.NAV, topics.LOS, topics.GUIDANCE_COMMAND, topics.GUIDANCE_STATE,
             *topics.LINK_STATUS.values(), *topics.FIDELITY_ONLY, *topics.EKF_ONLY,
             topics.odom_topic(topics.LEADER_NS), topics.odom_topic(topics.FOLLOWER_NS)]
    assert set(named) <= set(topics.TOPIC_TYPES)
    for topic in (topics.NAV, topics.LOS, topics.GUIDANCE_COMMAND, topics.GUIDANCE_STATE):
        computer = topic.split('/')[2]
        assert computer in (topics.PRIMARY, topics.SECONDARY)


def test_a_follower_topic_in_another_namespace():
    assert topics.in_namespace('/follower/secondary/los', '/follower_2') == \
        '/follower_2/secondary/los'
    assert topics.in_namespace(topics.GUIDANCE_STATE, topics.FOLLOWER_NS) == \
        topics.GUIDANCE_STATE
    for shared in ('/clock', '/leader/odom', '/sim/status'):  # one for all followers
        assert topics.in_namespace(shared, '/follower_2') == shared
    assert topics.odom_topic('/follower_3') == '/follower_3/odom'


def test_the_table_imports_nothing():
    """ROS-free: the bag readers and the summaries use it without a ROS installation."""
    tree = ast.parse(Path(topics.__file__).read_text(encoding='utf-8'))
    assert not [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
