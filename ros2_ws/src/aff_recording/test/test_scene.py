"""The live scene's geometry (aff_recording.scene) and the --live address rules (live.py)."""

import math

import pytest

from aff_common.config import ConfigError
from aff_recording import live, scene

Q_IDENTITY = (0.0, 0.0, 0.0, 1.0)


def _formation():
    leader = scene.VehicleView('leader', (10.0, 20.0, 30.0), Q_IDENTITY, leader=True)
    follower = scene.VehicleView('follower', (-20.0, 60.0, 25.0), Q_IDENTITY, rotor=True,
                                 trail=((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)), target='leader',
                                 range_cmd=30.48)
    return leader, follower, {e.id: e for e in scene.build_scene([leader, follower])}


def test_the_ring_is_the_commanded_range_about_the_target_level_with_it():
    leader, _, entities = _formation()
    ring = entities['follower/range']
    assert ring.frame_id == 'map' and ring.lines[0].loop
    points = ring.lines[0].points
    assert len(points) == scene.RING_POINTS
    for x, y, z in points:
        assert math.hypot(x - 10.0, y - 20.0) == pytest.approx(30.48, rel=1e-12)
        assert z == 30.0
    assert points[0] == pytest.approx((40.48, 20.0, 30.0))  # East of the target first


def test_the_los_line_runs_from_the_follower_to_its_target():
    _, _, entities = _formation()
    los = entities['follower/los']
    assert los.frame_id == 'map'
    assert los.lines[0].points == ((-20.0, 60.0, 25.0), (10.0, 20.0, 30.0))


def test_each_vehicle_is_a_body_in_its_base_link_the_helicopter_with_its_rotor():
    _, _, entities = _formation()
    assert set(entities) == {'leader', 'follower', 'follower/trail', 'follower/los',
                             'follower/range'}  # the leader has no trail yet, nor a target
    leader, follower = entities['leader'], entities['follower']
    assert (leader.frame_id, leader.frame_locked) == ('leader/base_link', True)
    assert (follower.frame_id, follower.frame_locked) == ('follower/base_link', True)
    assert leader.boxes[0].color == scene.LEADER_COLOR and not leader.discs
    assert follower.boxes[0].color == scene.FOLLOWER_COLOR
    assert follower.discs[0].diameter == scene.ROTOR_DIAMETER
    assert entities['follower/trail'].lines[0].points == ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))


def test_the_sdk_messages_are_built_from_the_entities():
    leader, follower, entities = _formation()
    update = scene.scene_update(list(entities.values()), 1_500_000_000)
    assert len(update.encode()) > 0
    assert len(scene.frame_transforms([leader, follower], 1_500_000_000).encode()) > 0


def test_the_trail_keeps_a_point_per_period_for_the_window():
    trail = scene.Trail(window_s=1.0, period_s=0.2)
    for k in range(301):  # 3 s at 100 Hz
        trail.add(k * 10_000_000, (k, 0.0, 0.0))
    points = trail.points()
    assert [p[0] for p in points] == [200, 220, 240, 260, 280, 300]  # the last 1 s


@pytest.mark.parametrize('text, address', [
    ('', ('127.0.0.1', 8765)), ('9000', ('127.0.0.1', 9000)),
    ('0.0.0.0:8765', ('0.0.0.0', 8765)), ('[::1]:8766', ('::1', 8766))])
def test_live_addresses(text, address):
    assert live.parse_address(text) == address


@pytest.mark.parametrize('text', ['x:y', '0', 'host:', '127.0.0.1:65536', ':8765'])
def test_bad_live_addresses_are_config_errors(text):
    with pytest.raises(ConfigError, match='--live: bad address'):
        live.parse_address(text)


def test_urls():
    assert live.url('127.0.0.1', 8765) == 'ws://127.0.0.1:8765'
    assert live.url('::1', 8765) == 'ws://[::1]:8765'


def test_loopback():
    assert live.is_loopback('127.0.0.1') and live.is_loopback('::1')
    assert live.is_loopback('localhost')
    assert not live.is_loopback('0.0.0.0') and not live.is_loopback('192.0.2.1')
