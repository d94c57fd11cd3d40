"""The planner interface and its result, shared by the midpoint planner and the
baselines (A*, classic APF).

Coordinates are cells ``(col, row)`` with ``(0, 0)`` the top-left cell, as in
:mod:`apfnav.nav.grid`; lengths and clearances are in cells (multiply by
``GridMap.resolution_m`` for metres, or use the ``*_m`` properties).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from apfnav.nav.grid import GridMap
from apfnav.nav.lines import line_min
from apfnav.nav.maps import MapError
from apfnav.nav.potential import InflatedMap, inflate


@dataclass
class PlanResult:
    """Outcome of one planning query. No path is a result (``found=False``), not an error.

    Attributes
    ----------
    found : a collision-free path from start to goal was found.
    waypoints : (K, 2) float cells (col, row), start..goal; (0, 2) if not found.
    waypoints_m : (K, 2) world (x, y) in m (via the GridMap's resolution and origin).
    length : polyline length (cells); ``inf`` if not found.
    min_clearance : minimum over the path's supercover cells of the distance to the
        nearest obstacle of the non-inflated map (cells, centre to centre); ``inf``
        when the map has no obstacle, ``nan`` if not found.
    time_s : wall-clock planning time (s), after the map was loaded.
    midpoints : midpoint cells in the order they were found (midpoint planner).
    n_threshold_searches : number of threshold searches run that flood the map (the
        midpoint planner's recursion along a route, O(route) per level, is not
        counted; the session's "work" budget charges each counted search).
    planner : planner name.
    complete : False for the partial refinements handed out by ``iter_plan``.
    reason : why no path was found ("" when found).
    resolution_m : cell size (m) of the map, for the ``*_m`` properties.
    """

    found: bool
    waypoints: np.ndarray
    waypoints_m: np.ndarray | None
    length: float
    min_clearance: float
    time_s: float
    midpoints: list[tuple[int, int]] = field(default_factory=list)
    n_threshold_searches: int = 0
    planner: str = ""
    complete: bool = True
    reason: str = ""
    resolution_m: float = 1.0

    @property
    def n_midpoints(self) -> int:
        return len(self.midpoints)

    @property
    def length_m(self) -> float:
        return self.length * self.resolution_m

    @property
    def min_clearance_m(self) -> float:
        return self.min_clearance * self.resolution_m

    def to_json(self) -> dict:
        """The CLI's ``--json`` keys (waypoints as ``[x, y]`` cell pairs)."""
        def num(v: float) -> float | None:
            return float(v) if np.isfinite(v) else None

        return {
            "found": bool(self.found),
            "waypoints": [[float(x), float(y)] for x, y in self.waypoints],
            "length": num(self.length) if self.found else None,
            "min_clearance": num(self.min_clearance) if self.found else None,
            "time_ms": self.time_s * 1e3,
            "planner": self.planner,
        }


PLAN_BYTES_PER_CELL: dict[str, int] = {"midpoint": 64, "astar": 16, "apf": 96}
"""Peak memory of one plan per map cell (bytes), measured with ``tracemalloc`` on
1000^2 and 2000^2 maps with two walls (midpoint 60 / 57 since its search records
keep flood-tree parents and it holds a route buffer, before 46-50; A* 13, classic
APF 81) and rounded up."""
DEFAULT_PLAN_MEMORY_BYTES = 2 << 30
"""Default memory budget of one plan (2 GiB): the midpoint planner takes maps up to
about 3.3e7 cells (e.g. 5800 x 5800)."""


class PlanTooLarge(MapError):
    """A planning query whose estimated memory exceeds the budget (figure in the message)."""


def check_plan_size(shape: tuple[int, int], planner: str, *,
                    memory_budget_bytes: int = DEFAULT_PLAN_MEMORY_BYTES) -> int:
    """Refuse a plan up front when its estimated peak memory exceeds the budget.

    Estimate: ``rows * cols * PLAN_BYTES_PER_CELL[planner]`` bytes (memory is O(N)
    in the number of cells N for every planner here).

    Returns
    -------
    The estimate (bytes).

    Raises
    ------
    PlanTooLarge
        The estimate exceeds ``memory_budget_bytes``; the message gives both figures.
    """
    cells = int(shape[0]) * int(shape[1])
    need = cells * PLAN_BYTES_PER_CELL.get(planner, max(PLAN_BYTES_PER_CELL.values()))
    if need > memory_budget_bytes:
        raise PlanTooLarge(
            f"planning with {planner} on {shape[1]} x {shape[0]} = {cells:.3g} cells needs "
            f"about {need / 1e9:.1f} GB, more than the budget of "
            f"{memory_budget_bytes / 1e9:.1f} GB (raise it with --max-memory-mb)")
    return need


@runtime_checkable
class Planner(Protocol):
    """A grid planner (midpoint, A*, classic APF).

    ``plan(grid, start, goal, robot_radius_cells=r, field=f, allowed=m)``: cells are
    ``(col, row)``; ``field`` is a precomputed :func:`apfnav.nav.potential.inflate` of
    ``grid`` (reused across queries on one costmap; ``robot_radius_cells`` is then
    ignored); ``allowed`` an optional (rows, cols) bool mask of the cells the plan may
    use (a local window). No path is a result (``found=False``), not an error.
    """

    name: str

    def plan(self, grid: GridMap, start: tuple[int, int], goal: tuple[int, int], *,
             robot_radius_cells: float = 0.0, field: InflatedMap | None = None,
             allowed: np.ndarray | None = None) -> PlanResult: ...


@runtime_checkable
class AnytimePlanner(Planner, Protocol):
    """A planner that also hands out partial plans while it refines (the midpoint
    planner: the first midpoint already gives a direction).

    ``iter_plan`` takes ``plan``'s arguments and yields results with
    ``complete=False`` (waypoints = the current point list, consecutive points not yet
    guaranteed to see each other), the last one being the final result.
    """

    def iter_plan(self, grid: GridMap, start: tuple[int, int], goal: tuple[int, int], *,
                  robot_radius_cells: float = 0.0, field: InflatedMap | None = None,
                  allowed: np.ndarray | None = None) -> Iterator[PlanResult]: ...


def check_cell(grid_shape: tuple[int, int], cell, what: str) -> tuple[int, int]:
    """Validate a (col, row) cell against a (rows, cols) shape; raise ValueError naming it."""
    try:
        c, r = int(cell[0]), int(cell[1])
    except (TypeError, ValueError, IndexError) as exc:
        raise ValueError(f"{what} must be a (col, row) pair of integers, got {cell!r}") from exc
    if (c, r) != (cell[0], cell[1]):
        raise ValueError(f"{what} must be integer cells, got {cell!r}")
    rows, cols = grid_shape
    if not (0 <= c < cols and 0 <= r < rows):
        raise ValueError(f"{what} {(c, r)} is outside the {cols}x{rows} map (x=col, y=row)")
    return c, r


def endpoint_problem(field: InflatedMap, start: tuple[int, int], goal: tuple[int, int]) -> str:
    """'' if both end points are usable, else the reason no path can exist."""
    for what, (c, r) in (("start", start), ("goal", goal)):
        if field.occupied[r, c]:
            return f"{what} {(c, r)} is inside an obstacle"
        if field.blocked[r, c]:
            return f"{what} {(c, r)} is within the robot radius of an obstacle or not allowed"
    return ""


def open_query(planner: str, grid: GridMap, start, goal, robot_radius_cells: float,
               field: InflatedMap | None, allowed: np.ndarray | None
               ) -> tuple[float, tuple[int, int], tuple[int, int], InflatedMap, PlanResult | None]:
    """The common first steps of a baseline's ``plan``.

    Returns ``(t0, start, goal, field, failed)``: the start time
    (``time.perf_counter()``, s), the checked end cells ``(col, row)``, the (given or
    computed) inflated field restricted to ``allowed``, and, when
    :func:`endpoint_problem` finds a reason the query cannot be searched, the failed
    :class:`PlanResult` to return (else ``None``).
    """
    t0 = time.perf_counter()
    a = check_cell(grid.shape, start, "start")
    b = check_cell(grid.shape, goal, "goal")
    field = field if field is not None else inflate(grid, robot_radius_cells)
    field = field.restrict(allowed)
    problem = endpoint_problem(field, a, b)
    failed = None
    if problem:
        failed = make_result(grid, field, None, found=False, t0=t0, now=time.perf_counter(),
                             planner=planner, reason=problem)
    return t0, a, b, field, failed


def polyline_length(points: np.ndarray) -> float:
    """Sum of Euclidean segment lengths of a (K, 2) polyline (cells)."""
    pts = np.asarray(points, dtype=float)
    if len(pts) < 2:
        return 0.0
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def path_clearance(field: InflatedMap, points: np.ndarray) -> float:
    """Min raw-obstacle distance over the supercover cells of a polyline (cells)."""
    pts = np.asarray(points, dtype=np.int64)
    free = np.zeros(field.shape, dtype=np.uint8)
    best = float(field.distance[pts[0, 1], pts[0, 0]])
    for p, q in zip(pts[:-1], pts[1:], strict=True):
        best = min(best, line_min(free, tuple(p), tuple(q), field.distance))
    return best


def make_result(grid: GridMap | None, field: InflatedMap | None, points, *, found: bool,
                t0: float,
                now: float, planner: str, midpoints=None, n_searches: int = 0,
                complete: bool = True, reason: str = "") -> PlanResult:
    """Assemble a PlanResult (length, clearance, world coordinates) from cell waypoints.

    Partial results (``complete=False``) or ``field=None`` skip the clearance (nan)."""
    if not found or points is None or len(points) == 0:
        return PlanResult(False, np.zeros((0, 2)), None if grid is None else np.zeros((0, 2)),
                          float("inf"), float("nan"), now - t0, list(midpoints or []),
                          n_searches, planner, complete, reason,
                          1.0 if grid is None else grid.resolution_m)
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    wm = None if grid is None else grid.cell_to_world(pts)
    clear = path_clearance(field, pts) if complete and field is not None else float("nan")
    return PlanResult(True, pts, wm, polyline_length(pts), clear, now - t0,
                      list(midpoints or []), n_searches, planner, complete, "",
                      1.0 if grid is None else grid.resolution_m)
