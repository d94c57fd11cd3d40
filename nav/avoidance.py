"""Avoiding a predicted collision: scale the robot's speed, or replan locally.

The predictor (``tracking``) reports that a mover is expected at ``point_m``
at ``time_s`` from now, where the robot's planned path passes. Following the
source paper, the robot then either changes its speed within the allowed
factors or replans with midpoints on a sub-map around the collision point.

Speed scaling (conflict-zone timing)
------------------------------------
Let ``R = r_robot + r_mover + clearance`` and ``s_c`` the arc length along the
robot's path to the point of the path nearest the collision point. The mover
occupies the disc of radius ``R`` around the point during its window
``[t_in, t_out]`` (given by the predictor, or ``time_s -+ R / |v_mover|``).
At speed ``k v`` (``v`` the nominal speed, ``k`` the scale) the robot is inside
it during ``[(s_c - R) / (k v), (s_c + R) / (k v)]``. The two are disjoint when

* the robot passes first: ``(s_c + R) / (k v) <= t_in``, i.e.
  ``k >= k_fast = (s_c + R) / (v t_in)``;
* the mover passes first: ``(s_c - R) / (k v) >= t_out``, i.e.
  ``k <= k_slow = (s_c - R) / (v t_out)``.

Feasible scales are ``[k_fast, inf) U [0, k_slow]`` intersected with
``[speed_scale_min, speed_scale_max]``; the one closest to 1 is taken (1 itself
when already feasible: no action). If none is feasible -> local replan.

Local replanning window
-----------------------
A rectangle centred on the collision point, its long axis along the mover's
direction of motion (the robot's when the mover is still): half-length
``clip(along_factor * D, min_half_m, max_half_m)`` and half-width
``clip(across_factor * D, min_half_m, max_half_m)`` with ``D = 2 (r_robot + r_mover)``
the size of the combined footprint -- the faster axis of uncertainty gets the
longer side. Its bounding cell rectangle is returned, with the cells to block
for the local plan: the mover's swept corridor (radius ``r_mover + clearance``
around the segment it covers inside the window) and the path's entry and exit
points of the window, between which the local planner runs.

Pure functions on arrays; cells follow :mod:`apfnav.nav.grid`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from apfnav.nav.grid import GridMap


@dataclass(frozen=True)
class MoverIntrusion:
    """A predicted intrusion of a mover into the robot's path, as avoidance takes it.

    It carries the mover itself (footprint, velocity), so nav needs no tracker; the
    predictor's own answer, which names a track instead, is
    :class:`apfnav.tracking.collision.CollisionPrediction` (the avoid stage converts).

    Attributes
    ----------
    time_s: time from now at which the mover is expected at ``point_m`` (s).
    point_m: (x, y) of the predicted collision (m).
    mover_radius_m: the mover's footprint radius (m).
    mover_velocity_m_s: its (vx, vy) (m/s); zero when unknown.
    window_s: the mover's occupancy window ``(t_in, t_out)`` of the conflict disc,
        if the predictor gives one (s from now); else derived from the velocity.
    probability: the predictor's collision probability (for logs).
    """

    time_s: float
    point_m: tuple[float, float]
    mover_radius_m: float = 0.25
    mover_velocity_m_s: tuple[float, float] = (0.0, 0.0)
    window_s: tuple[float, float] | None = None
    probability: float = 1.0


@dataclass(frozen=True)
class LocalReplanParams:
    """Local replanning and its window (see the module docstring).

    enabled: replan locally when no speed scale is feasible (else stop).
    along_factor, across_factor: window half-length along / half-width across the
        mover's motion, in combined footprint sizes ``D = 2 (r_robot + r_mover)``.
    min_half_m, max_half_m: bounds of both half extents (m).
    """

    enabled: bool = True
    along_factor: float = 2.0
    across_factor: float = 1.0
    min_half_m: float = 0.5
    max_half_m: float = 3.0

    def __post_init__(self) -> None:
        for name in ("along_factor", "across_factor", "min_half_m", "max_half_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.min_half_m > self.max_half_m:
            raise ValueError(f"min_half_m ({self.min_half_m}) > max_half_m ({self.max_half_m})")


@dataclass(frozen=True)
class AvoidanceParams:
    """Bounds (m, s) and local replanning (:class:`LocalReplanParams`). See the module
    docstring."""

    lead_time_s: float = 3.0
    speed_scale_min: float = 0.3
    speed_scale_max: float = 1.4
    robot_radius_m: float = 0.18
    clearance_m: float = 0.1
    local_replan: LocalReplanParams = field(default_factory=LocalReplanParams)

    def __post_init__(self) -> None:
        if not 0.0 <= self.speed_scale_min <= 1.0 <= self.speed_scale_max:
            raise ValueError("need 0 <= speed_scale_min <= 1 <= speed_scale_max, got "
                             f"{self.speed_scale_min}, {self.speed_scale_max}")
        if not self.lead_time_s > 0:
            raise ValueError(f"lead_time_s must be > 0, got {self.lead_time_s!r}")


@dataclass(frozen=True)
class ReplanWindow:
    """Sub-map for local replanning around a predicted collision point.

    Attributes
    ----------
    cells: ``(col0, row0, col1, row1)``, half-open: columns ``col0 <= c < col1``,
        rows ``row0 <= r < row1`` of the grid (clipped to it).
    blocked_cells: (K, 2) int ``(col, row)`` cells to treat as occupied (mover corridor).
    center_m: the collision point.
    axis: unit vector of the window's long side (the mover's direction of motion).
    half_along_m, half_across_m: half extents of the oriented rectangle.
    entry_m, exit_m: where the robot's path enters and leaves the window (``None``
        if the path does not cross it).
    entry_index, exit_index: the waypoint indices just before entry / just after exit.
    """

    cells: tuple[int, int, int, int]
    blocked_cells: np.ndarray
    center_m: tuple[float, float]
    axis: tuple[float, float]
    half_along_m: float
    half_across_m: float
    entry_m: tuple[float, float] | None = None
    exit_m: tuple[float, float] | None = None
    entry_index: int | None = None
    exit_index: int | None = None

    def mask(self, shape: tuple[int, int]) -> np.ndarray:
        """(rows, cols) bool of the window's cells."""
        out = np.zeros(shape, bool)
        c0, r0, c1, r1 = self.cells
        out[r0:r1, c0:c1] = True
        return out

    def blocked_mask(self, shape: tuple[int, int]) -> np.ndarray:
        """(rows, cols) bool of :attr:`blocked_cells`."""
        out = np.zeros(shape, bool)
        if len(self.blocked_cells):
            out[self.blocked_cells[:, 1], self.blocked_cells[:, 0]] = True
        return out


@dataclass(frozen=True)
class AvoidanceDecision:
    """What to do about a predicted collision.

    Attributes
    ----------
    action: ``'none'`` (beyond the lead time, or the nominal speed is already
        safe), ``'slow_down'``, ``'speed_up'``, ``'replan'`` (local window), or
        ``'stop'`` (no scale works and local replanning is off or impossible).
    scale: speed factor to apply (1 for none/replan, 0 for stop).
    k_fast, k_slow: the bounds of the feasible scales (``inf`` / ``-inf`` when
        that way round is impossible).
    arc_length_m: ``s_c``; distance along the path to the collision point.
    path_offset_m: distance from the collision point to the path.
    mover_window_s: the mover's occupancy window used.
    window: the local replanning window when ``action == 'replan'``.
    """

    action: Literal["none", "slow_down", "speed_up", "replan", "stop"]
    scale: float
    k_fast: float
    k_slow: float
    arc_length_m: float
    path_offset_m: float
    mover_window_s: tuple[float, float]
    window: ReplanWindow | None = field(default=None)


def arc_length_to(path_xy_m: np.ndarray, point_m: tuple[float, float] | np.ndarray
                  ) -> tuple[float, float]:
    """Arc length from ``path[0]`` to the path point nearest ``point_m``, and the
    distance between them. ``path_xy_m`` is (K, 2), K >= 1."""
    path = np.asarray(path_xy_m, float).reshape(-1, 2)
    p = np.asarray(point_m, float)
    if len(path) == 1:
        return 0.0, float(np.hypot(*(p - path[0])))
    a, b = path[:-1], path[1:]
    ab = b - a
    seg = np.hypot(ab[:, 0], ab[:, 1])
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(seg * seg, 1e-300), 0.0, 1.0)
    q = a + ab * t[:, None]
    d = np.hypot(*(q - p).T)
    i = int(np.argmin(d))
    return float(seg[:i].sum() + t[i] * seg[i]), float(d[i])


def mover_window(c: MoverIntrusion, conflict_radius_m: float) -> tuple[float, float]:
    """The mover's occupancy window of the conflict disc: the predictor's, or
    ``time_s -+ R / |v|`` (``(-inf, inf)`` for a mover with no known velocity)."""
    if c.window_s is not None:
        return float(c.window_s[0]), float(c.window_s[1])
    speed = math.hypot(*c.mover_velocity_m_s)
    if speed < 1e-6:
        return -math.inf, math.inf
    half = conflict_radius_m / speed
    return c.time_s - half, c.time_s + half


def scale_bounds(arc_length_m: float, speed_m_s: float, window_s: tuple[float, float],
                 conflict_radius_m: float) -> tuple[float, float]:
    """``(k_fast, k_slow)`` from the module docstring's inequalities.

    ``k_fast = (s_c + R) / (v t_in)`` (``inf`` if ``t_in <= 0``: the mover is
    already there); ``k_slow = (s_c - R) / (v t_out)`` (``-inf`` if the robot
    is already inside the disc, ``s_c <= R``, or the window never ends).
    """
    if not speed_m_s > 0:
        raise ValueError(f"speed_m_s must be > 0, got {speed_m_s!r}")
    t_in, t_out = window_s
    R = conflict_radius_m
    k_fast = (arc_length_m + R) / (speed_m_s * t_in) if t_in > 0 else math.inf
    if arc_length_m <= R or not math.isfinite(t_out):
        k_slow = -math.inf
    elif t_out <= 0:
        k_slow = math.inf  # the mover has already left
    else:
        k_slow = (arc_length_m - R) / (speed_m_s * t_out)
    return k_fast, k_slow


def choose_scale(k_fast: float, k_slow: float, scale_min: float, scale_max: float
                 ) -> float | None:
    """The feasible scale in ``[scale_min, scale_max]`` closest to 1, or ``None``.

    Feasible: ``k >= k_fast`` (pass first) or ``k <= k_slow`` (let it pass).
    """
    if k_fast <= 1.0 or k_slow >= 1.0:
        return 1.0
    candidates = []
    if k_fast <= scale_max:
        candidates.append(max(k_fast, scale_min))
    if k_slow >= scale_min:
        candidates.append(min(k_slow, scale_max))
    if not candidates:
        return None
    return min(candidates, key=lambda k: abs(k - 1.0))


def replan_window(c: MoverIntrusion, grid: GridMap, params: AvoidanceParams,
                  path_xy_m: np.ndarray | None = None,
                  robot_heading: tuple[float, float] | None = None) -> ReplanWindow:
    """The local replanning window around ``c.point_m`` (see the module docstring).

    ``robot_heading`` (unit vector) orients the window when the mover's velocity
    is unknown; default the x axis.
    """
    p = np.asarray(c.point_m, float)
    v = np.asarray(c.mover_velocity_m_s, float)
    speed = float(np.hypot(*v))
    if speed > 1e-6:
        axis = v / speed
    elif robot_heading is not None and np.hypot(*robot_heading) > 0:
        axis = np.asarray(robot_heading, float) / float(np.hypot(*robot_heading))
    else:
        axis = np.array([1.0, 0.0])
    normal = np.array([-axis[1], axis[0]])
    D = 2.0 * (params.robot_radius_m + c.mover_radius_m)
    w = params.local_replan
    half_along = min(max(w.along_factor * D, w.min_half_m), w.max_half_m)
    half_across = min(max(w.across_factor * D, w.min_half_m), w.max_half_m)

    corners = np.array([p + sa * half_along * axis + sn * half_across * normal
                        for sa in (-1, 1) for sn in (-1, 1)])
    cells = grid.world_to_cell(corners)
    c0 = int(np.clip(cells[:, 0].min(), 0, grid.cols))
    c1 = int(np.clip(cells[:, 0].max() + 1, 0, grid.cols))
    r0 = int(np.clip(cells[:, 1].min(), 0, grid.rows))
    r1 = int(np.clip(cells[:, 1].max() + 1, 0, grid.rows))

    # mover corridor inside the window: segment p -+ half_along * axis (if moving)
    blocked = np.zeros((0, 2), np.int64)
    if c1 > c0 and r1 > r0:
        cc, rr = np.meshgrid(np.arange(c0, c1), np.arange(r0, r1))
        xy = grid.cell_to_world(np.stack([cc, rr], axis=-1))
        q = xy - p
        along = q @ axis
        across = q @ normal
        reach = half_along if speed > 1e-6 else 0.0
        da = np.maximum(np.abs(along) - reach, 0.0)
        dist = np.hypot(da, across)
        inside = (np.abs(along) <= half_along) & (np.abs(across) <= half_across)
        sel = inside & (dist <= c.mover_radius_m + params.clearance_m)
        blocked = np.stack([cc[sel], rr[sel]], axis=1).astype(np.int64)

    entry = exit_ = None
    i_in = i_out = None
    if path_xy_m is not None:
        entry, exit_, i_in, i_out = _path_through(np.asarray(path_xy_m, float).reshape(-1, 2),
                                                  p, axis, normal, half_along, half_across)
    return ReplanWindow((c0, r0, c1, r1), blocked, (float(p[0]), float(p[1])),
                        (float(axis[0]), float(axis[1])), half_along, half_across,
                        entry, exit_, i_in, i_out)


def _path_through(path: np.ndarray, p: np.ndarray, axis: np.ndarray, normal: np.ndarray,
                  ha: float, hc: float, step_m: float = 0.02):
    """First and last samples of the path inside the oriented rectangle."""
    if len(path) < 2:
        return None, None, None, None
    pts, idx = [], []
    for k in range(len(path) - 1):
        a, b = path[k], path[k + 1]
        n = max(int(math.ceil(np.hypot(*(b - a)) / step_m)), 1)
        t = np.arange(n) / n
        pts.append(a + (b - a) * t[:, None])
        idx.append(np.full(n, k))
    pts.append(path[-1:])
    idx.append(np.array([len(path) - 2]))
    P = np.vstack(pts)
    I = np.concatenate(idx)
    q = P - p
    inside = (np.abs(q @ axis) <= ha) & (np.abs(q @ normal) <= hc)
    if not inside.any():
        return None, None, None, None
    w = np.flatnonzero(inside)
    e, x = P[w[0]], P[w[-1]]
    return ((float(e[0]), float(e[1])), (float(x[0]), float(x[1])), int(I[w[0]]),
            min(int(I[w[-1]]) + 1, len(path) - 1))


def decide(c: MoverIntrusion, path_xy_m: np.ndarray, speed_m_s: float,
           params: AvoidanceParams, grid: GridMap | None = None) -> AvoidanceDecision:
    """Speed scale or local replan for one predicted collision.

    Parameters
    ----------
    c: the prediction (times from now).
    path_xy_m: (K, 2) the robot's remaining path, starting at the robot.
    speed_m_s: the robot's nominal speed along it (> 0).
    params: bounds and window sizing.
    grid: the planning grid, needed to build a replanning window.
    """
    R = params.robot_radius_m + c.mover_radius_m + params.clearance_m
    s_c, offset = arc_length_to(path_xy_m, c.point_m)
    win = mover_window(c, R)
    k_fast, k_slow = scale_bounds(s_c, speed_m_s, win, R)
    if c.time_s > params.lead_time_s:
        return AvoidanceDecision("none", 1.0, k_fast, k_slow, s_c, offset, win)
    k = choose_scale(k_fast, k_slow, params.speed_scale_min, params.speed_scale_max)
    if k is not None:
        action = "none" if k == 1.0 else ("speed_up" if k > 1.0 else "slow_down")
        return AvoidanceDecision(action, k, k_fast, k_slow, s_c, offset, win)
    if params.local_replan.enabled and grid is not None:
        path = np.asarray(path_xy_m, float).reshape(-1, 2)
        heading = tuple(path[1] - path[0]) if len(path) > 1 else None
        window = replan_window(c, grid, params, path, heading)
        return AvoidanceDecision("replan", 1.0, k_fast, k_slow, s_c, offset, win, window)
    return AvoidanceDecision("stop", 0.0, k_fast, k_slow, s_c, offset, win)


def splice_path(path_m: np.ndarray, window: ReplanWindow, local_m: np.ndarray) -> np.ndarray:
    """Replace the part of ``path_m`` (K, 2) inside a replanning window by ``local_m``.

    ``window.entry_index`` / ``window.exit_index`` are the waypoints just before the
    path enters and just after it leaves the window; the result runs
    ``path[:entry+1] -> entry point -> local path -> exit point -> path[exit:]`` and
    so still ends at the goal.
    """
    path = np.asarray(path_m, dtype=float).reshape(-1, 2)
    return np.vstack([path[:window.entry_index + 1], np.asarray(window.entry_m)[None],
                      np.asarray(local_m, dtype=float).reshape(-1, 2),
                      np.asarray(window.exit_m)[None], path[window.exit_index:]])
