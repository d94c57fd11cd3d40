"""The bidirectional APF midpoint planner of the source paper (anytime).

Algorithm
---------
1. Map-only work, once per costmap (:func:`apfnav.nav.potential.inflate`): at robot
   radius > 0 the exact EDT, the inflation and the obstacle distance ``D``, O(N);
   at radius 0 only a copy -- ``D`` (capped chamfer distance) is computed by tiles
   as the searches read them, and the reported clearance is exact without an EDT
   (:func:`apfnav.nav.potential.path_min_distance`).
2. If the start ``a`` sees the goal ``b`` (collision-free supercover line) the
   path is the straight segment and no midpoint is needed.
3. Otherwise the threshold search (:mod:`apfnav.nav.threshold`) finds the widest-path
   threshold ``t*`` of ``U = g/|x-a| + g/|x-b| - gamma/D`` and its midpoint ``m``,
   plus the cells of the cluster it grew. No connection = no path (``found=False``).
4. Recursion: every consecutive pair of points without line of sight gets its own
   potential (its own end points) and threshold search, restricted to a region of
   its parent's cluster, and its midpoint is inserted between them. The leftmost
   unresolved pair is refined first, so the robot's first leg settles first.
   Stop when every consecutive pair sees each other. The region (``refine``):
   ``"tree"`` (default) -- the root search returns a *route* a..b inside its
   cluster (``route="shortest"``: the shortest 8-connected path among the cells
   above ``t* - relax |t*|``; ``"tree"``: the widest path read off its flood
   trees), and every child's threshold search is restricted to that route: on a
   1-D region the widest path is the route itself, so the child's ``t*`` is the
   minimum of its own potential over the route between the pair and its midpoint
   the argmin (O(route) per level, compiled). The corridors of a maze are then
   flooded once per pair, not once per recursion level. ``"cluster"`` -- every
   child floods its parent's whole cluster (the previous recursion).
5. Final pass: drop every waypoint whose neighbours see each other (greedy, from
   the start: keep the farthest visible successor), then once more over the path
   resampled every ``smooth_spacing_cells`` (string pulling).

Coarse-to-fine (maps with a side >= 2 x ``coarse_target_cells``): steps 2-5 first
run on a conservative coarse grid (a block of s x s cells is blocked if any of
them is; a coarse path is then a fine path), its waypoints become block-centre
cells, and only the fine pairs without line of sight are refined. A conservative
grid can close passages narrower than a block and detour; so the result is kept
only if its length is within ``1 + coarse_tolerance`` of a lower bound, ``s`` x the
A* cost on the optimistic coarse grid (blocked only if all cells are: a
relaxation of the fine map, plus two blocks of slack); otherwise the next finer
grid is tried, down to the plain fine planner. Whether a path exists is decided
by fine searches only, so the planner finds a path exactly when A* does.

Anytime: :meth:`MidpointPlanner.iter_plan` yields a partial :class:`PlanResult`
(``complete=False``) after each midpoint -- the first yield already gives the
direction ``a -> m1`` -- and the final result last.

Complexity: the first search of a pair costs O(V1) for the V1 cells of the two
clusters above ``t*`` (at most N), its route one A* restricted to the cluster (with
``relax``: to the level set down to ``t* - relax |t*|``, evaluated only on the cells
the A* reaches), and every
recursion level along the route O(route length) (``refine="tree"``); with
``refine="cluster"`` each child search floods its parent's cluster above its own
(higher) threshold, so a level costs about as much as the level above, for
O(log K) levels and K waypoints in typical maps -- and far more in mazes, where
the clusters are the corridors themselves. The coarse stage shrinks N by s^2 where
it is accepted. Line-of-sight tests cost O(segment length). Memory O(N): distance
fields (float32), 20-byte search records per cell (the route reuses those of the
cells it crosses), 2 MB of bucket heads. A guard (``refine="cluster"``: degenerate
midpoint or depth > ``max_depth``) joins a pair by A* instead, so the planner always
terminates with a valid path when one exists.
"""

from __future__ import annotations

import bisect
import time
from collections.abc import Iterator

import numpy as np
from apfnav.nav import threshold as _threshold
from apfnav.nav.grid import GridMap
from apfnav.nav.lines import line_free
from apfnav.nav.planner import (
    PlanResult,
    check_cell,
    endpoint_problem,
    make_result,
    polyline_length,
)
from apfnav.nav.potential import (
    D_MIN_CELLS,
    InflatedMap,
    _as_u8,
    _path_min_distance_native,
    chamfer_distance,
    inflate,
    path_min_distance,
)
from apfnav.nav.threshold import SearchWorkspace, midpoint_search

try:
    from apfnav.nav import _native
except ImportError:  # pragma: no cover
    _native = None


LENGTH_BOUND = 1.10
"""Stated bound of the fine planner's path length over the 8-connected (octile)
optimum, with the defaults; tests/test_nav_planner_classes.py asserts it on every
map class of benchmarks/planner.py. Coarse-derived paths (maps with a side of at
least ``2 coarse_target_cells``) are accepted up to ``1 + coarse_tolerance`` times a
lower bound plus two blocks (see ``_detour_bound``)."""
COARSE_MIN_SPAN_BLOCKS = 24
"""Queries spanning fewer coarse blocks than this (Chebyshev) skip the coarse stage."""
REFINE_MODES = ("tree", "cluster")
ROUTE_MODES = ("shortest", "tree")


class MidpointPlanner:
    """Bidirectional APF midpoint planner.

    Parameters
    ----------
    g : attractive weight of the two end points (cells), > 0; None (default) scales it
        with each pair's separation, ``g = g_scale * |a - b|``, which makes the trade-off
        between detour and clearance the same at every scale and recursion level.
    gamma : obstacle weight (cells), >= 0.
    g_scale : the factor of the scaled ``g`` (used when ``g`` is None). At the straight
        line's midpoint the attraction is then ``4 g_scale`` against ``gamma / D``
        for a cell ``D`` cells from an obstacle; 10 (default) gave the shortest paths in
        benchmarks/planner.py (1 favours clearance: caves 1.1-1.2x longer).
    d_min : clamp of the obstacle distance in ``gamma / D`` (cells), > 0.
    max_depth : recursion depth after which a pair is joined by A* in its cluster.
    smooth : run the final waypoint-dropping pass: drop waypoints whose neighbours
        see each other, then once more over the path resampled every
        ``smooth_spacing_cells``, ``smooth_passes`` times (string pulling: each pass
        pulls the corners closer to the obstacle corners).
    coarse_factor : block size of the coarse-to-fine stage (1 = off); None = the
        smallest power of two that brings the larger side under
        ``2 * coarse_target_cells``.
    coarse_tolerance : a coarse-derived path longer than ``1 + coarse_tolerance`` times
        the optimistic-coarse-grid lower bound is discarded for the next finer grid.
    refine : ``"tree"`` (default; children recurse along the root search's route) or
        ``"cluster"`` (children flood the parent's cluster); see the module docstring.
        ``"tree"`` needs the compiled kernels (else ``"cluster"`` runs).
    route : with ``refine="tree"``: ``"shortest"`` (default) -- the route is the
        shortest path inside the (relaxed) threshold cluster; ``"tree"`` -- the
        widest path read off the flood trees (no second search; longer paths where
        the flood's order wanders, up to 1.5 x the octile optimum measured).
    relax : the clearance-vs-length trade-off, >= 0. The widest path keeps as high a
        potential as possible, i.e. close to the end points and away from obstacles;
        where that takes a long way round (warehouse aisles: up to 1.49 x the
        octile optimum with 0), the route may also use the cells down to
        ``t* - relax |t*|`` (an A* over that level set after the contact finds the
        route without flooding it). 0 = the strict widest-path
        cluster (most clearance); larger = shorter routes, more cells flooded.
        Default 0.25: in benchmarks/planner.py's map classes the median length is
        then 1.00 x Theta* and the worst (fine planner) within ``LENGTH_BOUND`` of
        the octile optimum (0.1 left two warehouse queries at 1.48 and 1.23).
        Sessions pass ``nav.relax`` (default 0: with 0.25 the crossing scenario's
        robot touched a walker, with 0 it kept 6 cm).
    """

    name = "midpoint"

    def __init__(self, g: float | None = None, gamma: float = 1.0, *, g_scale: float = 10.0,
                 d_min: float = D_MIN_CELLS, max_depth: int = 48, smooth: bool = True,
                 coarse_factor: int | None = None, coarse_target_cells: int = 128,
                 smooth_spacing_cells: float = 2.0, smooth_passes: int = 2,
                 coarse_tolerance: float = 0.05, refine: str = "tree",
                 route: str = "shortest", relax: float = 0.25) -> None:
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
        if not smooth_spacing_cells >= 0.5:
            raise ValueError(f"smooth_spacing_cells must be >= 0.5, got {smooth_spacing_cells!r}")
        if smooth_passes < 0:
            raise ValueError(f"smooth_passes must be >= 0, got {smooth_passes!r}")
        self.smooth_spacing_cells = float(smooth_spacing_cells)
        self.smooth_passes = int(smooth_passes)
        if not coarse_tolerance >= 0:
            raise ValueError(f"coarse_tolerance must be >= 0, got {coarse_tolerance!r}")
        self.coarse_tolerance = float(coarse_tolerance)
        if refine not in REFINE_MODES:
            raise ValueError(f"refine must be one of {REFINE_MODES}, got {refine!r}")
        self.refine = refine
        if route not in ROUTE_MODES:
            raise ValueError(f"route must be one of {ROUTE_MODES}, got {route!r}")
        self.route = route
        if not relax >= 0:
            raise ValueError(f"relax must be >= 0, got {relax!r}")
        self.relax = float(relax)
        self.coarse_early_reject = 1.3  # x the bound, before the fine refinement
        self.coarse_target_cells = int(coarse_target_cells)
        self._ws: dict[tuple[int, int], SearchWorkspace] = {}
        self._ctx_key = None  # (lazy buffers, workspace, field, parameters) of _ctx
        self._ctx = None
        self._bound_key = None
        self._bound_field = None
        self._bound_val = float("inf")

    def plan(self, grid: GridMap, start: tuple[int, int], goal: tuple[int, int], *,
             robot_radius_cells: float = 0.0, field: InflatedMap | None = None,
             allowed: np.ndarray | None = None) -> PlanResult:
        """Plan from ``start`` to ``goal`` (cells, (col, row)).

        Parameters
        ----------
        grid : the occupancy map (its resolution/origin give ``waypoints_m``).
        robot_radius_cells : inflation radius (cells); ignored when ``field`` is given.
        field : precomputed :func:`apfnav.nav.potential.inflate` of ``grid`` (reuse it across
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
        fast = self._plan_fast(grid, start, goal, field, allowed)
        if fast is not None:
            return fast
        *_, result = self._iter(grid, start, goal, robot_radius_cells, field, allowed,
                                partial=False)
        return result

    def _plan_fast(self, grid, start, goal, field, allowed) -> PlanResult | None:
        """``plan`` without the generator when the whole query is one compiled call (a
        precomputed field, no coarse stage, compiled tree refinement); None otherwise.
        The same operations as :meth:`_iter` (``_native.plan_query``: end-point checks,
        refinement, smoothing, clearance and world coordinates in one call, the buffers
        bound once per field): the fixed cost per query of small maps."""
        if field is None or allowed is not None or not self._tree_native() or \
                (self.smooth and self.smooth_passes < 0):
            return None
        t0 = time.perf_counter()
        shape = field.shape
        if shape != grid.shape:
            return None
        a = _cell(shape, start, "start")
        b = _cell(shape, goal, "goal")
        if self._coarse_factor(shape, a, b) != 1:
            return None
        ws = self._workspace(shape)
        ctx = self._query_ctx(field, ws)
        res_m, (ox, oy) = grid.resolution_m, grid.origin_m
        sid0 = ws.reserve(2)
        status, wp, wm, mids, n, nids, length, clear = _native.plan_query(
            ctx, a[0], a[1], b[0], b[1], sid0, float(res_m), float(ox + 0.5 * res_m),
            float(oy + (grid.rows - 0.5) * res_m))
        ws.mark_used(sid0, nids)
        if status == 0:
            if a != b:
                self.last_coarse_factor = 1
            return PlanResult(True, np.frombuffer(wp).reshape(-1, 2),
                              np.frombuffer(wm).reshape(-1, 2), length, clear,
                              time.perf_counter() - t0, mids, n, self.name, True, "", res_m)
        if status >= 2:
            reason = endpoint_problem(field, a, b)
        else:
            self.last_coarse_factor = 1
            reason = "start and goal are not connected"
        return make_result(grid, field, None, found=False, t0=t0, now=time.perf_counter(),
                           planner=self.name, midpoints=mids, n_searches=n, reason=reason)

    def _query_ctx(self, field: InflatedMap, ws: SearchWorkspace):
        """The capsule of ``_native.plan_query`` for this field and workspace: every
        buffer bound once (kept while the field's buffers and the parameters stay)."""
        lb = field.lazy_buffers()
        params = (self.g_scale, self.g, self.gamma, self.d_min, self.smooth_spacing_cells,
                  self.smooth_passes if self.smooth else -1, self.route, self.relax)
        key = self._ctx_key
        if key is not None and key[0] is lb and key[1] is ws and key[2] is field \
                and key[3] == params:
            return self._ctx
        occ, dist, tiles, margin, cap = lb
        if field.approximate and not field.has_exact_distance:
            c_occ, c_dist, c_tiles, c_margin, c_cap = occ, dist, tiles, margin, cap
        else:  # the exact EDT is its own lower bound (as _path_min_distance_native)
            c_occ = _as_u8(field.occupied)
            c_dist = np.ascontiguousarray(field.distance, np.float32)
            c_tiles, c_margin, c_cap = np.ones(field._tiles.shape, np.uint8), 0, float("inf")
        rows, cols = field.shape
        self._ctx = _native.plan_ctx(
            field.blocked_u8, dist, rows, cols, ws.owner, ws.records, ws.heads, ws.used,
            ws.visited, ws.chain, occ, tiles, margin, cap, c_occ, c_dist, c_tiles, c_margin,
            c_cap, self.g_scale, -1.0 if self.g is None else self.g, self.gamma, self.d_min,
            self.smooth_spacing_cells, self.smooth_passes if self.smooth else -1,
            self.route == "shortest", self.relax)
        self._ctx_key = (lb, ws, field, params)
        return self._ctx

    def iter_plan(self, grid: GridMap, start: tuple[int, int], goal: tuple[int, int], *,
                  robot_radius_cells: float = 0.0, field: InflatedMap | None = None,
                  allowed: np.ndarray | None = None) -> Iterator[PlanResult]:
        """Anytime planning: yield partial refinements, then the final result.

        Each partial result has ``complete=False`` and ``waypoints`` = the current
        point list (start, midpoints so far in path order, goal); consecutive points
        are not yet guaranteed to see each other. The last item is the final result.
        """
        return self._iter(grid, start, goal, robot_radius_cells, field, allowed, partial=True)

    def _iter(self, grid, start, goal, robot_radius_cells, field, allowed, *,
              partial: bool) -> Iterator[PlanResult]:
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
            yield _found(grid, field, [a], t0, name, {"n": 0, "mid": []})
            return
        blocked = field.blocked_u8
        if line_free(blocked, a, b):
            yield _found(grid, field, [a, b], t0, name, {"n": 0, "mid": []})
            return

        stats = {"n": 0, "mid": [], "partial": partial}
        factor = self._coarse_factor(field.shape, a, b)
        if factor == 1 and not partial and self._tree_native():
            # the whole fine query in one compiled call (same operations as below)
            status, points = self._plan_tree(field, [a, b], stats,
                                             self.smooth_passes if self.smooth else -1)
            self.last_coarse_factor = 1
            if status:
                yield make_result(grid, field, None, found=False, t0=t0,
                                  now=time.perf_counter(), planner=name,
                                  midpoints=stats["mid"], n_searches=stats["n"], reason=status)
                return
            if self.smooth and self.smooth_passes < 0:  # pragma: no cover - validated
                points = smooth_path(blocked, points, self.smooth_spacing_cells, 0)
            yield _found(grid, field, points, t0, name, stats)
            return
        while True:
            if factor > 1:
                # coarse-to-fine: plan on the conservative coarse grid, then refine the
                # fine pairs that lack line of sight. A coarse grid that closes a narrow
                # passage either fails or detours; both send us to the next finer grid.
                points = yield from self._coarse_points(grid, field, a, b, factor, stats, t0)
                if points is None or self._too_long(field, a, b, factor, polyline_length(points),
                                                    self.coarse_early_reject):
                    # coarse route already far too long: skip its fine refinement
                    stats["mid"].clear()
                    factor //= 2
                    continue
            else:
                points = [a, b]
            status = yield from self._refine(grid, field, points, stats, t0)
            if status:  # a fine pair is not connected: start and goal are not
                yield make_result(grid, field, None, found=False, t0=t0,
                                  now=time.perf_counter(), planner=name,
                                  midpoints=stats["mid"], n_searches=stats["n"], reason=status)
                return
            if self.smooth:
                points = smooth_path(blocked, points, self.smooth_spacing_cells,
                                     self.smooth_passes)
            if factor > 1 and self._too_long(field, a, b, factor, polyline_length(points)):
                stats["mid"].clear()
                stats.setdefault("rejected", []).append(factor)
                factor //= 2
                continue
            break
        self.last_coarse_factor = factor
        yield _found(grid, field, points, t0, name, stats)

    def _too_long(self, field: InflatedMap, a, b, s: int, length: float,
                  k: float = 1.0) -> bool:
        """``length > k x`` the detour bound. The bound's A* cost is at least the
        5-7 chamfer distance between the end blocks, ``max + 0.4 min`` of ``|dx|, |dy|``
        (<= octile), so a length within ``k x`` the bound computed with that distance
        is accepted without running the A* (same decision)."""
        dx, dy = abs(a[0] // s - b[0] // s), abs(a[1] // s - b[1] // s)
        octile = max(dx, dy) + 0.4 * min(dx, dy)
        cheap = ((1.0 + self.coarse_tolerance) * s * octile + 2.0 * np.sqrt(2.0) * s) \
            * (1.0 - 1e-9)  # below any rounding of the A* sum
        if length <= k * cheap:
            return False
        return length > k * self._detour_bound(field, a, b, s)

    def _detour_bound(self, field: InflatedMap, a, b, s: int) -> float:
        key = (a, b, s)
        if self._bound_key == key and self._bound_field is field:
            return self._bound_val
        self._bound_val = self._detour_bound_uncached(field, a, b, s)
        self._bound_key, self._bound_field = key, field
        return self._bound_val

    def _detour_bound_uncached(self, field: InflatedMap, a, b, s: int) -> float:
        """Longest acceptable coarse-derived path (cells).

        The optimistic coarse grid (a block is blocked only if all its cells are)
        is a relaxation: every fine path crosses a chain of its free blocks, so its
        octile optimum ``L_opt`` (x s) bounds the fine octile optimum from below up to
        the end blocks. Accept ``(1 + coarse_tolerance) * s * L_opt + 2 sqrt(2) s``.
        Compiled: ``L_opt`` from integer steps 5 / 7 (``_native.astar57``), a lower
        bound of the octile ``L_opt`` within 1 %; NumPy fallback: the octile A*.
        """
        from apfnav.nav.astar import astar_cells

        opt = block_reduce(field, s)[1]
        ca, cb = (a[0] // s, a[1] // s), (b[0] // s, b[1] // s)
        if _native is not None:
            # integer 5/7 steps and a bucket queue: within 1 % below the octile cost
            cost = _native.astar57(opt, opt.shape[0], opt.shape[1], *ca, *cb)
            cost = float("inf") if cost < 0 else cost
        else:
            _, cost = astar_cells(opt, ca, cb)
        if not np.isfinite(cost):
            return float("inf")
        return (1.0 + self.coarse_tolerance) * s * cost + 2.0 * np.sqrt(2.0) * s

    # -- internals -----------------------------------------------------------------
    def _coarse_factor(self, shape: tuple[int, int], a=None, b=None) -> int:
        """Block size of the coarse stage for this map (and query): 1 = fine only.

        With the end cells given, a query spanning fewer than
        ``COARSE_MIN_SPAN_BLOCKS`` blocks runs fine only: its fine searches touch few
        cells, and a short coarse-derived path is accepted with the detour bound's
        additive slack of two blocks, a large share of a short path."""
        if self.coarse_factor is not None:
            return int(self.coarse_factor)
        s = 1
        while max(shape) / (2 * s) >= self.coarse_target_cells:
            s *= 2
        if s > 1 and a is not None and \
                max(abs(a[0] - b[0]), abs(a[1] - b[1])) < COARSE_MIN_SPAN_BLOCKS * s:
            return 1
        return s

    def _workspace(self, shape: tuple[int, int]) -> SearchWorkspace:
        ws = self._ws.get(shape)
        if ws is None:
            if len(self._ws) > 4:
                self._ws.clear()
            ws = self._ws[shape] = SearchWorkspace(shape)
        return ws

    def _tree_native(self) -> bool:
        return self.refine == "tree" and _native is not None and _threshold._native is not None

    def _plan_tree(self, field: InflatedMap, points: list, stats: dict, passes: int
                   ) -> tuple[str, list]:
        """``_native.plan_tree``: every pair of ``points`` without line of sight refined
        along its widest path, then (``passes >= 0``) :func:`smooth_path`'s operations.
        Returns (reason or "", points)."""
        status, cells, _ = self._plan_tree_cells(field, points, stats, passes)
        return status, list(map(tuple, cells.tolist()))

    def _plan_tree_cells(self, field: InflatedMap, points: list, stats: dict, passes: int
                         ) -> tuple[str, np.ndarray, float]:
        """:meth:`_plan_tree` with the points as a (K, 2) int32 array, and their
        polyline length (cells)."""
        ws = self._workspace(field.shape)
        occ, dist, tiles, margin, cap = field.lazy_buffers()
        pts = np.array(points, dtype=np.int32)
        sid0 = ws.reserve(len(points))
        status, out, mids, n, nids, length = _native.plan_tree(
            field.blocked_u8, dist, field.shape[0], field.shape[1], ws.owner, ws.records,
            ws.heads, ws.used, ws.visited, ws.chain, pts, len(points), sid0, self.g_scale,
            -1.0 if self.g is None else self.g, self.gamma, self.d_min, occ, tiles, margin,
            cap, self.smooth_spacing_cells, passes, self.route == "shortest",
            self.relax)
        ws.mark_used(sid0, nids)
        stats["n"] += n
        stats["mid"].extend(mids)
        cells = np.frombuffer(out, dtype=np.int32).reshape(-1, 2)
        return ("start and goal are not connected" if status else ""), cells, length

    def _g(self, p, q) -> float:
        return self.g if self.g is not None else self.g_scale * float(np.hypot(p[0] - q[0],
                                                                             p[1] - q[1]))

    def _search(self, field: InflatedMap, p, q, parent, want_chain: bool = False):
        """Threshold search for pair (p, q) inside ``parent``'s cluster (None = all)."""
        g = self.g if self.g is not None else self.g_scale * float(np.hypot(p[0] - q[0],
                                                                           p[1] - q[1]))
        kw = {}
        if parent is not None:
            if parent.search_id is not None:
                kw["within"] = parent.search_id
            else:
                kw["region"] = parent.visited
        return midpoint_search(field, p, q, g=g, gamma=self.gamma, d_min=self.d_min,
                               workspace=self._workspace(field.shape), return_visited=False,
                               want_chain=want_chain,
                               shortest_route=want_chain and self.route == "shortest",
                               relax=self.relax, **kw)

    def _refine(self, grid, field: InflatedMap, points: list, stats: dict, t0: float,
                *, scale: int = 1, ends=None):
        """Insert midpoints until every consecutive pair sees each other (in place).

        Yields partial results; returns "" on success or the reason there is no path.
        ``scale`` > 1: ``field`` is a coarse grid and reported midpoints are scaled.
        """
        if self._tree_native():
            if not stats["partial"]:
                n0 = len(stats["mid"])
                status, out = self._plan_tree(field, points, stats, -1)
                if scale > 1:
                    stats["mid"][n0:] = _fine_cells(stats["mid"][n0:], scale)
                points[:] = out
                return status
            return (yield from self._refine_tree(grid, field, points, stats, t0,
                                                 scale=scale, ends=ends))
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
            parent, depth = seg
            res = self._search(field, p, q, parent)
            stats["n"] += 1
            if not res.found and parent is None:
                return "start and goal are not connected"
            if (not res.found or res.midpoint is None or res.midpoint in (p, q)
                    or depth >= self.max_depth):
                # Guard (not expected): join the pair by A* inside its region.
                chain = _astar_chain(field, p, q, parent, self._workspace(field.shape))
                points[k + 1:k + 1] = chain
                segs[k:k + 1] = ["ok"] * (len(chain) + 1)
                continue
            m = res.midpoint
            stats["mid"].append(_fine_cell(m, scale))
            points.insert(k + 1, m)
            segs[k:k + 1] = [(res, depth + 1), (res, depth + 1)]
            if not stats["partial"]:
                continue
            shown = points if ends is None else \
                [ends[0], *(_fine_cell(c, scale) for c in points[1:-1]), ends[1]]
            yield make_result(grid, None, shown, found=True, t0=t0, now=time.perf_counter(),
                              planner=self.name, midpoints=stats["mid"],
                              n_searches=stats["n"], complete=False)
        return ""

    def _refine_tree(self, grid, field: InflatedMap, points: list, stats: dict, t0: float,
                     *, scale: int = 1, ends=None):
        """``refine="tree"``: one threshold search per pair without line of sight, its
        children recursing along the widest path read off its flood trees.

        The root search of a pair is the full threshold search (all free cells); its
        midpoint is the saddle of the widest path ``a..b``, which the search returns
        (:attr:`SearchResult.chain`). Each child pair's threshold search is then
        restricted to that path instead of the whole parent cluster -- a subset of it,
        on which the widest path is the path itself, so the child's threshold ``t*``
        is the minimum of its own potential over the path's cells between the pair
        and its midpoint the argmin (``_native.chain_refine``, O(path) per recursion
        level). The corridors are flooded once, not once per level.
        """
        blocked = field.blocked_u8
        cols = field.shape[1]
        k = 0
        while k < len(points) - 1:
            p, q = points[k], points[k + 1]
            if line_free(blocked, p, q):
                k += 1
                continue
            res = self._search(field, p, q, None, want_chain=True)
            stats["n"] += 1
            if not res.found:
                return "start and goal are not connected"
            chain = res.chain
            occ, dist, tiles, margin, cap = field.lazy_buffers()
            opath = np.empty(len(chain), np.int32)
            omid = np.empty(len(chain), np.int32)
            npath, nmid = _native.chain_refine(
                blocked, dist, field.shape[0], cols, chain, len(chain), self.g_scale,
                -1.0 if self.g is None else self.g, self.gamma, self.d_min, occ, tiles,
                margin, cap, opath, omid, res.chain_first)
            cells = [(c % cols, c // cols) for c in chain[opath[1:npath - 1]].tolist()]
            mids = [(c % cols, c // cols) for c in chain[omid[:nmid]].tolist()]
            if stats["partial"]:
                # hand out the refinements in the order the midpoints were found
                shown_idx: list[int] = [0, len(chain) - 1]
                for i, c in zip(omid[:nmid], mids, strict=True):
                    stats["mid"].append(_fine_cell(c, scale))
                    shown_idx.insert(bisect.bisect(shown_idx, int(i)), int(i))
                    inner = [(c % cols, c // cols) for c in chain[shown_idx[1:-1]].tolist()]
                    shown = points[:k + 1] + inner + points[k + 1:]
                    if ends is not None:
                        shown = [ends[0], *(_fine_cell(c, scale) for c in shown[1:-1]),
                                 ends[1]]
                    yield make_result(grid, None, shown, found=True, t0=t0,
                                      now=time.perf_counter(), planner=self.name,
                                      midpoints=stats["mid"], n_searches=stats["n"],
                                      complete=False)
            elif scale == 1:
                stats["mid"].extend(mids)
            else:
                stats["mid"].extend(_fine_cell(c, scale) for c in mids)
            points[k + 1:k + 1] = cells
            k += len(cells) + 1
        return ""

    def _coarse_points(self, grid, field: InflatedMap, a, b, s: int, stats: dict, t0: float):
        """Waypoints from the coarse grid mapped to fine cells, or None (coarse failed)."""
        cf = coarse_field(field, s)
        ca, cb = (a[0] // s, a[1] // s), (b[0] // s, b[1] // s)
        if ca == cb:
            return None
        blk = cf.blocked.copy()
        blk[ca[1], ca[0]] = blk[cb[1], cb[0]] = False  # end blocks may hold obstacles
        cfe = InflatedMap(blk, blk, None, None, 0.0, potential_distance=cf.potential_distance)
        cpts = [ca, cb]
        status = yield from self._refine(grid, cfe, cpts, stats, t0, scale=s, ends=(a, b))
        if status:
            stats["mid"].clear()
            return None
        if _native is not None:  # drop_redundant, compiled (the same output)
            cpts = smooth_path(cfe.blocked_u8, cpts, self.smooth_spacing_cells, 0)
        else:
            cpts = drop_redundant(cfe.blocked_u8, cpts)
        return [a] + _fine_cells(cpts[1:-1], s) + [b]


def block_reduce(field: InflatedMap, s: int) -> tuple[np.ndarray, np.ndarray]:
    """(any, all) of ``field.blocked`` over blocks of s x s cells, as (R, C) uint8.

    Cells outside the map count as blocked. Both in one pass over the map
    (compiled; NumPy reshape otherwise); cached on ``field``.
    """
    cache = field.derived.setdefault("blocks", {})
    if s not in cache:
        b = field.blocked_u8
        rows, cols = b.shape
        R, C = -(-rows // s), -(-cols // s)
        if _native is not None:
            cany, call = np.empty((R, C), np.uint8), np.empty((R, C), np.uint8)
            _native.block_reduce(b, rows, cols, s, cany, call)
        else:
            pad = np.ones((R * s, C * s), dtype=bool)
            pad[:rows, :cols] = field.blocked
            blocks = pad.reshape(R, s, C, s)
            cany = blocks.any(axis=(1, 3)).view(np.uint8)
            call = blocks.all(axis=(1, 3)).view(np.uint8)
        cache[s] = (cany, call)
    return cache[s]


def coarse_field(field: InflatedMap, s: int) -> InflatedMap:
    """Conservative coarse grid: a block of s x s cells is blocked if any of its cells is.

    Free coarse blocks are entirely free and 4-adjacent free blocks share a free edge,
    so a coarse path is a fine path. Blocking may close passages narrower than a
    block (handled by the detour bound). The potential's obstacle distance on it is
    the chamfer distance of the coarse blocks. Map-only, cached on ``field``: O(N).
    """
    cache = field.derived.setdefault("coarse", {})
    if s in cache:
        return cache[s]
    blk = block_reduce(field, s)[0].view(bool)
    cf = cache[s] = InflatedMap(blk, blk, None, None, 0.0,
                                potential_distance=chamfer_distance(blk))
    return cf


def _found(grid, field: InflatedMap, points, t0: float, name: str, stats: dict,
           length: float | None = None) -> PlanResult:
    """The final result; its clearance from :func:`apfnav.nav.potential.path_min_distance`:
    exact, without a whole-map EDT when the field has only the chamfer distance (the
    same value as ``make_result``'s). Built directly (not by ``make_result``): on small
    maps the result's assembly was a good part of the fixed cost of a query.
    ``points``: a list of cells or a (K, 2) int32 array; ``length`` its polyline
    length when known."""
    cells = points if isinstance(points, np.ndarray) else np.array(points, dtype=np.int32)
    cells = cells.reshape(-1, 2)
    pts = cells.astype(float)
    if grid is None:
        wm = None
    else:  # GridMap.cell_to_world up to rounding: ox + (c + 0.5) r, oy + (rows - row - 0.5) r
        res_m, (ox, oy), rows = grid.resolution_m, grid.origin_m, grid.rows
        wm = pts * (res_m, -res_m)
        wm += (ox + 0.5 * res_m, oy + (rows - 0.5) * res_m)
    if length is None:
        length = polyline_length(pts)
    if _native is not None:
        clear = _path_min_distance_native(field, cells)
    else:
        clear = path_min_distance(field, cells)
    return PlanResult(True, pts, wm, length, clear, time.perf_counter() - t0,
                      list(stats["mid"]), stats["n"], name, True, "",
                      1.0 if grid is None else grid.resolution_m)


def _cell(shape: tuple[int, int], cell, what: str) -> tuple[int, int]:
    """:func:`apfnav.nav.planner.check_cell` with a fast path for a tuple of two ints."""
    if type(cell) is tuple and len(cell) == 2:
        c, r = cell
        if type(c) is int and type(r) is int and 0 <= c < shape[1] and 0 <= r < shape[0]:
            return cell
    return check_cell(shape, cell, what)


def _fine_cells(cells: list, s: int) -> list[tuple[int, int]]:
    """:func:`_fine_cell` of every cell of a list."""
    if s <= 1 or not cells:
        return list(cells)
    return list(map(tuple, (np.asarray(cells, dtype=np.int64) * s + s // 2).tolist()))


def _fine_cell(c: tuple[int, int], s: int) -> tuple[int, int]:
    return (c[0] * s + s // 2, c[1] * s + s // 2) if s > 1 else c


def smooth_path(blocked: np.ndarray, points: list[tuple[int, int]], spacing: float,
                passes: int) -> list[tuple[int, int]]:
    """The final pass: :func:`drop_redundant`, then ``passes`` x (:func:`densify` at
    ``spacing`` cells, :func:`drop_redundant`). Compiled (``_native.smooth``, the same
    operations and rounding) when built; consecutive input points must see each other.
    """
    if not spacing >= 0.5:
        raise ValueError(f"smooth spacing must be >= 0.5 cells, got {spacing!r}")
    if _native is not None and len(points) >= 1:
        b = _as_u8(blocked)
        pts = np.ascontiguousarray(points, dtype=np.int32).reshape(-1, 2)
        return _native.smooth(b, b.shape[0], b.shape[1], pts, len(pts), float(spacing),
                              int(passes))
    points = drop_redundant(blocked, points)
    for _ in range(passes):
        points = drop_redundant(blocked, densify(blocked, points, spacing))
    return points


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


def densify(blocked: np.ndarray, points: list[tuple[int, int]],
            spacing: float) -> list[tuple[int, int]]:
    """Resample a polyline at about ``spacing`` cells, keeping its vertices (cells).

    The consecutive points of ``points`` must see each other; an inserted cell is
    kept only if it sees both its predecessor and the segment's end, so the output
    keeps that property (which :func:`drop_redundant` relies on).
    """
    out = [points[0]]
    for p, q in zip(points[:-1], points[1:], strict=True):
        n = int(np.hypot(q[0] - p[0], q[1] - p[1]) // spacing)
        for k in range(1, n):
            t = k / n
            c = (int(round(p[0] + t * (q[0] - p[0]))), int(round(p[1] + t * (q[1] - p[1]))))
            if c != out[-1] and c != q and line_free(blocked, out[-1], c) \
                    and line_free(blocked, c, q):
                out.append(c)
        if q != out[-1]:
            out.append(q)
    return out


def _region_mask(shape: tuple[int, int], parent, ws: SearchWorkspace | None
                 ) -> np.ndarray | None:
    """(rows, cols) bool mask of a parent search's cluster, or None (no parent: all cells).

    A compiled search is identified by its ``search_id``: its cluster is every cell
    whose workspace owner is at least that id (see :class:`SearchWorkspace`); the
    fallback search lists its cells in ``visited``."""
    if parent is None:
        return None
    if parent.search_id is not None and ws is not None:
        return (ws.owner >= parent.search_id).reshape(shape)
    mask = np.zeros(shape[0] * shape[1], dtype=bool)
    mask[np.asarray(parent.visited, dtype=np.int64)] = True
    return mask.reshape(shape)


def _astar_chain(field: InflatedMap, p, q, parent, ws: SearchWorkspace | None = None
                 ) -> list[tuple[int, int]]:
    """Interior cells of an A* path from p to q inside the parent's cluster.

    A guard, not expected to run: the recursion only uses it when a threshold search
    gives no usable midpoint. The path stays in the parent's cluster (the region the
    recursion is confined to); only if the cluster holds no path (not expected
    either) does it fall back to all free cells. Raises RuntimeError if p and q are
    not connected at all: the recursion only pairs cells of one cluster."""
    from apfnav.nav.astar import astar_cells

    region = _region_mask(field.shape, parent, ws)
    cells = None
    if region is not None:
        region = region.copy()
        region[p[1], p[0]] = region[q[1], q[0]] = True
        cells, _ = astar_cells(field.blocked | ~region, p, q)
    if cells is None:
        cells, _ = astar_cells(field.blocked, p, q)
    if cells is None:
        raise RuntimeError(f"midpoint recursion paired unconnected cells {p} and {q}")
    return [tuple(int(v) for v in c) for c in cells[1:-1]]
