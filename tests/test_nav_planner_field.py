"""The map-only field of the midpoint planner: chamfer distance, lazy exact EDT,
exact path clearance without the EDT, coarse block grids, compiled smoothing."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from apfnav.nav import lines, midpoint, potential, threshold
from apfnav.nav.astar import AStarPlanner, astar_cells
from apfnav.nav.grid import GridMap
from apfnav.nav.lines import line_free
from apfnav.nav.midpoint import MidpointPlanner, block_reduce, densify, drop_redundant, smooth_path
from apfnav.nav.planner import path_clearance
from apfnav.nav.potential import (
    CHAMFER_HIGH,
    CHAMFER_LOW,
    InflatedMap,
    chamfer_distance,
    distance_transform,
    inflate,
    path_min_distance,
)
from apfnav.nav.synthetic import random_boxes
from hypothesis import given, settings
from hypothesis import strategies as st

NATIVE = potential._native is not None
needs_native = pytest.mark.skipif(not NATIVE, reason="compiled kernels not built")


def chamfer_brute(occ: np.ndarray) -> np.ndarray:
    """min over obstacle cells of the 5-7-11 chamfer norm / 5 (its closed form)."""
    rows, cols = occ.shape
    yy, xx = np.mgrid[0:rows, 0:cols]
    best = np.full(occ.shape, np.inf)
    for y, x in np.argwhere(occ):
        dx, dy = np.abs(xx - x), np.abs(yy - y)
        big, small = np.maximum(dx, dy), np.minimum(dx, dy)
        best = np.minimum(best, np.where(2 * small <= big, 5 * big + small, 4 * big + 3 * small))
    return best / 5


def exact_field(occ: np.ndarray) -> InflatedMap:
    d = distance_transform(occ, use_native=False)
    return InflatedMap(occ, occ, d, d, 0.0)


@pytest.mark.parametrize("native", [pytest.param(True, marks=needs_native), False])
@pytest.mark.parametrize("shape,p", [((37, 53), 0.05), ((20, 9), 0.02), ((1, 17), 0.2),
                                     ((40, 40), 0.004), ((16, 16), 0.5)])
def test_chamfer_is_the_chamfer_norm_and_within_its_bound_of_the_edt(native, shape, p):
    rng = np.random.default_rng(11)
    occ = rng.random(shape) < p
    occ.flat[rng.integers(occ.size)] = True
    d = chamfer_distance(occ, use_native=native)
    assert d.dtype == np.float32 and d.shape == shape
    np.testing.assert_allclose(d, chamfer_brute(occ), rtol=1e-6, atol=1e-6)
    e = distance_transform(occ, use_native=False)
    m = e > 0
    ratio = d[m] / e[m]
    assert ratio.min() >= CHAMFER_LOW - 1e-6 and ratio.max() <= CHAMFER_HIGH + 1e-6
    assert (d[occ] == 0).all()


def test_chamfer_bounds_are_attained_and_empty_map_is_inf():
    occ = np.zeros((12, 12), bool)
    occ[0, 0] = True
    d = chamfer_distance(occ, use_native=False)
    assert d[1, 2] / np.hypot(2, 1) == pytest.approx(CHAMFER_LOW, rel=1e-6)  # (2, 1)
    assert d[1, 5] / np.hypot(5, 1) == pytest.approx(CHAMFER_HIGH, rel=1e-6)  # (5, 1)
    assert d[0, 7] == pytest.approx(7.0) and d[6, 6] == pytest.approx(6 * 1.4)
    assert np.isinf(chamfer_distance(np.zeros((3, 4), bool), use_native=False)).all()
    if NATIVE:
        assert np.isinf(chamfer_distance(np.zeros((3, 4), bool), use_native=True)).all()


@needs_native
def test_native_and_numpy_chamfer_are_identical():
    rng = np.random.default_rng(5)
    occ = rng.random((70, 45)) < 0.1
    np.testing.assert_array_equal(chamfer_distance(occ, use_native=True),
                                  chamfer_distance(occ, use_native=False))


def test_inflate_radius_zero_has_lazy_exact_distance_and_no_alias():
    rng = np.random.default_rng(2)
    occ = rng.random((30, 40)) < 0.15
    f = inflate(occ)
    np.testing.assert_array_equal(f.blocked, occ)
    assert f.approximate and not f.has_exact_distance
    np.testing.assert_allclose(f.distance, distance_transform(occ, use_native=False), atol=1e-5)
    assert f.has_exact_distance
    np.testing.assert_array_equal(f.clearance, f.distance)
    occ[:] = True  # the caller edits its grid: the field keeps its own copy
    assert not f.blocked.all() and not f.occupied.all()
    # radius > 0 stays exact: blocked iff EDT - 0.5 < r, the potential uses the clearance
    g = inflate(rng.random((30, 40)) < 0.05, 1.5)
    assert not g.approximate
    np.testing.assert_array_equal(g.blocked, g.occupied | (g.distance - 0.5 < 1.5))
    np.testing.assert_array_equal(g.potential_distance, np.maximum(g.distance - 1.5, 0))


def test_restricted_field_shares_the_distance():
    occ = np.zeros((10, 10), bool)
    occ[5, 5] = True
    f = inflate(occ)
    allowed = np.ones_like(occ)
    allowed[0] = False
    r = f.restrict(allowed)
    assert r.blocked[0].all() and not f.blocked[0].any()
    assert r.distance[5, 8] == pytest.approx(3.0)
    assert f.has_exact_distance  # computed once, on the base map


@pytest.mark.parametrize("native", [pytest.param(True, marks=needs_native), False])
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), density=st.floats(0.0, 0.1), k=st.integers(1, 5))
def test_path_min_distance_equals_the_edt_clearance(native, seed, density, k):
    rng = np.random.default_rng(seed)
    occ = rng.random((70, 140)) < density  # 2 x 3 distance tiles
    pts = rng.integers(0, [140, 70], size=(k, 2))
    want = path_clearance(exact_field(occ), pts)
    saved = potential._native
    try:
        if not native:
            potential._native = None
        f = inflate(occ)
        got = [path_min_distance(f, pts)]  # no tile computed yet
        if native:  # some tiles computed by a search, the others not
            free = np.argwhere(~occ)
            if len(free) >= 2:
                a, b = free[0][::-1], free[-1][::-1]
                threshold.midpoint_search(f, tuple(a.tolist()), tuple(b.tolist()), g=20.0)
            got.append(path_min_distance(f, pts))
        f.distance  # noqa: B018 -- now with the exact EDT computed
        got.append(path_min_distance(f, pts))
        got.append(path_min_distance(inflate(occ, 0.5), pts))  # radius > 0: exact field
    finally:
        potential._native = saved
    for v in got:
        assert v == pytest.approx(want, rel=1e-6, abs=1e-6) or (np.isinf(v) and np.isinf(want))


@pytest.mark.parametrize("s", [2, 3, 4, 8])
def test_block_reduce_any_all(s, monkeypatch):
    rng = np.random.default_rng(s)
    occ = rng.random((29, 35)) < 0.3
    occ[:8, :8] = True
    rows, cols = occ.shape
    R, C = -(-rows // s), -(-cols // s)
    want_any = np.zeros((R, C), bool)
    want_all = np.zeros((R, C), bool)
    for i in range(R):
        for j in range(C):
            blk = np.ones((s, s), bool)  # outside the map counts as blocked
            part = occ[i * s:(i + 1) * s, j * s:(j + 1) * s]
            blk[:part.shape[0], :part.shape[1]] = part
            want_any[i, j], want_all[i, j] = blk.any(), blk.all()
    for nat in ([True, False] if NATIVE else [False]):
        if not nat:
            monkeypatch.setattr(midpoint, "_native", None)
        cany, call = block_reduce(inflate(occ), s)
        np.testing.assert_array_equal(cany.astype(bool), want_any)
        np.testing.assert_array_equal(call.astype(bool), want_all)


@needs_native
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), density=st.floats(0.0, 0.35),
       spacing=st.sampled_from([0.5, 1.0, 2.0, 3.5]), passes=st.integers(0, 3))
def test_compiled_smoothing_equals_python(seed, density, spacing, passes):
    rng = np.random.default_rng(seed)
    occ = rng.random((30, 36)) < density
    occ[0, 0] = occ[29, 35] = False
    cells, _ = astar_cells(occ, (0, 0), (35, 29))
    if cells is None:
        return
    pts = [tuple(int(v) for v in c) for c in cells]
    blocked = occ.view(np.uint8)
    want = drop_redundant(blocked, pts)
    for _ in range(passes):
        want = drop_redundant(blocked, densify(blocked, want, spacing))
    got = smooth_path(blocked, pts, spacing, passes)
    assert got == want
    for p, q in zip(got[:-1], got[1:], strict=True):
        assert line_free(blocked, p, q)


def test_plan_at_radius_zero_reports_exact_clearance_without_the_edt():
    occ = random_boxes(np.random.default_rng(9))
    grid = GridMap(occ)
    field = inflate(grid)
    r = MidpointPlanner().plan(grid, (1, 1), (298, 298), field=field)
    assert r.found
    if NATIVE:  # the compiled query never needs the full EDT (the fallback reads it)
        assert not field.has_exact_distance
    assert r.min_clearance == pytest.approx(path_clearance(exact_field(occ), r.waypoints),
                                            rel=1e-6)


def _block_extension(monkeypatch):
    for mod in (potential, midpoint, threshold, lines):
        monkeypatch.setattr(mod, "_native", None)


def test_planner_without_extension_matches_astar_and_clearance(monkeypatch):
    _block_extension(monkeypatch)
    rng = np.random.default_rng(4)
    for trial in range(6):
        occ = rng.random((40, 46)) < 0.2 + 0.03 * trial
        free = np.argwhere(~occ)
        i, j = rng.choice(len(free), 2, replace=False)
        s, g = tuple(free[i][::-1].tolist()), tuple(free[j][::-1].tolist())
        grid = GridMap(occ)
        for radius in (0.0, 1.0):
            field = inflate(grid, radius)
            r = MidpointPlanner(coarse_factor=2 if trial % 2 else 1).plan(grid, s, g, field=field)
            a = AStarPlanner().plan(grid, s, g, field=field)
            assert r.found == a.found
            if r.found:
                w = r.waypoints.astype(int)
                for p, q in zip(w[:-1], w[1:], strict=True):
                    assert line_free(field.blocked, tuple(p), tuple(q))
                assert r.min_clearance == pytest.approx(
                    path_clearance(exact_field(occ), r.waypoints), rel=1e-6)


@needs_native
def test_lazy_tiles_equal_the_capped_whole_map_chamfer():
    rng = np.random.default_rng(8)
    occ = np.zeros((150, 201), bool)  # not a multiple of the 64-cell tile
    occ[rng.integers(0, 150, 12), rng.integers(0, 201, 12)] = True  # sparse: D reaches the cap
    f = inflate(occ)
    assert f.approximate and f.cap_cells == potential.DISTANCE_CAP_CELLS
    assert not f._tiles.any()
    want = np.minimum(chamfer_distance(occ), np.float32(f.cap_cells))
    assert want.max() == f.cap_cells
    # a search computes only the tiles it reads, with the whole-map values
    res = threshold.midpoint_search(f, (3, 3), (40, 30), g=50.0)
    t = f._tiles.astype(bool)
    assert t.any() and not t.all()
    cells = np.kron(t, np.ones((64, 64), bool))[:150, :201]
    np.testing.assert_array_equal(f._pd[cells], want[cells])
    np.testing.assert_array_equal(f.potential_distance, want)  # fills the rest
    # the same search on a field given the whole capped D gives the same answer
    full = InflatedMap(occ, occ, None, None, 0.0, potential_distance=want)
    ref = threshold.midpoint_search(full, (3, 3), (40, 30), g=50.0)
    assert (res.found, res.midpoint, res.threshold) == (ref.found, ref.midpoint, ref.threshold)


def test_lazy_field_plans_like_the_precomputed_field(monkeypatch):
    rng = np.random.default_rng(12)
    occ = rng.random((180, 170)) < 0.08
    occ[60:120, 80:84] = True
    occ[:2, :2] = occ[-2:, -2:] = False
    grid = GridMap(occ)
    want = np.minimum(chamfer_distance(occ), np.float32(potential.DISTANCE_CAP_CELLS))
    full = InflatedMap(occ, occ, None, None, 0.0, potential_distance=want)
    planner = MidpointPlanner(coarse_factor=1)
    a = planner.plan(grid, (0, 0), (169, 179))
    b = planner.plan(grid, (0, 0), (169, 179), field=full)
    assert a.found and b.found
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    assert a.min_clearance == b.min_clearance
    _block_extension(monkeypatch)  # the NumPy path computes the same capped field
    c = inflate(occ)
    np.testing.assert_array_equal(c.potential_distance, want)


def test_straight_line_and_empty_map_clearance_without_the_edt():
    occ = np.zeros((50, 70), bool)
    f = inflate(occ)
    r = MidpointPlanner().plan(GridMap(occ), (2, 3), (60, 40), field=f)
    assert r.found and r.n_midpoints == 0 and np.isinf(r.min_clearance)
    occ[45, 5] = True
    f = inflate(occ)
    r = MidpointPlanner().plan(GridMap(occ), (2, 3), (60, 40), field=f)
    assert r.min_clearance == pytest.approx(path_clearance(exact_field(occ), r.waypoints))
    assert f.has_exact_distance is not NATIVE


@needs_native
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), density=st.floats(0.0, 0.45))
def test_astar57_is_the_5_7_optimum_and_bounds_the_octile_cost(seed, density):
    rng = np.random.default_rng(seed)
    occ = rng.random((17, 21)) < density
    occ[0, 0] = occ[16, 20] = False
    cells, cost = astar_cells(occ, (0, 0), (20, 16))
    c57 = potential._native.astar57(occ.view(np.uint8), 17, 21, 0, 0, 20, 16)
    if cells is None:
        assert c57 == -1.0
        return
    # 7/5 < sqrt(2) < 7/5 x 1.0102: a lower bound within 1 % of the octile optimum
    assert cost * 1.4 / math.sqrt(2) - 1e-9 <= c57 <= cost + 1e-9
    # and exactly the 5/7 optimum: Dijkstra with those integer weights
    rows, cols = occ.shape
    dist = {(0, 0): 0}
    heap = [(0, (0, 0))]
    while heap:
        d, (x, y) = heapq.heappop(heap)
        if d > dist[(x, y)]:
            continue
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                nx, ny = x + dx, y + dy
                if not (dx or dy) or not (0 <= nx < cols and 0 <= ny < rows) or occ[ny, nx]:
                    continue
                if dx and dy and (occ[y, nx] or occ[ny, x]):
                    continue
                nd = d + (7 if dx and dy else 5)
                if nd < dist.get((nx, ny), 1 << 30):
                    dist[(nx, ny)] = nd
                    heapq.heappush(heap, (nd, (nx, ny)))
    assert c57 == pytest.approx(dist[(20, 16)] / 5)


def test_detour_check_shortcut_gives_the_bound_decision():
    rng = np.random.default_rng(3)
    occ = rng.random((96, 96)) < 0.25
    occ[:2, :2] = occ[-2:, -2:] = False
    field = inflate(occ)
    for s in (2, 4, 8):
        planner = MidpointPlanner()
        bound = planner._detour_bound_uncached(field, (0, 0), (95, 95), s)
        for length in np.linspace(0.5, 2.0, 31) * bound:
            for k in (1.0, 1.3):
                assert planner._too_long(field, (0, 0), (95, 95), s, length, k) == \
                    (length > k * bound)
