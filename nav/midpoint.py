"""The bidirectional APF midpoint planner of the source paper (anytime).

Algorithm
---------
1. Map-only work, once per costmap (:func:`nav.potential.inflate`): EDT of the
   obstacles, inflation by the robot radius, the obstacle distance ``D``. O(N).
2. If the start ``a`` sees the goal ``b`` (collision-free supercover line) the
   path is the straight segment and no midpoint is needed.
3. Otherwise the threshold search (:mod:`nav.threshold`) finds the widest-path
   threshold ``t*`` of ``U = g/|x-a| + g/|x-b| - gamma/D`` and its midpoint ``m``,
   plus the cells of the cluster it grew. No connection = no path (``found=False``).
4. Recursion: every consecutive pair of points without line of sight gets its own
   potential (its own end points) and threshold search, restricted to the cells of
   its parent's cluster, and its midpoint is inserted between them. The leftmost
   unresolved pair is refined first, so the robot's first leg settles first.
   Stop when every consecutive pair sees each other.
5. Final pass: drop every waypoint whose neighbours see each other (greedy, from
   the start: keep the farthest visible successor).

Anytime: :meth:`MidpointPlanner.iter_plan` yields a partial :class:`PlanResult`
(``complete=False``) after each midpoint -- the first yield already gives the
direction ``a -> m1`` -- and the final result last.

Complexity: the first search costs O(V1) for the V1 cells of the two clusters
above ``t*`` (at most N); each child search is restricted to its parent's cluster
and only floods the cells above its own (higher) threshold, so the searches of
one recursion level cost about as much as the level above or less, and there are
O(log K) levels for K waypoints in typical maps. Line-of-sight tests cost
O(segment length). Memory O(N) (distance field, a few int32 scratch arrays).
A guard (depth > ``max_depth``) connects a pair by A* inside its parent cluster
instead, so the planner always terminates with a valid path when one exists.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np

from nav.grid import GridMap
from nav.lines import line_free
from nav.planner import PlanResult, check_cell, endpoint_problem, make_result
from nav.potential import D_MIN_CELLS, InflatedMap, distance_transform, inflate
from nav.threshold import SearchWorkspace, midpoint_search


class MidpointPlanner:
    """Bidirectional APF midpoint planner.

    Parameters
    ----------
    g : attractive weight of the two end points (cells), > 0; None (default) scales it
        with each pair's separation, ``g = g_scale * |a - b|``, which makes the trade-off
        between detour and clearance the same at every scale and recursion level.
    gamma : obstacle weight (cells), >= 0.
    g_scale : the factor of the scaled ``g`` (used when ``g`` is None).
    d_min : clamp of the obstacle distance in ``gamma / D`` (cells), > 0.
    max_depth : recursion depth after which a pair is joined by A* in its cluster.
    smooth : run the final waypoint-dropping pass.
    coarse_factor : block size of the coarse-to-fine stage (1 = off); None = the
        smallest power of two that brings the larger side under
        ``2 * coarse_target_cells``.
    """

    name = "midpoint"

    def __init__(self, g: float | None = None, gamma: float = 1.0, *, g_scale: float = 1.0,
                 d_min: float = D_MIN_CELLS, max_depth: int = 48, smooth: bool = True,
                 coarse_factor: int | None = None, coarse_target_cells: int = 128) -> None:
        if g is not None and not g > 0:
            raise ValueError(f"g must be > 0 or None, got {g!r}")
        if not g_scale > 0:
            raise ValueError(f"g_scale must be > 0, got {g_scale!r}")
        if not gamma >= 0:
            raise ValueError(f"gamma must be >= 0, got {gamma!r}")
        if not d_min > 0:
            raise ValueError(f"d_min must be > 0, got {d_min!r}")
        if max_depth < 1:
            raise ValueError(f"max_depth must be >= 1, got {max_depth!r}")
        self.g = None if g is None else float(g)
        self.g_scale = float(g_scale)
        self.gamma, self.d_min = float(gamma), float(d_min)
        self.max_depth = int(max_depth)
        self.smooth = bool(smooth)
        if coarse_factor is not None and coarse_factor < 1:
            raise ValueError(f"coarse_factor must be >= 1 or None, got {coarse_factor!r}")
        self.coarse_factor = coarse_factor
        self.coarse_target_cells = int(coarse_target_cells)
        self._ws: dict[tuple[int, int], SearchWorkspace] = {}

    def plan(self, grid: GridMap, start: tuple[int, int], goal: tuple[int, int], *,
             robot_radius_cells: float = 0.0, field: InflatedMap | None = None,
             allowed: np.ndarray | None = None) -> PlanResult:
        """Plan from ``start`` to ``goal`` (cells, (col, row)).

        Parameters
        ----------
        grid : the occupancy map (its resolution/origin give ``waypoints_m``).
        robot_radius_cells : inflation radius (cells); ignored when ``field`` is given.
        field : precomputed :func:`nav.potential.inflate` of ``grid`` (reuse it across
            queries on the same costmap).
        allowed : optional (rows, cols) bool mask of the cells the plan may use
            (e.g. a local window for replanning).

        Returns
        -------
        PlanResult (``found=False`` with a ``reason`` when there is no path).

        Raises
        ------
        ValueError : start/goal outside the map or not integer cells.
        """
        *_, result = self.iter_plan(grid, start, goal, robot_radius_cells=robot_radius_cells,
                                    field=field, allowed=allowed)
        return result

    def iter_plan(self, grid: GridMap, start: tuple[int, int], goal: tuple[int, int], *,
                  robot_radius_cells: float = 0.0, field: InflatedMap | None = None,
                  allowed: np.ndarray | None = None) -> Iterator[PlanResult]:
        """Anytime planning: yield partial refinements, then the final result.

        Each partial result has ``complete=False`` and ``waypoints`` = the current
        point list (start, midpoints so far in path order, goal); consecutive points
        are not yet guaranteed to see each other. The last item is the final result.
        """
        t0 = time.perf_counter()
        shape = grid.shape if field is None else field.shape
        a = check_cell(shape, start, "start")
        b = check_cell(shape, goal, "goal")
        if field is None:
            field = inflate(grid, robot_radius_cells)
        elif field.shape != grid.shape:
            raise ValueError(f"field has shape {field.shape}, grid has {grid.shape}")
        field = field.restrict(allowed)
        name = self.name

        problem = endpoint_problem(field, a, b)
        if problem:
            yield make_result(grid, field, None, found=False, t0=t0, now=time.perf_counter(),
                              planner=name, reason=problem)
            return
        if a == b:
            yield make_result(grid, field, [a], found=True, t0=t0, now=time.perf_counter(),
                              planner=name)
            return
        blocked = field.blocked_u8
        if line_free(blocked, a, b):
            yield make_result(grid, field, [a, b], found=True, t0=t0, now=time.perf_counter(),
                              planner=name)
            return

        stats = {"n": 0, "mid": []}
        points: list[tuple[int, int]] | None = None
        factor = self._coarse_factor(field.shape)
        while factor > 1 and points is None:
            # coarse-to-fine: plan on the conservative coarse grid first, then refine
            # the fine pairs that lack line of sight; a coarse grid that closes a
            # narrow passage fails, and the next finer one is tried
            points = yield from self._coarse_points(grid, field, a, b, factor, stats, t0)
            factor //= 2
        if points is None:
            points = [a, b]
        status = yield from self._refine(grid, field, points, stats, t0)
        if status:
            yield make_result(grid, field, None, found=False, t0=t0, now=time.perf_counter(),
                              planner=name, midpoints=stats["mid"], n_searches=stats["n"],
                              reason=status)
            return
        if self.smooth:
            points = drop_redundant(blocked, points)
        yield make_result(grid, field, points, found=True, t0=t0, now=time.perf_counter(),
                          planner=name, midpoints=stats["mid"], n_searches=stats["n"])

    # -- internals -----------------------------------------------------------------
    def _coarse_factor(self, shape: tuple[int, int]) -> int:
        if self.coarse_factor is not None:
            return int(self.coarse_factor)
        s = 1
        while max(shape) / (2 * s) >= self.coarse_target_cells:
            s *= 2
        return s

    def _workspace(self, shape: tuple[int, int]) -> SearchWorkspace:
        ws = self._ws.get(shape)
        if ws is None:
            if len(self._ws) > 4:
                self._ws.clear()
            ws = self._ws[shape] = SearchWorkspace(shape)
        return ws

    def _search(self, field: InflatedMap, p, q, region):
        g = self.g if self.g is not None else self.g_scale * float(np.hypot(p[0] - q[0],
                                                                           p[1] - q[1]))
        return midpoint_search(field, p, q, g=g, gamma=self.gamma, d_min=self.d_min,
                               region=region, workspace=self._workspace(field.shape))

    def _refine(self, grid, field: InflatedMap, points: list, stats: dict, t0: float,
                *, scale: int = 1, ends=None):
        """Insert midpoints until every consecutive pair sees each other (in place).

        Yields partial results; returns "" on success or the reason there is no path.
        ``scale`` > 1: ``field`` is a coarse grid and reported midpoints are scaled.
        """
        blocked = field.blocked_u8
        # per segment k (points[k] -> points[k+1]): (region or None = all free cells,
        # depth), or "ok" once the pair sees each other
        segs: list = [(None, 0)] * (len(points) - 1)
        k = 0
        while k < len(segs):
            seg = segs[k]
            if seg == "ok":
                k += 1
                continue
            p, q = points[k], points[k + 1]
            if line_free(blocked, p, q):
                segs[k] = "ok"
                k += 1
                continue
            region, depth = seg
            res = self._search(field, p, q, region)
            stats["n"] += 1
            if not res.found and region is None:
                return "start and goal are not connected"
            if (not res.found or res.midpoint is None or res.midpoint in (p, q)
                    or depth >= self.max_depth):
                # Guard (not expected): join the pair by A* inside its region.
                chain = _astar_chain(field, p, q, region)
                points[k + 1:k + 1] = chain
                segs[k:k + 1] = ["ok"] * (len(chain) + 1)
                continue
            m = res.midpoint
            stats["mid"].append(_fine_cell(m, scale))
            points.insert(k + 1, m)
            segs[k:k + 1] = [(res.visited, depth + 1), (res.visited, depth + 1)]
            shown = points if ends is None else \
                [ends[0], *(_fine_cell(c, scale) for c in points[1:-1]), ends[1]]
            yield make_result(grid, None, shown, found=True, t0=t0, now=time.perf_counter(),
                              planner=self.name, midpoints=stats["mid"],
                              n_searches=stats["n"], complete=False)
        return ""

    def _coarse_points(self, grid, field: InflatedMap, a, b, s: int, stats: dict, t0: float):
        """Waypoints from the coarse grid mapped to fine cells, or None (coarse failed)."""
        cf = coarse_field(field, s)
        ca, cb = (a[0] // s, a[1] // s), (b[0] // s, b[1] // s)
        if ca == cb:
            return None
        blk = cf.blocked.copy()
        blk[ca[1], ca[0]] = blk[cb[1], cb[0]] = False  # end blocks may hold obstacles
        cfe = InflatedMap(blk, blk, cf.distance, cf.clearance, 0.0)
        cpts = [ca, cb]
        status = yield from self._refine(grid, cfe, cpts, stats, t0, scale=s, ends=(a, b))
        if status:
            stats["mid"].clear()
            return None
        cpts = drop_redundant(cfe.blocked_u8, cpts)
        return [a] + [_fine_cell(c, s) for c in cpts[1:-1]] + [b]


def coarse_field(field: InflatedMap, s: int) -> InflatedMap:
    """Conservative coarse grid: a block of s x s cells is blocked if any cell is.

    Free coarse blocks are entirely free and 4-adjacent free blocks share a free edge,
    so a coarse path is a fine path. Cached on ``field``. O(N).
    """
    cache = field.__dict__.setdefault("_coarse", {})
    if s in cache:
        return cache[s]
    rows, cols = field.shape
    R, C = -(-rows // s), -(-cols // s)
    pad = np.ones((R * s, C * s), dtype=bool)
    pad[:rows, :cols] = field.blocked
    blk = pad.reshape(R, s, C, s).any(axis=(1, 3))
    dist = distance_transform(blk)
    cf = InflatedMap(blk, blk, dist, dist, 0.0)
    cache[s] = cf
    return cf


def _fine_cell(c: tuple[int, int], s: int) -> tuple[int, int]:
    return (c[0] * s + s // 2, c[1] * s + s // 2) if s > 1 else c


def drop_redundant(blocked: np.ndarray, points: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Drop waypoints whose neighbours see each other (greedy from the start).

    From the current anchor, skip ahead to the farthest later point it still sees
    along consecutive candidates; O(K) line tests for K points.
    """
    if len(points) <= 2:
        return list(points)
    out = [points[0]]
    i = 0
    while i < len(points) - 1:
        j = i + 1
        while j + 1 < len(points) and line_free(blocked, points[i], points[j + 1]):
            j += 1
        out.append(points[j])
        i = j
    return out


def _astar_chain(field: InflatedMap, p, q, region) -> list[tuple[int, int]]:
    """Interior cells of an A* path from p to q inside ``region`` (guard only)."""
    from nav.astar import astar_cells

    blocked = field.blocked
    if region is not None:
        mask = np.ones(blocked.size, dtype=bool)
        mask[region] = False
        blocked = blocked | mask.reshape(blocked.shape)
    cells, _ = astar_cells(blocked, p, q)
    if cells is None:
        cells, _ = astar_cells(field.blocked, p, q)
    return [tuple(int(v) for v in c) for c in cells[1:-1]]
