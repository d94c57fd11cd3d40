"""The midpoint planner's one-call fine query (``_native.plan_query``) and the relaxed
route found by an A* over the level set (issue 17, session 6).

Known answers: the relaxed route is the shortest 5-7 path inside the level set
``{ukey(U) >= ukey(t* - relax |t*|)}`` (its cost equals the 5-7 A* over that set,
computed here from the potential in NumPy float32, the kernel's arithmetic); the
one-call query's result fields equal the ones the Python helpers compute from its
waypoints, and its answers equal the step-by-step (anytime) query's.
"""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.nav import potential
from apfnav.nav.grid import GridMap
from apfnav.nav.midpoint import MidpointPlanner
from apfnav.nav.planner import path_clearance, polyline_length
from apfnav.nav.potential import inflate
from apfnav.nav.threshold import SearchWorkspace, midpoint_search
from testkit import load_benchmark

NATIVE = potential._native is not None
pytestmark = pytest.mark.skipif(not NATIVE, reason="compiled kernels not built")

bench = load_benchmark("planner")


def _ukey(u: np.ndarray) -> np.ndarray:
    """The kernel's bucket of a float32: top 19 bits of its order-preserving image."""
    i = np.asarray(u, np.float32).view(np.uint32)
    k = np.where(i & np.uint32(0x80000000), ~i, i | np.uint32(0x80000000))
    return (k >> np.uint32(13)).astype(np.int64)


def _potential32(field, a, b, g: float, gamma: float, d_min: float) -> np.ndarray:
    """U = g/|x-a| + g/|x-b| - gamma/max(D, d_min) in float32, as the kernels compute it."""
    rows, cols = field.shape
    yy, xx = np.mgrid[0:rows, 0:cols]
    f = np.float32
    dxa, dya = (xx - a[0]).astype(f), (yy - a[1]).astype(f)
    dxb, dyb = (xx - b[0]).astype(f), (yy - b[1]).astype(f)
    dv = np.maximum(field.potential_distance, f(d_min))
    with np.errstate(divide="ignore"):
        return f(g) / np.sqrt(dxa * dxa + dya * dya) + f(g) / np.sqrt(dxb * dxb + dyb * dyb) \
            - f(gamma) / dv


def _cost57(chain: np.ndarray, cols: int) -> int:
    x, y = chain % cols, chain // cols
    diag = (np.abs(np.diff(x)) == 1) & (np.abs(np.diff(y)) == 1)
    assert np.all(np.maximum(np.abs(np.diff(x)), np.abs(np.diff(y))) == 1)  # 8-connected
    return int(5 * (~diag).sum() + 7 * diag.sum())


@pytest.mark.parametrize("name", ["maze_w2", "rooms", "random_20", "warehouse", "game"])
def test_relaxed_route_is_shortest_in_level_set(name):
    rng = np.random.default_rng(11)
    occ = bench.CLASSES[name](64, rng, 0)
    field = inflate(occ, 0.0)
    ws = SearchWorkspace(field.shape)
    relax, gamma, d_min = 0.25, 1.0, potential.D_MIN_CELLS
    rows, cols = field.shape
    checked = 0
    for a, b, _ in bench.bucket_queries(field.blocked, rng, 2):
        g = 10.0 * float(np.hypot(a[0] - b[0], a[1] - b[1]))
        res = midpoint_search(field, a, b, g=g, gamma=gamma, d_min=d_min, workspace=ws,
                              return_visited=False, want_chain=True, shortest_route=True,
                              relax=relax)
        if not res.found or res.midpoint is None:
            continue
        t = res.threshold
        stop = _ukey(np.float32(t - relax * abs(t)))
        member = (_ukey(_potential32(field, a, b, g, gamma, d_min)) >= stop) & ~field.blocked
        member[a[1], a[0]] = member[b[1], b[0]] = True
        chain = res.chain
        assert chain[0] == a[1] * cols + a[0] and chain[-1] == b[1] * cols + b[0]
        assert member.ravel()[chain].all()
        blk = np.ascontiguousarray(~member, dtype=np.uint8)
        best = potential._native.astar57(blk, rows, cols, a[0], a[1], b[0], b[1])
        assert _cost57(chain, cols) / 5 == pytest.approx(best, abs=1e-9)  # astar57: cost / 5
        checked += 1
    assert checked >= 3


@pytest.mark.parametrize("radius", [0, 2])
def test_one_call_query_fields_and_anytime_agree(radius):
    rng = np.random.default_rng(5)
    planner = MidpointPlanner()
    for name in ("maze_w1", "rooms", "random_30", "warehouse"):
        occ = bench.CLASSES[name](64, rng, radius)
        grid = GridMap(occ, resolution_m=0.05, origin_m=(-1.0, 2.0))
        field = inflate(grid, float(radius))
        for a, b, _ in bench.bucket_queries(field.blocked, rng, 2):
            res = planner.plan(grid, a, b, field=field)
            last = list(planner.iter_plan(grid, a, b, field=field))[-1]
            assert res.found == last.found and res.reason == last.reason
            if not res.found:
                continue
            assert np.array_equal(res.waypoints, last.waypoints)
            assert res.midpoints == last.midpoints
            assert res.n_threshold_searches == last.n_threshold_searches
            assert np.allclose(res.waypoints_m, grid.cell_to_world(res.waypoints), atol=1e-12)
            assert res.length == pytest.approx(polyline_length(res.waypoints), rel=1e-12)
            assert res.min_clearance == pytest.approx(path_clearance(field, res.waypoints))
            res.waypoints[0, 0] += 0.0  # writable, like make_result's arrays


def test_one_call_query_end_points():
    occ = np.zeros((20, 30), bool)
    occ[5:15, 10] = True
    grid = GridMap(occ)
    field = inflate(grid, 1.0)
    planner = MidpointPlanner()
    same = planner.plan(grid, (2, 2), (2, 2), field=field)
    assert same.found and same.waypoints.tolist() == [[2.0, 2.0]] and same.length == 0.0
    inside = planner.plan(grid, (10, 6), (25, 6), field=field)
    assert not inside.found and inside.reason == "start (10, 6) is inside an obstacle"
    near = planner.plan(grid, (2, 2), (11, 6), field=field)
    assert not near.found and "goal (11, 6) is within the robot radius" in near.reason
    detour = planner.plan(grid, (5, 10), (20, 10), field=field)
    assert detour.found and detour.length > 15.0 and detour.n_threshold_searches == 1


def test_flood_stops_when_one_side_is_complete_and_stays_exact():
    """The flood ends as soon as one side's cluster is complete with no contact pending;
    it must still find a path exactly when A* does (dense random maps: many small
    pockets, many pending contacts through the other side's frontier)."""
    from apfnav.nav.astar import astar_cells

    rng = np.random.default_rng(2)
    ws = SearchWorkspace((24, 24))
    agree = none = 0
    for _ in range(300):
        occ = rng.random((24, 24)) < 0.42
        field = inflate(occ, 0.0)
        free = np.argwhere(~field.blocked)
        if len(free) < 2:
            continue
        (r0, c0), (r1, c1) = free[rng.choice(len(free), 2, replace=False)]
        a, b = (int(c0), int(r0)), (int(c1), int(r1))
        res = midpoint_search(field, a, b, g=10.0, workspace=ws, return_visited=False)
        cells, _ = astar_cells(field.blocked_u8, a, b)
        assert res.found == (cells is not None)
        agree += 1
        none += cells is None
    assert agree > 250 and 30 < none < agree - 30


def test_pocket_start_not_connected_fast_path():
    occ = np.zeros((40, 40), bool)
    occ[4:9, 4] = occ[4:9, 8] = occ[4, 4:9] = occ[8, 4:9] = True  # a closed box
    grid = GridMap(occ)
    field = inflate(grid, 0.0)
    planner = MidpointPlanner()
    for a, b in (((6, 6), (30, 30)), ((30, 30), (6, 6))):
        res = planner.plan(grid, a, b, field=field)
        assert not res.found and res.reason == "start and goal are not connected"
        assert res.n_threshold_searches == 1
