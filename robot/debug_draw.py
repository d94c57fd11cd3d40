"""What the live view draws, as plain data: the session's picture turned into debug items.

:func:`draw_items` is pure (no PyBullet): from the plan, the midpoints, the tracks, their
forecasts, the predicted collision and the occupied costmap cells it builds the lines
(endpoints and colours), texts and points that :class:`apfnav.robot.sim_gui.SimGui`
hands to PyBullet's ``addUserDebugLine`` / ``addUserDebugText`` / ``addUserDebugPoints``
(one call per line and text, one call for all points). All coordinates are world
metres; every item lies at a fixed height above the floor so it stays visible:

=====================  ===========================================  ==========  =========
item                   geometry                                     height (m)  colour
=====================  ===========================================  ==========  =========
plan                   polyline through the waypoints               ``Z_M``     PLAN
midpoints              one point each                               0.10        MIDPOINT
track                  8-segment circle of its radius, a velocity   ``Z_M``     TRACK
                       segment ``p -> p + v * 1 s``, label ``#id``
                       at 1.0 m
forecast path          polyline through the mean path, and a        ``Z_M``     TRACK
                       point at each of its positions
forecast cells         one point each                               0.02        FORECAST
collision              a cross of half size 0.2 m, label            ``Z_M``     COLLISION
                       ``collision`` at 0.6 m
occupied cells         one point each                               0.05        OCCUPIED
=====================  ===========================================  ==========  =========

The order is the table's (lines: plan, tracks, forecast paths, collision; texts: track
labels, collision; points: midpoints, forecast path points, forecast cells, occupied).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

PLAN_RGB = (0.1, 0.3, 1.0)
MIDPOINT_RGB = (1.0, 0.55, 0.0)
TRACK_RGB = (0.8, 0.1, 0.8)
COLLISION_RGB = (1.0, 0.0, 0.0)
OCCUPIED_RGB = (0.9, 0.3, 0.3)
FORECAST_RGB = (0.95, 0.6, 0.95)
Z_M = 0.03
"""Height (m) of the lines drawn on the floor."""
MIDPOINT_Z_M = 0.1
FORECAST_CELL_Z_M = 0.02
OCCUPIED_Z_M = 0.05
TRACK_LABEL_Z_M = 1.0
COLLISION_LABEL_Z_M = 0.6
CIRCLE_SEGMENTS = 8
CROSS_HALF_M = 0.2

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class DebugLine:
    """One ``addUserDebugLine``: from ``start_m`` to ``end_m`` (world, m), colour RGB 0..1."""

    start_m: Vec3
    end_m: Vec3
    rgb: Vec3


@dataclass(frozen=True)
class DebugText:
    """One ``addUserDebugText``: ``text`` at ``at_m`` (world, m), colour RGB 0..1."""

    text: str
    at_m: Vec3
    rgb: Vec3


@dataclass(frozen=True)
class DebugPoint:
    """One point of the single ``addUserDebugPoints`` item: ``at_m`` (world, m), colour."""

    at_m: Vec3
    rgb: Vec3


@dataclass(frozen=True)
class DrawItems:
    """Everything one redraw hands to PyBullet, in drawing order (module docstring)."""

    lines: tuple[DebugLine, ...] = ()
    texts: tuple[DebugText, ...] = ()
    points: tuple[DebugPoint, ...] = ()


def _v(x: float, y: float, z: float) -> Vec3:
    return float(x), float(y), float(z)


def _xy(a: np.ndarray | Sequence | None) -> np.ndarray:
    return np.asarray(a if a is not None else [], dtype=float).reshape(-1, 2)


def polyline(xy_m: np.ndarray, rgb: Vec3, z_m: float = Z_M) -> list[DebugLine]:
    """Segments between consecutive (K, 2) points at height ``z_m``: K - 1 lines."""
    xy = _xy(xy_m)
    return [DebugLine(_v(a[0], a[1], z_m), _v(b[0], b[1], z_m), rgb)
            for a, b in zip(xy[:-1], xy[1:], strict=True)]


def circle(x_m: float, y_m: float, r_m: float, rgb: Vec3, n: int = CIRCLE_SEGMENTS,
           z_m: float = Z_M) -> list[DebugLine]:
    """A regular ``n``-gon inscribed in the circle of radius ``r_m`` around ``(x, y)``,
    vertices at angles ``2 pi k / n`` (k = 0 .. n; the last closes on the first)."""
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    pts = [_v(x_m + r_m * math.cos(t), y_m + r_m * math.sin(t), z_m) for t in a]
    return [DebugLine(p, q, rgb) for p, q in zip(pts[:-1], pts[1:], strict=True)]


def cross(x_m: float, y_m: float, half_m: float, rgb: Vec3, z_m: float = Z_M
          ) -> list[DebugLine]:
    """Two diagonals of the square of half size ``half_m`` around ``(x, y)``."""
    return [DebugLine(_v(x_m - half_m, y_m - half_m, z_m), _v(x_m + half_m, y_m + half_m, z_m),
                      rgb),
            DebugLine(_v(x_m - half_m, y_m + half_m, z_m), _v(x_m + half_m, y_m - half_m, z_m),
                      rgb)]


def _points(xy_m: np.ndarray | None, z_m: float, rgb: Vec3) -> list[DebugPoint]:
    return [DebugPoint(_v(x, y, z_m), rgb) for x, y in _xy(xy_m)]


def draw_items(*, plan_xy: np.ndarray | None = None, midpoints_xy: np.ndarray | None = None,
               tracks: Sequence[Sequence[float]] = (), futures_xy: Sequence[np.ndarray] = (),
               collision_xy: Sequence[float] | None = None,
               occupied_xy: np.ndarray | None = None,
               forecast_cells_xy: np.ndarray | None = None) -> DrawItems:
    """The debug items of one redraw (pure; geometry and colours in the module docstring).

    Parameters
    ----------
    plan_xy : (K, 2) remaining plan waypoints (m), or None; fewer than 2 draw nothing.
    midpoints_xy : (M, 2) midpoints of the latest plan (m).
    tracks : ``(id, x_m, y_m, vx_m_s, vy_m_s, radius_m)`` per confirmed track.
    futures_xy : one (T, 2) predicted mean path (m) per moving track.
    collision_xy : (2,) predicted collision point (m), or None.
    occupied_xy : (N, 2) occupied costmap cell centres to mark (m).
    forecast_cells_xy : (F, 2) the predictor's likely cells (m).
    """
    lines: list[DebugLine] = []
    texts: list[DebugText] = []
    points: list[DebugPoint] = []
    if plan_xy is not None and len(_xy(plan_xy)) > 1:
        lines += polyline(plan_xy, PLAN_RGB)
    points += _points(midpoints_xy, MIDPOINT_Z_M, MIDPOINT_RGB)
    for tid, x, y, vx, vy, r in tracks:
        lines += circle(x, y, r, TRACK_RGB)
        lines.append(DebugLine(_v(x, y, Z_M), _v(x + vx, y + vy, Z_M), TRACK_RGB))
        texts.append(DebugText(f"#{int(tid)}", _v(x, y, TRACK_LABEL_Z_M), TRACK_RGB))
    for fut in futures_xy:
        lines += polyline(fut, TRACK_RGB)
        points += _points(fut, Z_M, TRACK_RGB)
    points += _points(forecast_cells_xy, FORECAST_CELL_Z_M, FORECAST_RGB)
    if collision_xy is not None:
        cx, cy = float(collision_xy[0]), float(collision_xy[1])
        lines += cross(cx, cy, CROSS_HALF_M, COLLISION_RGB)
        texts.append(DebugText("collision", _v(cx, cy, COLLISION_LABEL_Z_M), COLLISION_RGB))
    points += _points(occupied_xy, OCCUPIED_Z_M, OCCUPIED_RGB)
    return DrawItems(tuple(lines), tuple(texts), tuple(points))
