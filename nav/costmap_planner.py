"""Global planning on a live costmap: the planner, the inflated field and the
robot's own position near walls, in world metres.

A :class:`CostmapPlanner` owns the one piece of state a session's planning
needs besides the plan itself: the inflated field of the costmap (cached per
costmap version and inflation radius). It answers three questions:

* :meth:`plan` -- a path from the robot to the goal (world metres), planned from
  the nearest free cell when the robot (or the goal) stands within the inflation
  margin of a wall, within a wall-clock budget when the planner is anytime
  (:func:`plan_within_budget`);
* :meth:`path_blocked` -- does the rest of the current path cross a blocked cell?
* :meth:`local_plan` -- midpoints on the sub-map window around a predicted
  collision (the source paper's local replanning), spliced into the path.

Detour bound (``max_detour``, without a prior map): the midpoint planner follows the
widest path (the bottleneck of the potential, not the length). With the map unknown
(unknown = free) never-observed space has the largest clearance of all, so the widest
path runs through the unexplored rooms: in the home it took the robot past an open
0.9 m door and 5 m down the hallway to a wider opening, and each new view of the
walls moved the route again. So without a prior the plan may use only the cells of
the ellipse ``|x - s| + |x - g| <= max_detour * L + 2`` cells, ``s`` and ``g`` the
start and goal cells and ``L`` the shortest (8-connected A*, octile) path length: the
widest path among the near-shortest ones. Every cell of the shortest path lies in
the ellipse (its Euclidean sums are at most its path lengths), so the bound never
turns a plan into "no path".

Pure NumPy on :class:`apfnav.nav.costmap.Costmap`; cells follow :mod:`apfnav.nav.grid`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from apfnav.nav.avoidance import ReplanWindow, splice_path
from apfnav.nav.costmap import Costmap
from apfnav.nav.grid import GOAL_IN_INFLATION, GOAL_OK, GridMap, nearest_free_cell, resolve_goal
from apfnav.nav.lines import line_free
from apfnav.nav.planner import AnytimePlanner, Planner, PlanResult
from apfnav.nav.potential import InflatedMap, inflate

SEARCH_MS = 0.5
"""Planner work credited per threshold search (ms) by the ``work`` budget clock: about
the median cost of one search on a session-sized costmap (a few 10^4 cells) here."""


def plan_within_budget(planner: Planner, grid: GridMap, start: tuple[int, int],
                       goal: tuple[int, int], field: InflatedMap, budget_s: float,
                       clock: str = "work") -> PlanResult:
    """Plan within a budget of ``budget_s``.

    With an anytime planner (:class:`apfnav.nav.planner.AnytimePlanner`), once the
    budget is spent the latest partial refinement is returned (``complete=False``,
    ``found=True``) if its first leg is collision-free -- a direction to start moving
    in; the caller finishes the plan later. Otherwise the planner runs to completion.

    ``clock``: ``"work"`` counts the planner's threshold searches at ``SEARCH_MS``
    each, so the same query gives the same result however loaded the machine is
    (same seed, same run); ``"wall"`` uses the wall clock (real hardware).
    """
    if not isinstance(planner, AnytimePlanner):
        return planner.plan(grid, start, goal, field=field)
    if clock not in ("work", "wall"):
        raise ValueError(f"clock must be 'work' or 'wall', got {clock!r}")
    t0 = time.perf_counter()
    result = None
    for result in planner.iter_plan(grid, start, goal, field=field):
        if result.complete:
            return result
        spent_s = (result.n_threshold_searches * SEARCH_MS * 1e-3 if clock == "work"
                   else time.perf_counter() - t0)
        wp = np.asarray(result.waypoints)
        if (spent_s > budget_s and len(wp) >= 2
                and line_free(field.blocked, tuple(map(int, wp[0])), tuple(map(int, wp[1])))):
            result.found = True
            return result
    return result


DETOUR_SLACK_CELLS = 2.0
"""Added to the detour ellipse's major axis (cells): grid rounding at the endpoints."""


@dataclass(frozen=True)
class _Bound:
    found: bool
    field: InflatedMap
    failure: PlanResult | None


@dataclass(frozen=True)
class CostmapPlannerParams:
    """Parameters of :class:`CostmapPlanner`.

    inflation_m : obstacle inflation radius (m) the robot centre keeps from obstacles.
    plan_budget_ms : budget of one global plan (ms); see :func:`plan_within_budget`.
    plan_budget_clock : ``"work"`` (deterministic) or ``"wall"``; see :func:`plan_within_budget`.
    nearest_free_cells : how far (cells) to look for a free cell when the robot or the
        goal stands in an inflated cell.
    local_nearest_free_cells : the same for the entry and exit points of a local window.
    goal_fallback : a goal inside an obstacle: ``"none"`` (no path, reason "goal in
        obstacle") or ``"nearest_free"`` (plan to the nearest free cell the robot can
        reach; :func:`apfnav.nav.grid.resolve_goal`).
    """

    inflation_m: float
    plan_budget_ms: float = 25.0
    plan_budget_clock: str = "work"
    nearest_free_cells: int = 12
    local_nearest_free_cells: int = 6
    goal_fallback: str = "none"
    max_detour: float = 1.5
    """Without a prior map (no ``known`` cell), the plan stays in the ellipse of
    ``max_detour`` times the shortest path length (module doc); 0 = off. Not applied to
    the ``astar`` planner (shortest already)."""


class CostmapPlanner:
    """A :class:`Planner` on a :class:`Costmap`, in world metres (see the module doc)."""

    def __init__(self, planner: Planner, costmap: Costmap, params: CostmapPlannerParams
                 ) -> None:
        self.planner = planner
        self.costmap = costmap
        self.params = params
        self._cache: tuple[int, float, InflatedMap] | None = None
        self.last_goal_reason = GOAL_OK
        """How the last plan's goal was resolved (:func:`apfnav.nav.grid.resolve_goal`)."""

    @property
    def name(self) -> str:
        return self.planner.name

    def field(self, extra_blocked: np.ndarray | None = None) -> InflatedMap:
        """The inflated costmap, cached per costmap version while nothing extra is
        blocked; ``extra_blocked`` (rows, cols) bool adds cells (e.g. a mover's corridor)."""
        radius_cells = self.params.inflation_m / self.costmap.resolution_m
        plain = extra_blocked is None or not extra_blocked.any()
        if (plain and self._cache is not None and self._cache[0] == self.costmap.version
                and self._cache[1] == radius_cells):
            return self._cache[2]
        occ = self.costmap.occupied if plain else (self.costmap.occupied | extra_blocked)
        f = inflate(occ, radius_cells)
        if plain:
            self._cache = (self.costmap.version, radius_cells, f)
        return f

    def _cell(self, xy: np.ndarray) -> tuple[int, int]:
        return tuple(self.costmap.world_to_cell(np.asarray(xy, dtype=float)))

    def plan(self, xy: np.ndarray, goal_xy: np.ndarray,
             extra_blocked: np.ndarray | None = None) -> PlanResult:
        """Global plan from the robot at ``xy`` (m) to ``goal_xy`` (m).

        When the robot (or the goal) stands in an inflated cell -- within the
        inflation margin of a wall -- the plan starts (ends) at the nearest free cell;
        the waypoints (m) then begin at the robot's own position and end at the goal.
        ``extra_blocked`` (rows, cols) bool: cells blocked for this plan only (see
        :meth:`field`).
        """
        f = self.field(extra_blocked)
        grid = self.costmap.as_grid()
        n = self.params.nearest_free_cells
        start = nearest_free_cell(f.blocked, self._cell(xy), n)
        if start is None:
            return PlanResult(False, np.zeros((0, 2)), None, math.inf, 0.0, 0.0,
                              planner=self.planner.name, reason="start enclosed")
        fallback = self.params.goal_fallback
        goal, why = resolve_goal(f.blocked, f.occupied, self._cell(goal_xy),
                                 start if fallback != "none" else None, fallback, n)
        self.last_goal_reason = why
        if goal is None:
            return PlanResult(False, np.zeros((0, 2)), None, math.inf, 0.0, 0.0,
                              planner=self.planner.name, reason=why)
        bounded = self._detour_bound(f, start, goal)
        if bounded is not None and not bounded.found:
            return bounded.failure
        if bounded is not None:
            f = bounded.field
        res = plan_within_budget(self.planner, grid, start, goal, f,
                                 self.params.plan_budget_ms * 1e-3,
                                 self.params.plan_budget_clock)
        if res.found:
            wp = np.asarray(res.waypoints_m, dtype=float)
            wp[0] = xy
            if why in (GOAL_OK, GOAL_IN_INFLATION):
                wp[-1] = goal_xy   # the last leg ends at the goal itself
            res.waypoints_m = wp
        return res

    def _detour_bound(self, f: InflatedMap, start: tuple[int, int], goal: tuple[int, int]
                      ) -> _Bound | None:
        """The detour ellipse (module doc) as ``f`` restricted to it, a failed bound when
        start and goal are not connected at all, or ``None`` when the bound is off (a
        prior map, ``max_detour`` 0, the A* planner)."""
        k = self.params.max_detour
        if k <= 0 or self.planner.name == "astar" or self.costmap.known.any():
            return None
        from apfnav.nav.astar import astar_cells
        cells, length = astar_cells(f.blocked_u8, start, goal)
        if cells is None:
            return _Bound(False, f, PlanResult(
                False, np.zeros((0, 2)), None, math.inf, 0.0, 0.0,
                planner=self.planner.name, reason="start and goal are not connected"))
        rows, cols = f.shape
        y, x = np.ogrid[:rows, :cols]
        reach = (np.hypot(x - start[0], y - start[1]) + np.hypot(x - goal[0], y - goal[1]))
        return _Bound(True, f.restrict(reach <= k * length + DETOUR_SLACK_CELLS), None)

    def path_blocked(self, waypoints_m: np.ndarray, index: int, xy: np.ndarray) -> bool:
        """Does the rest of the path, from the robot on, cross a blocked cell of the
        current inflated costmap? The robot's own cell counts from the nearest free
        cell (it may stand within the inflation margin beside a wall)."""
        f = self.field()
        here = nearest_free_cell(f.blocked, self._cell(xy), self.params.nearest_free_cells)
        if here is None:
            return True
        cells = self.costmap.world_to_cell(np.asarray(waypoints_m[max(index, 1):]))
        rows, cols = self.costmap.shape
        cells[:, 0] = np.clip(cells[:, 0], 0, cols - 1)
        cells[:, 1] = np.clip(cells[:, 1], 0, rows - 1)
        chain = [here, *map(tuple, cells)]
        return any(not line_free(f.blocked, a, b) for a, b in zip(chain[:-1], chain[1:],
                                                                   strict=False))

    def local_plan(self, window: ReplanWindow | None, path_ahead: np.ndarray
                   ) -> np.ndarray | None:
        """Midpoints on the sub-map ``window`` between the path's entry and exit points,
        with the mover's corridor blocked; the spliced path (robot first, m) or ``None``."""
        if window is None or window.entry_m is None or window.exit_m is None:
            return None
        shape = self.costmap.shape
        corridor = np.zeros(shape, dtype=bool)
        cells = np.asarray(window.blocked_cells, dtype=int).reshape(-1, 2)
        if len(cells):
            corridor[cells[:, 1], cells[:, 0]] = True
        f = self.field(corridor)
        allowed = window.mask(shape)
        n = self.params.local_nearest_free_cells
        a = nearest_free_cell(f.blocked, self._cell(window.entry_m), n)
        b = nearest_free_cell(f.blocked, self._cell(window.exit_m), n)
        if a is None or b is None or not (allowed[a[1], a[0]] and allowed[b[1], b[0]]):
            return None
        res = self.planner.plan(self.costmap.as_grid(), a, b, field=f, allowed=allowed)
        if not res.found:
            return None
        return splice_path(path_ahead, window, res.waypoints_m)
