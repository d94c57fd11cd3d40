"""Foxglove protobuf messages from the session's arrays (world metres, seconds).

One function per message kind; each takes plain NumPy arrays and returns a
``foxglove_schemas_protobuf`` message. Time stamps are *simulated* session time
(``t_s`` seconds from the session's start, written as a Unix time near 1970).

Grids follow :mod:`apfnav.nav.grid` (array row 0 is the *top* row, ``origin_m``
the lower-left corner); a ``foxglove.Grid``'s data starts at its origin corner
(the *bottom* row, y-major), so the rows are flipped on the way out:
``data_row r = grid_row (rows - 1 - r)`` (:func:`grid_values` reverses it).
Each cell is 5 bytes: ``value`` (uint8, see :data:`MAP_FREE` ...) then
``red, green, blue, alpha`` (uint8) so that Foxglove and Lichtblick colour it
without any panel setting.

Needs the ``viz`` extra (``mcap``, ``mcap-protobuf-support``,
``foxglove-schemas-protobuf``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from foxglove_schemas_protobuf.ArrowPrimitive_pb2 import ArrowPrimitive
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Grid_pb2 import Grid
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneEntityDeletion_pb2 import SceneEntityDeletion
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.TextPrimitive_pb2 import TextPrimitive
from foxglove_schemas_protobuf.Vector2_pb2 import Vector2
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp

from apfnav.recording.forecast import (
    CELLS_EVERY_S,
    Forecast,
    drawn_steps,
    ellipse_xy,
    path_forecast,
)

MAP_FREE = 0
"""Grid ``value`` of a free cell (ROS occupancy convention: 0 free, 100 occupied)."""
MAP_INFLATED = 50
"""``/costmap``: free but within the planner's inflation radius of an obstacle."""
MAP_OCCUPIED = 100
MAP_UNKNOWN = 255
"""``/costmap``: never observed (nor known in advance)."""

_PALETTE = np.zeros((256, 4), np.uint8)
_PALETTE[MAP_FREE] = (235, 235, 235, 255)
_PALETTE[MAP_INFLATED] = (250, 190, 90, 140)
_PALETTE[MAP_OCCUPIED] = (30, 30, 30, 255)
_PALETTE[MAP_UNKNOWN] = (120, 120, 140, 60)
COSTMAP_PALETTE = _PALETTE.copy()
"""RGBA per value for ``/costmap``: free cells see-through, occupied red."""
COSTMAP_PALETTE[MAP_FREE] = (80, 200, 120, 40)
COSTMAP_PALETTE[MAP_OCCUPIED] = (220, 40, 40, 220)
COSTMAP_PALETTE[MAP_UNKNOWN] = (0, 0, 0, 0)

GRID_CELL_BYTES = 5
_U8 = PackedElementField.NumericType.UINT8
_F32 = PackedElementField.NumericType.FLOAT32


def stamp(t_s: float) -> Timestamp:
    """Session time (s) as a protobuf Timestamp."""
    ns = time_ns(t_s)
    return Timestamp(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)


def time_ns(t_s: float) -> int:
    """Session time (s) -> integer nanoseconds (MCAP log time), rounded."""
    return max(int(round(float(t_s) * 1e9)), 0)


def yaw_quaternion(yaw_rad: float) -> Quaternion:
    """Rotation by ``yaw_rad`` about +z: ``(0, 0, sin(yaw/2), cos(yaw/2))``."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw_rad), w=math.cos(0.5 * yaw_rad))


def quaternion_yaw(q: Quaternion) -> float:
    """Yaw (rad, in (-pi, pi]) of a quaternion: ``atan2(2(wz + xy), 1 - 2(y^2 + z^2))``."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def matrix_quaternion(R: np.ndarray) -> Quaternion:
    """Unit quaternion of a 3x3 rotation matrix (Shepperd's method, the largest pivot)."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        w, x, y, z = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, \
            (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        w, x, y, z = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, \
            (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        w, x, y, z = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, \
            (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        w, x, y, z = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, \
            (R[1, 2] + R[2, 1]) / s, 0.25 * s
    return Quaternion(x=x, y=y, z=z, w=w)


def pose2d(x_m: float, y_m: float, yaw_rad: float, z_m: float = 0.0) -> Pose:
    """A planar pose as a foxglove Pose."""
    return Pose(position=Vector3(x=float(x_m), y=float(y_m), z=float(z_m)),
                orientation=yaw_quaternion(float(yaw_rad)))


def pose_in_frame(pose3: Sequence[float], frame_id: str, t_s: float) -> PoseInFrame:
    """``(x_m, y_m, theta_rad)`` as ``foxglove.PoseInFrame``."""
    return PoseInFrame(timestamp=stamp(t_s), frame_id=frame_id,
                       pose=pose2d(pose3[0], pose3[1], pose3[2]))


def transform(parent: str, child: str, t_s: float, xyz: Sequence[float],
              rotation: Quaternion) -> FrameTransform:
    """One ``foxglove.FrameTransform``: the child frame's pose in the parent frame."""
    return FrameTransform(timestamp=stamp(t_s), parent_frame_id=parent, child_frame_id=child,
                          translation=Vector3(x=float(xyz[0]), y=float(xyz[1]),
                                              z=float(xyz[2])),
                          rotation=rotation)


def tf_tree(t_s: float, odom_pose3: Sequence[float], *,
            map_to_odom3: Sequence[float] = (0.0, 0.0, 0.0),
            camera_in_base: np.ndarray | None = None) -> FrameTransforms:
    """``map -> odom -> base_link (-> camera)`` at one tick.

    ``odom -> base_link`` is the odometry pose; ``map -> odom`` the correction of a
    localizer (identity without one: odometry starts at the true start pose, so the
    odom frame is the world frame and its drift shows as ``/pose/true`` versus
    ``/pose/odom``); ``base_link -> camera`` the fixed 4x4 mount of the depth
    camera's optical frame.
    """
    m = map_to_odom3
    out = [transform("map", "odom", t_s, (m[0], m[1], 0.0), yaw_quaternion(m[2])),
           transform("odom", "base_link", t_s, (odom_pose3[0], odom_pose3[1], 0.0),
                     yaw_quaternion(odom_pose3[2]))]
    if camera_in_base is not None:
        T = np.asarray(camera_in_base, dtype=float)
        out.append(transform("base_link", "camera", t_s, T[:3, 3], matrix_quaternion(T[:3, :3])))
    return FrameTransforms(transforms=out)


def grid_message(values: np.ndarray, resolution_m: float, origin_m: Sequence[float],
                 frame_id: str, t_s: float, palette: np.ndarray = _PALETTE) -> Grid:
    """A (rows, cols) uint8 value array in :mod:`apfnav.nav.grid` order as ``foxglove.Grid``.

    Cells are ``value, red, green, blue, alpha`` (5 bytes, colours from
    ``palette`` (256, 4) uint8); rows are flipped so that data row 0 is the grid's
    bottom row at ``origin_m`` (see the module docstring).
    """
    v = np.ascontiguousarray(np.asarray(values, dtype=np.uint8)[::-1])
    rows, cols = v.shape
    cells = np.empty((rows, cols, GRID_CELL_BYTES), np.uint8)
    cells[..., 0] = v
    cells[..., 1:] = palette[v]
    fields = [PackedElementField(name=n, offset=i, type=_U8)
              for i, n in enumerate(("value", "red", "green", "blue", "alpha"))]
    return Grid(timestamp=stamp(t_s), frame_id=frame_id,
                pose=pose2d(origin_m[0], origin_m[1], 0.0), column_count=cols,
                cell_size=Vector2(x=resolution_m, y=resolution_m),
                row_stride=cols * GRID_CELL_BYTES, cell_stride=GRID_CELL_BYTES,
                fields=fields, data=cells.tobytes())


def grid_values(msg: Grid) -> np.ndarray:
    """The (rows, cols) uint8 ``value`` field of a :func:`grid_message`, back in
    :mod:`apfnav.nav.grid` row order (row 0 on top)."""
    cols = msg.column_count
    offset = next(f.offset for f in msg.fields if f.name == "value")
    data = np.frombuffer(msg.data, np.uint8).reshape(-1, msg.row_stride)
    return data[:, offset:cols * msg.cell_stride:msg.cell_stride][::-1].copy()


def point_cloud(points_m: np.ndarray, frame_id: str, t_s: float) -> PointCloud:
    """(N, 3) points (m) as ``foxglove.PointCloud`` with float32 ``x, y, z``."""
    pts = np.ascontiguousarray(np.asarray(points_m, dtype=np.float32).reshape(-1, 3))
    fields = [PackedElementField(name=n, offset=4 * i, type=_F32)
              for i, n in enumerate("xyz")]
    return PointCloud(timestamp=stamp(t_s), frame_id=frame_id, pose=pose2d(0.0, 0.0, 0.0),
                      point_stride=12, fields=fields, data=pts.tobytes())


def point_cloud_xyz(msg: PointCloud) -> np.ndarray:
    """(N, 3) float32 points of a :func:`point_cloud` message."""
    return np.frombuffer(msg.data, np.float32).reshape(-1, 3).copy()


def decimate(points: np.ndarray, max_points: int) -> np.ndarray:
    """At most ``max_points`` rows of ``points``, evenly strided (deterministic)."""
    n = len(points)
    if n <= max_points:
        return points
    if max_points <= 0:
        return points[:0]
    return points[np.linspace(0, n - 1, max_points).astype(int)]


def log_message(t_s: float, level: str, message: str, name: str = "apfnav") -> Log:
    """A ``foxglove.Log`` line (``level``: DEBUG, INFO, WARNING, ERROR) for the Log panel."""
    return Log(timestamp=stamp(t_s), level=Log.Level.Value(level), message=message, name=name)


# ------------------------------------------------------------------ scene entities

def color(r: float, g: float, b: float, a: float = 1.0) -> Color:
    return Color(r=r, g=g, b=b, a=a)


PLAN_COLOR = color(0.1, 0.4, 1.0)
MIDPOINT_COLOR = color(1.0, 0.55, 0.0)
TRACK_COLOR = color(0.8, 0.1, 0.8, 0.7)
TENTATIVE_COLOR = color(0.6, 0.6, 0.6, 0.5)
PREDICTION_COLOR = color(0.8, 0.1, 0.8, 0.5)
COLLISION_COLOR = color(1.0, 0.0, 0.0, 0.9)
TEXT_COLOR = color(1.0, 1.0, 1.0)
MOVER_COLOR = color(0.1, 0.7, 0.2, 0.35)


def _points(xy: np.ndarray, z_m: float) -> list[Point3]:
    return [Point3(x=float(x), y=float(y), z=z_m) for x, y in np.asarray(xy).reshape(-1, 2)]


def _fill(prim: CubePrimitive | SpherePrimitive, x: float, y: float, z: float, sx: float,
          sy: float, sz: float, c: Color, alpha: float | None = None) -> None:
    """Set an axis-aligned cube's or sphere's pose (m), size (m) and colour in place."""
    pos = prim.pose.position
    pos.x, pos.y, pos.z = x, y, z
    prim.pose.orientation.w = 1.0
    size = prim.size
    size.x, size.y, size.z = sx, sy, sz
    col = prim.color
    col.r, col.g, col.b = c.r, c.g, c.b
    col.a = c.a if alpha is None else alpha


def _sphere(x: float, y: float, z: float, d_m: float, c: Color) -> SpherePrimitive:
    return SpherePrimitive(pose=pose2d(x, y, 0.0, z), size=Vector3(x=d_m, y=d_m, z=d_m),
                           color=c)


def _text(x: float, y: float, z: float, text: str, c: Color | None = None) -> TextPrimitive:
    c = c if c is not None else TEXT_COLOR
    return TextPrimitive(pose=pose2d(x, y, 0.0, z), billboard=True, font_size=14.0,
                         scale_invariant=True, color=c, text=text)


def _entity(eid: str, frame_id: str, t_s: float, **prims) -> SceneEntity:
    return SceneEntity(timestamp=stamp(t_s), frame_id=frame_id, id=eid, **prims)


def scene(t_s: float, entities: Iterable[SceneEntity]) -> SceneUpdate:
    """A ``foxglove.SceneUpdate`` that first deletes every entity of the topic (so a
    track that ended disappears) and then adds ``entities``."""
    return SceneUpdate(deletions=[SceneEntityDeletion(timestamp=stamp(t_s),
                                                      type=SceneEntityDeletion.Type.ALL)],
                       entities=list(entities))


def plan_scene(waypoints_m: np.ndarray, index: int, frame_id: str, t_s: float) -> SceneUpdate:
    """The global plan: a line through the (K, 2) waypoints, a sphere on each, the
    next one (``index``) larger; empty when there is no plan."""
    wp = np.asarray(waypoints_m, dtype=float).reshape(-1, 2)
    if len(wp) == 0:
        return scene(t_s, [])
    spheres = [_sphere(x, y, 0.03, 0.12 if i == index else 0.06, PLAN_COLOR)
               for i, (x, y) in enumerate(wp)]
    line = LinePrimitive(type=LinePrimitive.Type.LINE_STRIP, pose=pose2d(0, 0, 0),
                         thickness=3.0, scale_invariant=True, points=_points(wp, 0.03),
                         color=PLAN_COLOR)
    meta = {"waypoints": str(len(wp)), "next": str(index)}
    ent = _entity("plan", frame_id, t_s, lines=[line], spheres=spheres)
    for k, v in meta.items():
        ent.metadata.add(key=k, value=v)
    return scene(t_s, [ent])


def midpoints_scene(midpoints_m: np.ndarray, frame_id: str, t_s: float) -> SceneUpdate:
    """The latest plan's APF midpoints (M, 2): an orange sphere and its order ``m1..``."""
    mp = np.asarray(midpoints_m, dtype=float).reshape(-1, 2)
    ents = [_entity(f"midpoint/{i + 1}", frame_id, t_s,
                    spheres=[_sphere(x, y, 0.05, 0.15, MIDPOINT_COLOR)],
                    texts=[_text(x, y, 0.3, f"m{i + 1}", MIDPOINT_COLOR)])
            for i, (x, y) in enumerate(mp)]
    return scene(t_s, ents)


def tracks_scene(tracks: Sequence[Sequence[float]], frame_id: str, t_s: float,
                 moving_ids: set[int] | None = None, height_m: float = 1.6) -> SceneUpdate:
    """Tracks ``(id, x_m, y_m, vx_m_s, vy_m_s, radius_m, confirmed)``: a cylinder of the
    track's radius, an arrow of its velocity (1 s long per m/s) and ``#id v m/s``."""
    moving_ids = moving_ids or set()
    ents = []
    for tid, x, y, vx, vy, r, confirmed in tracks:
        speed = math.hypot(vx, vy)
        c = TRACK_COLOR if confirmed else TENTATIVE_COLOR
        prims = {"cylinders": [CylinderPrimitive(pose=pose2d(x, y, 0.0, 0.5 * height_m),
                                                 size=Vector3(x=2 * r, y=2 * r, z=height_m),
                                                 bottom_scale=1.0, top_scale=1.0, color=c)],
                 "texts": [_text(x, y, height_m + 0.2,
                                 f"#{int(tid)} {speed:.2f} m/s"
                                 + (" moving" if int(tid) in moving_ids else "")
                                 + ("" if confirmed else " (tentative)"))]}
        if speed > 1e-3:
            prims["arrows"] = [ArrowPrimitive(pose=pose2d(x, y, math.atan2(vy, vx), 0.1),
                                              shaft_length=max(speed - 0.1, 0.01),
                                              shaft_diameter=0.04, head_length=0.1,
                                              head_diameter=0.1, color=c)]
        ents.append(_entity(f"track/{int(tid)}", frame_id, t_s, **prims))
    return scene(t_s, ents)


def movers_scene(movers: Sequence[Sequence[float]], frame_id: str, t_s: float,
                 height_m: float = 1.6) -> SceneUpdate:
    """Ground-truth movers ``(id, x_m, y_m, radius_m)``: a green cylinder and ``walker id``."""
    ents = [_entity(f"mover/{int(mid)}", frame_id, t_s,
                    cylinders=[CylinderPrimitive(pose=pose2d(x, y, 0.0, 0.5 * height_m),
                                                 size=Vector3(x=2 * r, y=2 * r, z=height_m),
                                                 bottom_scale=1.0, top_scale=1.0,
                                                 color=MOVER_COLOR)],
                    texts=[_text(x, y, height_m + 0.45, f"walker {int(mid)}", MOVER_COLOR)])
            for mid, x, y, r in movers]
    return scene(t_s, ents)


def predictions_scene(forecasts: Sequence[Forecast], collision: dict | None, frame_id: str,
                      t_s: float, *, n_sigma: float = 2.0) -> SceneUpdate:
    """What the predictor forecasts (:mod:`apfnav.recording.forecast`) and the predicted
    collision.

    forecasts : one entity ``prediction/<id>`` per track: a line through the predicted
        mean positions, a small sphere on each; the Markov chain's occupancy cells at
        the drawn steps as flat cubes of the cell's size, opacity proportional to the
        cell's probability over the largest at that time (stacked 1 cm higher per step);
        a Gaussian's ``n_sigma`` ellipse at the same steps; ``#id model +T s`` at the
        end; metadata ``model``, ``horizon_s``, ``cells``.
    collision : ``{"time_s", "point_m", "track_id", "probability"}`` of the earliest
        predicted collision on the robot's planned trajectory, or ``None``: a red
        sphere at ``point_m`` with ``#id in t s, p``.
    """
    ents = []
    for f in forecasts:
        xy = np.asarray(f.mean_xy_m, dtype=float).reshape(-1, 2)
        ok = np.isfinite(xy).all(axis=1)
        xy, times = xy[ok], np.asarray(f.times_s, dtype=float)[ok]
        if len(xy) == 0:
            continue
        lines = [LinePrimitive(type=LinePrimitive.Type.LINE_STRIP, pose=pose2d(0, 0, 0),
                               thickness=2.0, scale_invariant=True, points=_points(xy, 0.05),
                               color=PREDICTION_COLOR)]
        if f.cov_m2 is not None:
            every = drawn_steps(float(times[1] - times[0]) if len(times) > 1 else 1.0,
                                len(times) - 1, CELLS_EVERY_S)
            lines += [LinePrimitive(
                type=LinePrimitive.Type.LINE_LOOP, pose=pose2d(0, 0, 0), thickness=1.5,
                scale_invariant=True, color=PREDICTION_COLOR,
                points=_points(ellipse_xy(xy[n], f.cov_m2[n], n_sigma), 0.04)) for n in every]
        ent = _entity(f"prediction/{int(f.track_id)}", frame_id, t_s, lines=lines,
                      texts=[_text(xy[-1, 0], xy[-1, 1], 0.25,
                                   f"#{int(f.track_id)} {f.model} +{float(times[-1]):.1f} s",
                                   PREDICTION_COLOR)])
        # spheres and cells filled in place: building them as keyword messages costs
        # 3x the time, and a Markov forecast has tens to hundreds of cells per frame
        for x, y in xy[1:].tolist():
            _fill(ent.spheres.add(), x, y, 0.05, 0.08, 0.08, 0.08, PREDICTION_COLOR)
        if len(f.cells_p):
            edge = 0.95 * f.cell_m
            for k, tk in enumerate(np.unique(f.cells_t_s)):
                at = f.cells_t_s == tk
                p = f.cells_p[at]
                for (x, y), pk in zip(f.cells_xy_m[at].tolist(), (p / p.max()).tolist(),
                                      strict=True):
                    _fill(ent.cubes.add(), x, y, 0.01 * (k + 1), edge, edge, 0.005,
                          PREDICTION_COLOR, 0.05 + 0.6 * pk)
        for k, v in {"model": f.model, "horizon_s": f"{float(times[-1]):g}",
                     "cells": str(len(f.cells_p))}.items():
            ent.metadata.add(key=k, value=v)
        ents.append(ent)
    if collision is not None:
        x, y = (float(v) for v in collision["point_m"])
        label = (f"collision #{collision['track_id']} in {float(collision['time_s']):.1f} s"
                 f", p={float(collision['probability']):.2f}")
        ents.append(_entity("collision", frame_id, t_s,
                            spheres=[_sphere(x, y, 0.1, 0.3, COLLISION_COLOR)],
                            texts=[_text(x, y, 0.5, label, COLLISION_COLOR)]))
    return scene(t_s, ents)


def constant_velocity_futures(tracks: Sequence[Sequence[float]], step_s: float,
                              horizon_s: float, model: str = "constant velocity"
                              ) -> list[Forecast]:
    """Constant-velocity extrapolation ``p(t) = p + v t`` of tracks
    ``(id, x_m, y_m, vx_m_s, vy_m_s, ...)`` at ``t = 0, step_s, ..., horizon_s``, as
    path-only forecasts (for recordings converted from a log, which holds no predictor)."""
    times = np.arange(int(math.floor(horizon_s / step_s + 1e-9)) + 1) * step_s
    out = []
    for tr in tracks:
        tid, x, y, vx, vy = tr[:5]
        xy = np.stack([x + vx * times, y + vy * times], axis=1)
        out.append(path_forecast(int(tid), times, xy, model))
    return out
