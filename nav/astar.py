"""8-connected A* baseline: octile heuristic, no corner cutting.

Moves to the 8 neighbours cost 1 (straight) or sqrt(2) (diagonal); a diagonal
move needs both orthogonal neighbours free. The octile distance
``max(dx, dy) + (sqrt(2) - 1) min(dx, dy)`` is admissible and consistent, so the
returned cost is the optimal 8-connected path length (Hart, Nilsson & Raphael
1968). O(N log N) time, O(N) memory. Compiled in nav/_native.c; heapq fallback.
"""

from __future__ import annotations

import heapq
import math
import time

import numpy as np
from apfnav.nav.grid import GridMap
from apfnav.nav.planner import PlanResult, make_result, open_query
from apfnav.nav.potential import InflatedMap

try:
    from apfnav.nav import _native
except ImportError:  # pragma: no cover
    _native = None

SQRT2 = math.sqrt(2.0)


def octile(p: tuple[int, int], q: tuple[int, int]) -> float:
    """Octile distance between two cells (cells)."""
    dx, dy = abs(p[0] - q[0]), abs(p[1] - q[1])
    return max(dx, dy) + (SQRT2 - 1.0) * min(dx, dy)


def astar_cells(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int], *,
                use_native: bool | None = None) -> tuple[np.ndarray | None, float]:
    """Optimal 8-connected path on a blocked mask.

    Returns
    -------
    (cells, cost): (M, 2) int64 cells (col, row) start..goal and its length in cells,
    or (None, inf) when the goal is unreachable.
    """
    blk = np.ascontiguousarray(blocked, dtype=np.uint8)
    rows, cols = blk.shape
    native = _native is not None if use_native is None else use_native
    if native:
        out = np.empty(2 * rows * cols, dtype=np.int32)
        cost, n = _native.astar(blk, rows, cols, int(start[0]), int(start[1]),
                                int(goal[0]), int(goal[1]), out)
        if cost < 0:
            return None, math.inf
        return out[:2 * n].reshape(n, 2).astype(np.int64), float(cost)
    return _astar_py(blk, rows, cols, start, goal)


def _astar_py(blk, rows, cols, start, goal):
    flat = blk.ravel().tolist()
    gx, gy = goal
    gc = {start[1] * cols + start[0]: 0.0}
    parent = {start[1] * cols + start[0]: -1}
    closed = set()
    heap = [(octile(start, goal), octile(start, goal), start[1] * cols + start[0])]
    steps = ((1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0),
             (1, 1, SQRT2), (1, -1, SQRT2), (-1, 1, SQRT2), (-1, -1, SQRT2))
    target = gy * cols + gx
    while heap:
        _, _, i = heapq.heappop(heap)
        if i in closed:
            continue
        closed.add(i)
        if i == target:
            cells = []
            while i >= 0:
                cells.append((i % cols, i // cols))
                i = parent[i]
            return np.asarray(cells[::-1], dtype=np.int64), gc[target]
        x, y = i % cols, i // cols
        for dx, dy, c in steps:
            nx, ny = x + dx, y + dy
            if not (0 <= nx < cols and 0 <= ny < rows):
                continue
            j = ny * cols + nx
            if flat[j] or j in closed:
                continue
            if dx and dy and (flat[y * cols + nx] or flat[ny * cols + x]):
                continue
            ng = gc[i] + c
            if ng < gc.get(j, math.inf):
                gc[j] = ng
                parent[j] = i
                h = octile((nx, ny), goal)
                heapq.heappush(heap, (ng + h, h, j))
    return None, math.inf


class AStarPlanner:
    """8-connected A* behind the :class:`apfnav.nav.planner.Planner` interface (name "astar")."""

    name = "astar"

    def plan(self, grid: GridMap, start: tuple[int, int], goal: tuple[int, int], *,
             robot_radius_cells: float = 0.0, field: InflatedMap | None = None,
             allowed: np.ndarray | None = None) -> PlanResult:
        """Plan; ``waypoints`` are all the cells of the optimal path, ``length`` its cost."""
        t0, a, b, field, failed = open_query(self.name, grid, start, goal, robot_radius_cells,
                                             field, allowed)
        if failed is not None:
            return failed
        cells, _ = astar_cells(field.blocked_u8, a, b)
        now = time.perf_counter()
        if cells is None:
            return make_result(grid, field, None, found=False, t0=t0, now=now,
                               planner=self.name, reason="start and goal are not connected")
        return make_result(grid, field, cells, found=True, t0=t0, now=now, planner=self.name)
