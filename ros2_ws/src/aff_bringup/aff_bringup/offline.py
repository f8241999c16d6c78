"""
The whole closed loop in one process, from the ROS-free cores alone.

Used by the closed-loop tests, as the speed floor of the benchmark and as the reference for the
ROS lockstep graph, which follows exactly the same schedule:

* exchange tick 100 Hz, ``t_k = k * tick`` with an integer tick count ``k``;
* per tick: (1) plant and leader truth at t_k; (2) navigation estimate at t_k; (3) on a guidance
  tick (every ``tick_rate / guidance.rate_hz`` ticks, 50 Hz by default) the LOS measurement at t_k
  from the two truths and the guidance step at t_k, giving command(t_k); (4) the autopilot at
  t_k uses nav(t_k) and the latest guidance command stamped **strictly before** t_k (one-sample
  computation/datalink delay; before the first one it holds the own position at k = 0 with zero
  velocity and the current heading); (5) the plant integrates from t_k to t_{k+1} with the
  autopilot output.

Default geometry (docs/paper-notes.md §6.1): leader at (0, 0) heading North, follower at (-200 ft, 0)
heading North at the plant's altitude, 200 s of the paper's box scenario. Frames and units:
NED [m], [m/s], headings [rad, from North, clockwise].
"""

import dataclasses
import math

import numpy as np

from aff_autopilot.point_mass_tracker import PointMassTracker, TrackerParams
from aff_common.los import leader_los_velocity
from aff_common.units import FT
from aff_guidance.guidance import GuidanceMeasurement, GuidanceParams, make_guidance
from aff_sensors.los_sensor import LosSensor, LosSensorParams
from aff_sensors.navigation import Navigation, NavigationParams
from aff_sim.leader import LeaderTrajectory, paper_box
from aff_sim.point_mass import PointMassParams, PointMassPlant

TICK_RATE_HZ = 100
"""Exchange rate of the lockstep schedule [Hz]."""


@dataclasses.dataclass
class OfflineResult:
    """
    Time histories of one offline run (SI, NED).

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Exchange ticks t_k [s].
    leader_position, leader_velocity : numpy.ndarray, shape (N, 3)
        Leader truth [m], [m/s; NED] at t_k.
    leader_speed, leader_heading : numpy.ndarray, shape (N,)
        Leader speed [m/s] and heading [rad].
    follower_position, follower_velocity : numpy.ndarray, shape (N, 3)
        Follower truth [m], [m/s; NED] at t_k.
    follower_heading : numpy.ndarray, shape (N,)
        Follower heading [rad].
    plant_velocity_cmd : numpy.ndarray, shape (N, 2)
        Autopilot output applied over [t_k, t_k+1) [m/s; North, East].
    plant_heading_cmd : numpy.ndarray, shape (N,)
        Autopilot heading command [rad].
    t_guidance : numpy.ndarray, shape (M,)
        Guidance ticks [s].
    position_cmd, velocity_cmd, accel_cmd : numpy.ndarray, shape (M, 2)
        Guidance command [m], [m/s], [m/s^2; North, East].
    heading_cmd : numpy.ndarray, shape (M,)
        Guidance heading command (unwrapped lambda_A) [rad].
    los_range, los_azimuth : numpy.ndarray, shape (M,)
        LOS measurement used (NaN when dropped) [m], [rad].
    true_range, true_los_velocity : numpy.ndarray, shape (M,)
        Truth at the guidance ticks: horizontal range [m] and the leader's velocity along the
        true LOS ``V_L cos(psi_L - lambda_A)`` [m/s] (the NN's target, Fig. 11).
    signals : dict of str to numpy.ndarray, shape (M,)
        The guidance law's signals (NaN where a tick did not report one).

    """

    t: np.ndarray
    leader_position: np.ndarray
    leader_velocity: np.ndarray
    leader_speed: np.ndarray
    leader_heading: np.ndarray
    follower_position: np.ndarray
    follower_velocity: np.ndarray
    follower_heading: np.ndarray
    plant_velocity_cmd: np.ndarray
    plant_heading_cmd: np.ndarray
    t_guidance: np.ndarray
    position_cmd: np.ndarray
    velocity_cmd: np.ndarray
    accel_cmd: np.ndarray
    heading_cmd: np.ndarray
    los_range: np.ndarray
    los_azimuth: np.ndarray
    true_range: np.ndarray
    true_los_velocity: np.ndarray
    signals: dict


def run_offline(guidance=None, plant=None, tracker=None, los=None, navigation=None,
                scenario=None, duration=200.0, los_seed=1, nav_seed=2,
                follower_position_ned=(-200.0 * FT, 0.0, 0.0), follower_heading=0.0,
                leader_position_ned=(0.0, 0.0, 0.0), leader_heading=0.0):
    """
    Run the closed loop with the lockstep schedule of this module and return its histories.

    Parameters
    ----------
    guidance : aff_guidance.params.GuidanceParams, optional
        Guidance law and mode (default: the paper's adaptive law).
    plant : aff_sim.point_mass.PointMassParams, optional
        Point-mass plant (its altitude sets the follower's height).
    tracker : aff_autopilot.point_mass_tracker.TrackerParams, optional
        Point-mass autopilot.
    los : aff_sensors.los_sensor.LosSensorParams, optional
        LOS sensor (default ideal).
    navigation : aff_sensors.navigation.NavigationParams, optional
        Navigation (default truth).
    scenario : aff_sim.leader.Scenario, optional
        Leader scenario (default :func:`aff_sim.leader.paper_box`).
    duration : float
        Simulated time [s]; the run has ``round(duration * 100)`` ticks.
    los_seed, nav_seed : int
        Seeds of the sensor streams (the ROS nodes' defaults).
    follower_position_ned, leader_position_ned : array_like, shape (3,)
        Initial positions [m; NED] (the follower's Down is replaced by the plant altitude).
    follower_heading, leader_heading : float
        Initial headings [rad, from North, clockwise].

    Returns
    -------
    OfflineResult

    Raises
    ------
    ValueError
        If the guidance rate does not divide the exchange rate.

    """
    guidance = guidance or GuidanceParams()
    ticks_per_guidance = TICK_RATE_HZ / guidance.rate_hz
    if abs(ticks_per_guidance - round(ticks_per_guidance)) > 1e-9 or ticks_per_guidance < 1:
        raise ValueError(f'guidance.rate_hz = {guidance.rate_hz!r} Hz must divide the '
                         f'{TICK_RATE_HZ} Hz exchange rate')
    ticks_per_guidance = int(round(ticks_per_guidance))
    tick = 1.0 / TICK_RATE_HZ
    dt_g = ticks_per_guidance * tick
    law = make_guidance(guidance)
    follower = PointMassPlant(plant or PointMassParams(), follower_position_ned, follower_heading)
    leader = LeaderTrajectory(scenario or paper_box(), leader_position_ned, leader_heading)
    autopilot = PointMassTracker(tracker or TrackerParams())
    sensor = LosSensor(los or LosSensorParams(), los_seed)
    nav = Navigation(navigation or NavigationParams(), nav_seed)

    n = int(round(duration * TICK_RATE_HZ))
    m = (n + ticks_per_guidance - 1) // ticks_per_guidance
    rec = {name: np.zeros(shape) for name, shape in (
        ('lp', (n, 3)), ('lv', (n, 3)), ('ls', n), ('lh', n), ('fp', (n, 3)), ('fv', (n, 3)),
        ('fh', n), ('pvc', (n, 2)), ('phc', n), ('tg', m), ('pc', (m, 2)), ('vc', (m, 2)),
        ('ac', (m, 2)), ('hc', m), ('lr', m), ('la', m), ('tr', m), ('tlv', m))}
    signals = []
    active = None       # latest command with a stamp strictly before the current tick
    j = 0
    for k in range(n):
        t = k * tick
        # (1) truth at t_k
        lead = leader.state(t)
        fp, fv, fh = follower.position_ned.copy(), follower.velocity_ned.copy(), follower.heading
        # (2) navigation at t_k
        est = nav.estimate(fp, fv, fh)
        # (3) LOS and guidance at t_k
        new = None
        if k % ticks_per_guidance == 0:
            meas_los = sensor.measure(lead.position_ned, fp)
            meas = GuidanceMeasurement(meas_los.range, meas_los.azimuth,
                                       est.position_ned[:2].copy(), est.velocity_ned[:2].copy(),
                                       est.heading)
            new = law.step(t, dt_g, meas)
            dn, de = lead.position_ned[0] - fp[0], lead.position_ned[1] - fp[1]
            rec['tg'][j] = t
            rec['pc'][j], rec['vc'][j], rec['ac'][j] = (new.position_cmd_ne, new.velocity_cmd_ne,
                                                        new.accel_cmd_ne)
            rec['hc'][j] = new.heading_cmd
            rec['lr'][j], rec['la'][j] = meas_los.range, meas_los.azimuth
            rec['tr'][j] = math.hypot(dn, de)
            rec['tlv'][j] = leader_los_velocity(lead.speed, lead.heading, math.atan2(de, dn))
            signals.append(new.signals)
            j += 1
        # (4) autopilot at t_k with the command stamped before t_k
        if active is None:
            v_cmd, h_cmd = autopilot.step(est.position_ned, np.zeros(2), est.heading,
                                          est.position_ned, est.velocity_ned, est.heading)
        else:
            v_cmd, h_cmd = autopilot.step(active.position_cmd_ne, active.velocity_cmd_ne,
                                          active.heading_cmd, est.position_ned,
                                          est.velocity_ned, est.heading)
        # (5) plant from t_k to t_k+1
        follower.step(v_cmd, h_cmd, tick)
        if new is not None:
            active = new
        rec['lp'][k], rec['lv'][k], rec['ls'][k], rec['lh'][k] = (
            lead.position_ned, lead.velocity_ned, lead.speed, lead.heading)
        rec['fp'][k], rec['fv'][k], rec['fh'][k] = fp, fv, fh
        rec['pvc'][k], rec['phc'][k] = v_cmd, h_cmd

    keys = sorted({key for s in signals for key in s})
    sig = {key: np.array([s.get(key, math.nan) for s in signals]) for key in keys}
    return OfflineResult(
        t=np.arange(n) * tick, leader_position=rec['lp'], leader_velocity=rec['lv'],
        leader_speed=rec['ls'], leader_heading=rec['lh'], follower_position=rec['fp'],
        follower_velocity=rec['fv'], follower_heading=rec['fh'], plant_velocity_cmd=rec['pvc'],
        plant_heading_cmd=rec['phc'], t_guidance=rec['tg'], position_cmd=rec['pc'],
        velocity_cmd=rec['vc'], accel_cmd=rec['ac'], heading_cmd=rec['hc'],
        los_range=rec['lr'], los_azimuth=rec['la'], true_range=rec['tr'],
        true_los_velocity=rec['tlv'], signals=sig)


def run_offline_helicopter(guidance=None, jk=None, helicopter_params='rmax', wind=None,
                           scenario=None, duration=200.0, altitude=20.0,
                           follower_position_ne=(-200.0 * FT, 0.0), follower_heading=0.0):
    """
    Run the paper's full loop with the 6-DOF helicopter in one process, same schedule.

    Ideal sensors; guidance (50 Hz) -> Johnson-Kannan autopilot (100 Hz, the command
    stamped strictly before its tick) -> helicopter plant (RK4 at 500 Hz), exactly as the
    ROS lockstep graph with ``--plant helicopter`` runs it, with the graph's autopilot
    values (:data:`aff_autopilot.jk_autopilot.PAPER_LOOP`) unless ``jk`` is given. Used as
    the speed floor of the helicopter benchmark and by the autopilot's paper-loop test.

    Returns
    -------
    dict of numpy arrays on the guidance ticks: ``t`` [s], ``range`` [m], ``roll``,
    ``pitch``, ``heading``, ``los_angle`` [rad], ``position_ne`` (n, 2) [m].

    """
    from aff_autopilot.jk_autopilot import JkAutopilot, JkParams, JkPlantModel, PAPER_LOOP
    from aff_autopilot.jk_autopilot import TrajectoryCommand as JkCommand
    from aff_sim.helicopter import HelicopterModel, load_params
    from aff_sim.helicopter.atmosphere import WindParams
    from aff_sim.plant_backends import HelicopterBackend

    guidance = guidance or GuidanceParams()
    law = make_guidance(guidance)
    plant = HelicopterBackend(helicopter_params, wind or WindParams(), follower_position_ne[0],
                              follower_position_ne[1], altitude, follower_heading)
    jk = jk or dataclasses.replace(JkParams(), **PAPER_LOOP)
    autopilot = JkAutopilot(jk, JkPlantModel.from_helicopter(
        HelicopterModel(load_params(helicopter_params))))
    leader = LeaderTrajectory(scenario or paper_box())
    ticks_per_guidance = int(round(TICK_RATE_HZ / guidance.rate_hz))
    tick = 1.0 / TICK_RATE_HZ
    active = hold = None
    rows = []
    for k in range(int(round(duration * TICK_RATE_HZ))):
        t = k * tick
        state = plant.vehicle_state()
        new = None
        if k % ticks_per_guidance == 0:
            lead = leader.state(t)
            dn, de = (lead.position_ned[0] - state.position_ned[0],
                      lead.position_ned[1] - state.position_ned[1])
            r, lam = math.hypot(dn, de), math.atan2(de, dn)
            new = law.step(t, ticks_per_guidance * tick, GuidanceMeasurement(
                r, lam, state.position_ned[:2], state.velocity_ned[:2], state.heading))
            rows.append((t, r, *state.euler, lam, *state.position_ned[:2]))
        if active is None:
            hold = hold or JkCommand(state.position_ned.copy(), (0.0, 0.0, 0.0),
                                     heading=state.heading)
            command = hold
        else:
            command = JkCommand([*active.position_cmd_ne, -altitude],
                                [*active.velocity_cmd_ne, 0.0], [*active.accel_cmd_ne, 0.0],
                                active.heading_cmd)
        autopilot.step(t, tick, command, state)
        plant.step(autopilot.command_dict(), tick)
        if new is not None:
            active = new
    a = np.array(rows)
    return {'t': a[:, 0], 'range': a[:, 1], 'roll': a[:, 2], 'pitch': a[:, 3],
            'heading': a[:, 4], 'los_angle': a[:, 5], 'position_ne': a[:, 6:8]}
