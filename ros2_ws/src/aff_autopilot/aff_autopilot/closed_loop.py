"""
In-process closed loop: an autopilot flying the helicopter model, no ROS (for tests and studies).

The autopilot ticks at ``1 / dt`` (100 Hz); each command is held while the plant integrates the
tick (``model.step(x, u, dt)`` sub-steps its RK4 at 2 ms, i.e. a 500 Hz plant). Navigation is
truth taken from the plant state (layout of ``aff_sim.helicopter.model``: position 0-2 [m; NED],
body velocity 3-5 [m/s; FRD], quaternion 6-9 body -> NED, rates 10-12 [rad/s; FRD], servos
15-18).

Example::

    model = HelicopterModel(load_params('rmax'))
    ap = JkAutopilot(JkParams(), JkPlantModel.from_helicopter(model))
    x0 = trim(model).state
    hold = TrajectoryCommand(x0[0:3], (0, 0, 0), heading=0.0)
    run = simulate(ap, model, lambda t, nav: hold, 60.0, x0)
    run.position, run.signals['a_h']  # (N, 3) arrays
"""

import dataclasses

import numpy as np

from aff_common.frames import quat_to_dcm, quat_to_euler

from .jk_autopilot import NavState


def nav_from_state(x):
    """Return the truth :class:`NavState` of a helicopter state vector ``x`` (19,)."""
    x = np.asarray(x, dtype=float)
    q = x[6:10]
    return NavState(position_ned=x[0:3].copy(), velocity_ned=quat_to_dcm(q) @ x[3:6],
                    quaternion=q.copy(), rates_frd=x[10:13].copy())


@dataclasses.dataclass
class SimResult:
    """
    Time series of a closed-loop run, one row per autopilot tick (before the plant step).

    Attributes
    ----------
    t : ndarray, shape (N,)
        [s].
    state : ndarray, shape (N, 19)
        Plant state (``aff_sim.helicopter`` layout).
    position, velocity : ndarray, shape (N, 3)
        [m; NED], [m/s; NED].
    euler : ndarray, shape (N, 3)
        Roll, pitch, yaw [rad] (ZYX).
    position_cmd, velocity_cmd : ndarray, shape (N, 3)
        The command [m; NED], [m/s; NED].
    heading_cmd : ndarray, shape (N,)
        [rad].
    u : ndarray, shape (N, 4)
        Actuator commands (``CHANNELS`` order).
    signals : dict of ndarray
        The autopilot's ``signals`` stacked over time (scalars give (N,), vectors (N, k)).

    """

    t: np.ndarray
    state: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    euler: np.ndarray
    position_cmd: np.ndarray
    velocity_cmd: np.ndarray
    heading_cmd: np.ndarray
    u: np.ndarray
    signals: dict

    def window(self, t0, t1=np.inf):
        """Return a boolean mask of the rows with ``t0 <= t < t1``."""
        return (self.t >= t0) & (self.t < t1)


def simulate(autopilot, model, command_fn, duration, x0, dt=0.01, reset=True, nav_fn=None):
    """
    Fly ``autopilot`` against ``model`` for ``duration`` seconds.

    Parameters
    ----------
    autopilot : JkAutopilot
        Anything with ``step(t, dt, command, nav_state) -> u`` and a ``signals`` dict.
    model : aff_sim.helicopter.HelicopterModel
        Anything with ``step(x, u, dt) -> x``.
    command_fn : callable
        ``command_fn(t, nav_state) -> TrajectoryCommand`` at each tick.
    duration : float
        Simulated time [s].
    x0 : array_like, shape (19,)
        Initial plant state.
    dt : float
        Autopilot period = plant step [s] (0.01: 100 Hz).
    reset : bool
        Call ``autopilot.reset(nav, actuators=x0[15:19])`` first (reference models start at
        the vehicle state, the servo model at the servo positions).
    nav_fn : callable, optional
        ``nav_fn(t, nav) -> nav``: turns the truth into what the autopilot sees (noise, bias,
        delay). ``None`` gives the autopilot the truth. The recorded ``position`` and
        ``velocity`` are always the truth.

    Returns
    -------
    SimResult

    Raises
    ------
    aff_sim.helicopter.DivergenceError
        If the plant diverges (the loop is unstable).

    """
    x = np.array(x0, dtype=float)
    n = int(round(duration / dt))
    if reset:
        nav = nav_from_state(x)
        autopilot.reset(nav if nav_fn is None else nav_fn(0.0, nav), actuators=x[15:19])
    rows = {k: [] for k in ('t', 'state', 'velocity', 'euler', 'pc', 'vc', 'hc', 'u')}
    sig = []
    for k in range(n):
        t = k * dt
        nav = nav_from_state(x)
        seen = nav if nav_fn is None else nav_fn(t, nav)
        cmd = command_fn(t, seen)
        u = autopilot.step(t, dt, cmd, seen)
        rows['t'].append(t)
        rows['state'].append(x)
        rows['velocity'].append(nav.velocity_ned)
        rows['euler'].append(quat_to_euler(nav.quaternion))
        rows['pc'].append(np.asarray(cmd.position_ned, dtype=float))
        rows['vc'].append(np.asarray(cmd.velocity_ned, dtype=float))
        rows['hc'].append(float(cmd.heading))
        rows['u'].append(np.array(u, dtype=float))
        sig.append(autopilot.signals)
        x = model.step(x, u, dt)
    state = np.array(rows['state'])
    signals = {key: np.array([s[key] for s in sig]) for key in (sig[0] if sig else {})}
    return SimResult(t=np.array(rows['t']), state=state, position=state[:, 0:3].copy(),
                     velocity=np.array(rows['velocity']), euler=np.array(rows['euler']),
                     position_cmd=np.array(rows['pc']), velocity_cmd=np.array(rows['vc']),
                     heading_cmd=np.array(rows['hc']), u=np.array(rows['u']), signals=signals)
