"""
The live 3-D scene of a run: plain geometry from the vehicles' states, then Foxglove messages.

ROS-free. :func:`build_scene` is a pure function of the vehicles' states (:class:`VehicleView`:
position and attitude as the odometry carries them, the trail, the target and the commanded
range) and returns plain :class:`Entity` records, which the tests read;
:func:`scene_update` and :func:`frame_transforms` turn them into the foxglove-sdk messages
that ``aff_recording.live`` publishes.

Frames: ``map`` is the odometry's world frame (ENU, REP 103: x East, y North, z up [m]); each
vehicle's body frame is ``<name>/base_link`` (FLU), placed by a transform from ``map``. A
vehicle's body (and rotor disc, for the helicopter) is drawn in its ``base_link``, frame-locked,
so it moves with the transforms; the trail, the LOS line and the range ring are in ``map``.
"""

import collections
import dataclasses
import math

from foxglove.messages import (Color, CubePrimitive, CylinderPrimitive, FrameTransform,
                               FrameTransforms, LinePrimitive, LinePrimitiveLineType, Point3,
                               Pose, Quaternion, SceneEntity, SceneUpdate, Timestamp, Vector3)

WORLD_FRAME = 'map'
TRAIL_S = 20.0
"""How much of each vehicle's past path the trail shows [s, sim time]."""
TRAIL_PERIOD_S = 0.2
"""One trail point per this much sim time [s]."""
RING_POINTS = 72

LEADER_COLOR = (0.90, 0.30, 0.15, 1.0)
FOLLOWER_COLOR = (0.15, 0.45, 0.90, 1.0)
ROTOR_COLOR = (0.6, 0.6, 0.6, 0.35)
LOS_COLOR = (1.0, 0.85, 0.1, 1.0)
RING_COLOR = (0.2, 0.8, 0.3, 0.8)

BODY_SIZE = (3.6, 0.9, 1.0)
"""The helicopter's fuselage box [m; FLU] (R-Max class)."""
ROTOR_DIAMETER = 3.1
"""Main rotor disc [m] (R-Max class), drawn 0.7 m above the body's centre."""
POINT_MASS_SIZE = (2.0, 2.0, 2.0)
"""A point-mass vehicle: a box of this size [m] (it has no attitude of its own)."""


@dataclasses.dataclass(frozen=True)
class VehicleView:
    """
    One vehicle as the scene draws it.

    Attributes
    ----------
    name : str
        Its name, the namespace without the slash (``leader``, ``follower_1``).
    position : tuple of 3 float
        [m; ENU, map].
    orientation : tuple of 4 float
        Body (FLU) to map, ``(x, y, z, w)`` as the odometry carries it.
    leader : bool
        The formation's leader (coloured apart).
    rotor : bool
        Flown by the helicopter model: drawn with its rotor disc.
    trail : tuple of positions
        Its past positions, oldest first [m; ENU, map].
    target : str or None
        The name of the vehicle it keeps station on (a follower's), else None.
    range_cmd : float or None
        Its commanded range to the target [m].

    """

    name: str
    position: tuple
    orientation: tuple
    leader: bool = False
    rotor: bool = False
    trail: tuple = ()
    target: str = None
    range_cmd: float = None


@dataclasses.dataclass(frozen=True)
class Box:
    """A box centred at ``center`` [m] of ``size`` [m] in its entity's frame."""

    center: tuple
    size: tuple
    color: tuple


@dataclasses.dataclass(frozen=True)
class Disc:
    """A flat cylinder (rotor disc) centred at ``center`` [m], ``diameter`` [m] across."""

    center: tuple
    diameter: float
    thickness: float
    color: tuple


@dataclasses.dataclass(frozen=True)
class Line:
    """A polyline through ``points`` [m] in its entity's frame; ``loop`` closes it."""

    points: tuple
    color: tuple
    thickness: float = 0.3
    loop: bool = False


@dataclasses.dataclass(frozen=True)
class Entity:
    """One scene entity: an id, its frame, and its primitives."""

    id: str
    frame_id: str
    frame_locked: bool = False
    boxes: tuple = ()
    discs: tuple = ()
    lines: tuple = ()


def base_link(name):
    """Return the body frame of vehicle ``name``: ``<name>/base_link``."""
    return f'{name}/base_link'


class Trail:
    """The last :data:`TRAIL_S` of a vehicle's path, a point per :data:`TRAIL_PERIOD_S`."""

    def __init__(self, window_s=TRAIL_S, period_s=TRAIL_PERIOD_S):
        self._period_ns = round(period_s * 1e9)
        self._points = collections.deque(maxlen=int(round(window_s / period_s)) + 1)
        self._next_ns = None

    def add(self, t_ns, position):
        """Keep ``position`` [m] at sim time ``t_ns`` [ns] if a trail point is due."""
        if self._next_ns is not None and t_ns < self._next_ns:
            return
        self._points.append(tuple(position))
        self._next_ns = (t_ns // self._period_ns + 1) * self._period_ns

    def points(self):
        """Return the kept positions, oldest first."""
        return tuple(self._points)


def ring(center, radius, n=RING_POINTS):
    """Return ``n`` points of the horizontal circle of ``radius`` [m] about ``center``."""
    cx, cy, cz = center
    return tuple((cx + radius * math.cos(2.0 * math.pi * k / n),
                  cy + radius * math.sin(2.0 * math.pi * k / n), cz) for k in range(n))


def build_scene(vehicles):
    """
    Return the scene's entities (plain :class:`Entity` records) for ``vehicles``.

    Per vehicle, id ``<name>``: its body in its ``base_link`` (a box; for the helicopter also
    the rotor disc), the leader in :data:`LEADER_COLOR`, followers in :data:`FOLLOWER_COLOR`;
    ``<name>/trail``: its trail. Per follower whose target is among ``vehicles``:
    ``<name>/los``, the line from it to the target, and ``<name>/range``, the ring of radius
    ``range_cmd`` about the target, level with it.
    """
    by_name = {v.name: v for v in vehicles}
    entities = []
    for v in vehicles:
        color = LEADER_COLOR if v.leader else FOLLOWER_COLOR
        if v.rotor:
            body = Entity(v.name, base_link(v.name), True,
                          boxes=(Box((0.0, 0.0, 0.0), BODY_SIZE, color),),
                          discs=(Disc((0.0, 0.0, 0.7), ROTOR_DIAMETER, 0.05, ROTOR_COLOR),))
        else:
            body = Entity(v.name, base_link(v.name), True,
                          boxes=(Box((0.0, 0.0, 0.0), POINT_MASS_SIZE, color),))
        entities.append(body)
        if len(v.trail) > 1:
            entities.append(Entity(f'{v.name}/trail', WORLD_FRAME,
                                   lines=(Line(v.trail, color[:3] + (0.6,), 0.15),)))
        target = by_name.get(v.target)
        if target is None:
            continue
        entities.append(Entity(f'{v.name}/los', WORLD_FRAME,
                               lines=(Line((tuple(v.position), tuple(target.position)),
                                           LOS_COLOR, 0.1),)))
        if v.range_cmd:
            entities.append(Entity(f'{v.name}/range', WORLD_FRAME,
                                   lines=(Line(ring(target.position, v.range_cmd), RING_COLOR,
                                               0.2, loop=True),)))
    return entities


# --- the foxglove-sdk messages ------------------------------------------------------------

def _timestamp(t_ns):
    return Timestamp(sec=t_ns // 1_000_000_000, nsec=t_ns % 1_000_000_000)


def _color(rgba):
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _pose(center):
    return Pose(position=Vector3(x=center[0], y=center[1], z=center[2]),
                orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


def scene_update(entities, t_ns):
    """Return the foxglove ``SceneUpdate`` of ``entities`` stamped ``t_ns`` [ns]."""
    stamp = _timestamp(t_ns)
    out = []
    for e in entities:
        cubes = [CubePrimitive(pose=_pose(b.center), size=Vector3(x=b.size[0], y=b.size[1],
                                                                  z=b.size[2]),
                               color=_color(b.color)) for b in e.boxes]
        cylinders = [CylinderPrimitive(pose=_pose(d.center), size=Vector3(
            x=d.diameter, y=d.diameter, z=d.thickness), bottom_scale=1.0, top_scale=1.0,
            color=_color(d.color)) for d in e.discs]
        lines = [LinePrimitive(
            type=LinePrimitiveLineType.LineLoop if ln.loop else LinePrimitiveLineType.LineStrip,
            pose=_pose((0.0, 0.0, 0.0)), thickness=ln.thickness, scale_invariant=False,
            points=[Point3(x=p[0], y=p[1], z=p[2]) for p in ln.points],
            color=_color(ln.color)) for ln in e.lines]
        out.append(SceneEntity(timestamp=stamp, frame_id=e.frame_id, id=e.id,
                               frame_locked=e.frame_locked, cubes=cubes, cylinders=cylinders,
                               lines=lines))
    return SceneUpdate(entities=out)


def frame_transforms(vehicles, t_ns):
    """Return the foxglove ``FrameTransforms`` map -> each vehicle's base_link at ``t_ns``."""
    stamp = _timestamp(t_ns)
    return FrameTransforms(transforms=[FrameTransform(
        timestamp=stamp, parent_frame_id=WORLD_FRAME, child_frame_id=base_link(v.name),
        translation=Vector3(x=v.position[0], y=v.position[1], z=v.position[2]),
        rotation=Quaternion(x=v.orientation[0], y=v.orientation[1], z=v.orientation[2],
                            w=v.orientation[3])) for v in vehicles])
