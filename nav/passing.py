"""Passing a slower walker who walks the robot's way (overtaking), with clearance.

Slowing down behind a walker who goes the same way resolves nothing: the robot
trails it for ever. When the walker ahead moves along the robot's path
(``cos(angle) >= min_alignment``) slower than the robot can go, the robot
passes on the freer side.

Geometry (walker at ``p`` with velocity ``v``, speed ``u = |v|``, unit direction
``e = v / u``, lateral unit ``n``; ``R`` = robot + walker radius + clearance):

* lateral offset ``L = R + margin_m`` from the walker's line, on the side with
  more free space (both are tried, the freer first);
* with the robot at ``w`` along the line behind the walker (``d = (p - x) . e``)
  and passing at speed ``V > u``, the robot is level with the walker's front
  plus ``R`` after ``T = (d + 2 R) / (V - u)``;
* waypoints: the robot -> ``p + n L`` (beside the walker now) -> ``p + v T +
  e R + n L`` (ahead of where the walker will be) -> back onto the path at the
  first path point ahead of ``p + v T + 2 e R``; every leg must be
  collision-free on the inflated costmap.

Returns the spliced path and ``T``, or ``None`` (too narrow: the robot trails).
Pure NumPy on :mod:`apfnav.nav.grid` cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from apfnav.nav.grid import GridMap
from apfnav.nav.lines import line_free


@dataclass(frozen=True)
class PassParams:
    """See the module docstring (m, m/s, s)."""

    margin_m: float = 0.15
    min_alignment: float = 0.7
    min_speed_gain_m_s: float = 0.1
    max_duration_s: float = 20.0


def is_overtaking(path_heading_xy: np.ndarray, mover_v_m_s: np.ndarray, robot_speed_m_s: float,
                  params: PassParams = PassParams()) -> bool:
    """Does the walker go the robot's way, slower than it can go?"""
    h = np.asarray(path_heading_xy, float)
    v = np.asarray(mover_v_m_s, float)
    hn, u = float(np.hypot(*h)), float(np.hypot(*v))
    if hn < 1e-9 or u < 1e-3:
        return False
    return (float(h @ v) / (hn * u) >= params.min_alignment
            and robot_speed_m_s - u >= params.min_speed_gain_m_s)


def _first_path_point_beyond(path: np.ndarray, origin: np.ndarray, e: np.ndarray,
                             along_m: float) -> int | None:
    s = (path - origin) @ e
    idx = np.flatnonzero(s >= along_m)
    return int(idx[0]) if len(idx) else None


def passing_path(robot_xy_m: np.ndarray, path_ahead_m: np.ndarray, mover_xy_m: np.ndarray,
                 mover_v_m_s: np.ndarray, conflict_radius_m: float, robot_speed_m_s: float,
                 blocked: np.ndarray, grid: GridMap, params: PassParams = PassParams()
                 ) -> tuple[np.ndarray, float] | None:
    """(path (K, 2) m from the robot through the pass back onto ``path_ahead_m``,
    duration T in s), or ``None``; see the module docstring."""
    x = np.asarray(robot_xy_m, float).reshape(2)
    p = np.asarray(mover_xy_m, float).reshape(2)
    v = np.asarray(mover_v_m_s, float).reshape(2)
    u = float(np.hypot(*v))
    gain = robot_speed_m_s - u
    if u < 1e-6 or gain < params.min_speed_gain_m_s:
        return None
    e = v / u
    n = np.array([-e[1], e[0]])
    R = conflict_radius_m
    d = max(float((p - x) @ e), 0.0)
    T = (d + 2.0 * R) / gain
    if T > params.max_duration_s:
        return None
    L = R + params.margin_m
    path = np.asarray(path_ahead_m, float).reshape(-1, 2)
    rows, cols = blocked.shape

    def cell(q: np.ndarray) -> tuple[int, int]:
        c, r = (int(v) for v in grid.world_to_cell(q))
        return (min(max(c, 0), cols - 1), min(max(r, 0), rows - 1))

    def free(a: np.ndarray, b: np.ndarray) -> bool:
        ca, cb = cell(a), cell(b)
        return not blocked[cb[1], cb[0]] and line_free(blocked, ca, cb)

    k = _first_path_point_beyond(path, p, e, u * T + 2.0 * R)
    end_pts = [path[k]] if k is not None else []
    for side in sorted((1.0, -1.0), key=lambda sgn: -_free_run(blocked, grid, p, sgn * n, L)):
        beside = p + side * L * n
        ahead = p + v * T + e * R + side * L * n
        legs = [x, beside, ahead, *end_pts]
        if all(free(a, b) or (i == 0 and not _in_map(grid, a)) for i, (a, b) in
               enumerate(zip(legs[:-1], legs[1:], strict=True))):
            tail = path[k + 1:] if k is not None else path[-1:]
            return np.vstack([np.array(legs), tail]), T
    return None


def _in_map(grid: GridMap, q: np.ndarray) -> bool:
    c, r = (int(v) for v in grid.world_to_cell(q))
    return grid.in_bounds(c, r)


def _free_run(blocked: np.ndarray, grid: GridMap, p: np.ndarray, n: np.ndarray,
              L: float) -> float:
    """Free distance (m) from ``p`` along ``n`` up to ``2 L`` (for choosing the side)."""
    step = grid.resolution_m
    rows, cols = blocked.shape
    dist = 0.0
    while dist < 2.0 * L:
        q = p + (dist + step) * n
        c, r = (int(v) for v in grid.world_to_cell(q))
        if not (0 <= c < cols and 0 <= r < rows) or blocked[r, c]:
            break
        dist += step
    return dist if not math.isnan(dist) else 0.0
