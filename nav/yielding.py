"""Giving way: a walker's predicted lane and a refuge pose outside it.

A scripted walker does not see the robot (the CrowdNav "invisible robot" case):
waiting in its way is a collision. When neither speed scaling nor a local
replan resolves a conflict, the robot steps out of the walker's **lane** to a
**refuge** and waits there until the walker has passed.

Lane
----
The walker at ``p`` (m) with velocity ``v`` (m/s) sweeps the segment
``p -> p + v * horizon_s`` over the horizon; its lane is every point closer than
``R`` to that segment (``R`` = robot + walker radius + clearance). A walker
slower than ``still_speed_m_s`` sweeps only its own disc.

Refuge
------
Among the free cells of the inflated costmap within ``max_radius_m`` of the
robot that the robot sees in a straight line, outside the lane by
``margin_m``, the refuge minimises

``cost = |q - x_robot| + w_back * max(0, -(q - x_robot) . h)``

(travel distance plus a penalty for stepping backwards against the robot's
path heading ``h``), subject to reaching it before the walker: the robot's time
``|q - x_robot| / v_robot`` must be below the walker's time to the point of its
lane nearest ``q`` (``inf`` for a still walker). ``None`` when no cell
qualifies.

Pure NumPy on :mod:`apfnav.nav.grid` cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from apfnav.nav.grid import GridMap
from apfnav.nav.lines import line_free


@dataclass(frozen=True)
class YieldParams:
    """Refuge search (m, s); see the module docstring."""

    horizon_s: float = 6.0
    margin_m: float = 0.15
    max_radius_m: float = 1.8
    back_weight: float = 1.0
    still_speed_m_s: float = 0.1


def lane_distance(points_xy_m: np.ndarray, mover_xy_m: np.ndarray, mover_v_m_s: np.ndarray,
                  horizon_s: float, still_speed_m_s: float = 0.1) -> np.ndarray:
    """(N,) distance (m) from each point (N, 2) to the walker's swept segment
    ``p -> p + v * horizon_s`` (to ``p`` when the walker is slower than
    ``still_speed_m_s``)."""
    pts = np.asarray(points_xy_m, float).reshape(-1, 2)
    p = np.asarray(mover_xy_m, float).reshape(2)
    v = np.asarray(mover_v_m_s, float).reshape(2)
    if float(np.hypot(*v)) < still_speed_m_s:
        return np.hypot(*(pts - p).T)
    d = v * horizon_s
    t = np.clip((pts - p) @ d / float(d @ d), 0.0, 1.0)
    q = p + t[:, None] * d
    return np.hypot(*(pts - q).T)


def walker_arrival_s(points_xy_m: np.ndarray, mover_xy_m: np.ndarray,
                     mover_v_m_s: np.ndarray, still_speed_m_s: float = 0.1) -> np.ndarray:
    """(N,) time (s) until the walker reaches the point of its line nearest each point
    (0 for points behind it, ``inf`` for a still walker)."""
    pts = np.asarray(points_xy_m, float).reshape(-1, 2)
    v = np.asarray(mover_v_m_s, float).reshape(2)
    speed = float(np.hypot(*v))
    if speed < still_speed_m_s:
        return np.full(len(pts), math.inf)
    along = (pts - np.asarray(mover_xy_m, float).reshape(2)) @ (v / speed)
    return np.maximum(along, 0.0) / speed


def in_lane(xy_m: np.ndarray, mover_xy_m: np.ndarray, mover_v_m_s: np.ndarray,
            conflict_radius_m: float, params: YieldParams = YieldParams()) -> bool:
    """Is the point (2,) inside the walker's lane (closer than ``R``)?"""
    return bool(lane_distance(xy_m, mover_xy_m, mover_v_m_s, params.horizon_s,
                              params.still_speed_m_s)[0] < conflict_radius_m)


def refuge(robot_xy_m: np.ndarray, heading_xy: np.ndarray, blocked: np.ndarray,
           grid: GridMap, mover_xy_m: np.ndarray, mover_v_m_s: np.ndarray,
           conflict_radius_m: float, robot_speed_m_s: float,
           params: YieldParams = YieldParams()) -> np.ndarray | None:
    """The refuge (2,) in m, or ``None`` (see the module docstring).

    Parameters
    ----------
    robot_xy_m : (2,) robot position.
    heading_xy : (2,) direction of the robot's path ahead (need not be unit).
    blocked : (rows, cols) bool, the inflated costmap (cells the centre may not use).
    grid : the costmap's geometry.
    mover_xy_m, mover_v_m_s : the walker's position and velocity.
    conflict_radius_m : ``R``.
    robot_speed_m_s : the speed the robot moves to the refuge at (> 0).
    """
    x = np.asarray(robot_xy_m, float).reshape(2)
    rows, cols = blocked.shape
    rc = int(math.ceil(params.max_radius_m / grid.resolution_m))
    c0, r0 = (int(v) for v in grid.world_to_cell(x))
    cs = np.arange(max(c0 - rc, 0), min(c0 + rc + 1, cols))
    rs = np.arange(max(r0 - rc, 0), min(r0 + rc + 1, rows))
    if len(cs) == 0 or len(rs) == 0:
        return None
    cc, rr = np.meshgrid(cs, rs)
    cc, rr = cc.ravel(), rr.ravel()
    free = ~blocked[rr, cc]
    cc, rr = cc[free], rr[free]
    q = grid.cell_to_world(np.stack([cc, rr], axis=1).astype(float))
    dist = np.hypot(*(q - x).T)
    ok = dist <= params.max_radius_m
    ok &= lane_distance(q, mover_xy_m, mover_v_m_s, params.horizon_s,
                        params.still_speed_m_s) >= conflict_radius_m + params.margin_m
    ok &= dist / max(robot_speed_m_s, 1e-6) < walker_arrival_s(
        q, mover_xy_m, mover_v_m_s, params.still_speed_m_s)
    if not ok.any():
        return None
    h = np.asarray(heading_xy, float).reshape(2)
    hn = float(np.hypot(*h))
    back = np.maximum(-(q - x) @ (h / hn), 0.0) if hn > 1e-9 else np.zeros(len(q))
    cost = np.where(ok, dist + params.back_weight * back, np.inf)
    start = (max(min(c0, cols - 1), 0), max(min(r0, rows - 1), 0))
    for k in np.argsort(cost, kind="stable"):
        if not np.isfinite(cost[k]):
            break
        if line_free(blocked, start, (int(cc[k]), int(rr[k]))) or blocked[start[1], start[0]]:
            return q[k]
    return None
