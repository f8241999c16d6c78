"""
The camera LOS sensor's field of view in the whole graph: the leader leaves it and comes back.

Point mass, composed (``--processes one``), 80 s, the ``camera`` preset with a narrower
vertical field of view (17-43 deg below the boresight's horizon: the leader 20 m below is in
view from about 70 to 215 ft of horizontal range). The leader drives off, brakes hard to a
stop at 37 s, waits 10 s and drives on: the follower closes in, loses the leader below the
bottom edge of the image, holds, falls back to a hover, and takes the leader up again when it
has driven far enough ahead. Read back from the bag: the dropouts are exactly the ticks at
which the geometry puts the leader outside the view, the summary's LOS availability counts
them, guidance holds for its age limit (2 s), then falls back (no command) until the leader
is back, the vehicle hovers meanwhile, and the range error returns to the paper's band.
"""

import json
import math

import numpy as np
import pytest

from aff_common.frames import quat_to_dcm
from aff_common.ros.conversions import stamp_to_ns, state_from_odometry
from aff_common.units import FT
from aff_recording import bag, summary
from aff_recording.bag import read_metadata
from aff_sensors.los_sensor_node import build as los_build
from conftest import flight

pytestmark = pytest.mark.graph

DURATION, TICK = 80.0, 0.02  # [s]; the LOS sensor's and guidance's 50 Hz
SCENARIO = """description: the leader brakes hard to a stop, waits, drives on
segments:
  - {kind: rest, duration: 5.0}
  - {kind: accelerate, duration: 15.0, accel: 0.6096}
  - {kind: straight, duration: 15.0}
  - {kind: accelerate, duration: 2.0, accel: -4.572}
  - {kind: rest, duration: 10.0}
  - {kind: accelerate, duration: 15.0, accel: 0.6096}
  - {kind: straight, duration: 30.0}
"""
TILT, HALF_ELEVATION = math.radians(30.0), math.radians(13.0)
CONFIG = f"""los_sensor:
  ros__parameters:
    preset: camera
    mount_tilt: {TILT!r}
    fov_half_elevation: {HALF_ELEVATION!r}
"""
LOS_AGE_LIMIT_TICKS, COMMAND_AGE_LIMIT_S = 100, 0.5  # guidance's 2 s; the autopilot's hold


def _out_of_view(tmp):
    """Write the scenario and the camera's files; return the run's arguments."""
    (tmp / 'brake.yaml').write_text(SCENARIO)
    (tmp / 'camera.yaml').write_text(CONFIG)
    return ['run', '--scenario', tmp / 'brake.yaml', '--config', tmp / 'camera.yaml',
            '--duration', DURATION, '--processes', 'one', '--out', tmp / 'run', '--no-plot']


FOV = flight('out_of_view', _out_of_view)


@pytest.fixture(scope='module')
def out_of_view():
    """Fly the scenario with the camera; return the run directory."""
    return FOV()[0] / 'run'


def in_view(params, leader, follower):
    """Return whether the leader is inside the body-fixed field of view (the geometry)."""
    rel = quat_to_dcm(follower.quaternion).T @ (leader.position_ned - follower.position_ned)
    azimuth = math.atan2(rel[1], rel[0])
    elevation = math.atan2(-rel[2], math.hypot(rel[0], rel[1]))  # up positive
    return (abs(azimuth) <= params.fov_half_azimuth
            and abs(elevation + params.mount_tilt) <= params.fov_half_elevation)


def test_dropouts_are_the_ticks_the_leader_is_out_of_view(out_of_view):
    values = json.loads(read_metadata(str(out_of_view))['config']['los_sensor'])
    params = los_build(values)[0]
    assert params.camera and params.mount_tilt == TILT and params.dropout_probability == 0.0
    truth = {'/leader/odom': {}, '/follower/odom': {}}
    measured = {}
    for topic, _, msg in bag.read_messages(out_of_view, [*truth, '/follower/secondary/los']):
        t = stamp_to_ns(msg.header.stamp)
        if topic in truth:
            truth[topic][t] = state_from_odometry(msg)
        else:
            measured[t] = math.isfinite(msg.point.x)
    ticks = sorted(measured)
    assert len(ticks) == DURATION / TICK + 1
    # a measurement leaves latency_ticks after its image: none before, then the geometry's
    lag = params.latency_ticks
    expected = [k >= lag and in_view(params, truth['/leader/odom'][ticks[k - lag]],
                                     truth['/follower/odom'][ticks[k - lag]])
                for k in range(len(ticks))]
    assert [measured[t] for t in ticks] == expected
    lost = [k for k in range(lag, len(ticks)) if not expected[k]]
    # one dropout, in one piece: the leader below the image from the brake on
    assert lost == list(range(lost[0], lost[-1] + 1))
    assert 36.0 < ticks[lost[0]] * 1e-9 < 39.0 and 8.0 < len(lost) * TICK < 20.0
    with open(out_of_view / 'summary.json', encoding='utf-8') as f:
        availability = json.load(f)['los_availability']
    assert availability['ticks'] == len(ticks)
    assert availability['with_measurement'] == len(ticks) - lag - len(lost)


def test_guidance_holds_falls_back_and_recovers_when_the_leader_is_back(out_of_view):
    s = summary.load_series(out_of_view)
    t, hold = s['t'], s['sig_hold']
    los = {}
    for _, _, msg in bag.read_messages(out_of_view, ['/follower/secondary/los']):
        los[round(stamp_to_ns(msg.header.stamp) * 1e-9 / TICK)] = math.isfinite(msg.point.x)
    k = np.round(t / TICK).astype(int)
    seen = np.array([los[i] for i in k])
    gone = np.flatnonzero(~seen & (t > 1.0))
    first, last = gone[0], gone[-1]
    assert np.all(hold[:first][t[:first] > 1.0] == 0.0)
    # the law's own hold for the age limit, then the fallback until the leader is back
    assert np.all(hold[first:first + LOS_AGE_LIMIT_TICKS] == 1.0)
    assert np.all(hold[first + LOS_AGE_LIMIT_TICKS:last + 1] == 2.0)
    assert np.all(hold[last + 1:] == 0.0)  # the first image with the leader restarts it
    fallback, recovered = t[first + LOS_AGE_LIMIT_TICKS], t[last + 1]
    # the autopilot holds the last command 0.5 s, then hovers: the vehicle stops and stays
    ne = s['follower_ne']
    speed = np.hypot(*np.diff(ne, axis=0).T) / np.diff(t) / FT
    settled = (t[1:] > fallback + COMMAND_AGE_LIMIT_S + 2.0) & (t[1:] < recovered)
    assert settled.sum() > 400 and speed[settled].max() < 6.0  # [ft/s] from 12 at the fallback
    hover = ne[(t >= fallback + COMMAND_AGE_LIMIT_S) & (t < recovered)]
    assert np.max(np.linalg.norm(hover - hover[0], axis=1)) / FT < 40.0
    # back in the paper's band: 15 s after the recovery within 6 ft (measured 2.2)
    err = (s['R'] - s['sig_R_com']) / FT
    assert np.max(np.abs(err[t > recovered + 15.0])) < 6.0
    assert np.all(np.isfinite(s['sig_W_norm'])) and s['sig_W_norm'].max() < 5.0
