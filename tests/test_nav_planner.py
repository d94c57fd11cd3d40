"""Known answers and properties of the midpoint planner and its baselines."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest
from apfnav.nav import lines, potential, threshold
from apfnav.nav.apf import ClassicAPFPlanner
from apfnav.nav.astar import AStarPlanner, astar_cells
from apfnav.nav.grid import GridMap
from apfnav.nav.lines import line_free, line_min, supercover
from apfnav.nav.midpoint import MidpointPlanner
from apfnav.nav.planner import Planner
from apfnav.nav.potential import distance_transform, inflate
from apfnav.nav.synthetic import random_boxes
from apfnav.nav.threshold import midpoint_search
from hypothesis import given, settings
from hypothesis import strategies as st

NATIVE = potential._native is not None


def u_trap() -> np.ndarray:
    occ = np.zeros((40, 60), dtype=bool)
    occ[10:30, 35] = True
    occ[10, 20:36] = True
    occ[29, 20:36] = True
    return occ


def assert_valid_path(field, result, start, goal):
    w = result.waypoints.astype(int)
    assert tuple(w[0]) == start and tuple(w[-1]) == goal
    for p, q in zip(w[:-1], w[1:], strict=True):
        assert line_free(field.blocked, tuple(p), tuple(q)), (p, q)
    assert result.length >= math.dist(start, goal) - 1e-9


def test_planners_satisfy_protocol():
    for p in (MidpointPlanner(), AStarPlanner(), ClassicAPFPlanner()):
        assert isinstance(p, Planner)


def test_empty_map_gives_straight_line_and_no_midpoint():
    grid = GridMap(np.zeros((30, 50), bool), resolution_m=0.05, origin_m=(1.0, 2.0))
    r = MidpointPlanner().plan(grid, (3, 4), (45, 20))
    assert r.found and r.midpoints == [] and r.n_threshold_searches == 0
    np.testing.assert_array_equal(r.waypoints, [[3, 4], [45, 20]])
    assert r.length == pytest.approx(math.hypot(42, 16))
    assert r.length_m == pytest.approx(0.05 * math.hypot(42, 16))
    assert r.min_clearance == math.inf
    np.testing.assert_allclose(r.waypoints_m[0], [1.0 + 3.5 * 0.05, 2.0 + (30 - 4.5) * 0.05])


def test_wall_between_start_and_goal_is_bypassed():
    occ = np.zeros((30, 40), bool)
    occ[0:24, 20] = True  # wall from the top, opening at rows 24..29
    grid = GridMap(occ)
    r = MidpointPlanner().plan(grid, (10, 5), (30, 5))
    field = inflate(grid)
    assert r.found and len(r.midpoints) >= 1
    assert_valid_path(field, r, (10, 5), (30, 5))
    assert (r.waypoints[1:-1, 1] >= 23).any()  # goes round the wall's lower end
    opt = AStarPlanner().plan(grid, (10, 5), (30, 5))
    assert opt.length * 0.9 <= r.length <= opt.length * 1.15


def test_u_trap_classic_apf_fails_midpoint_succeeds():
    grid = GridMap(u_trap())
    start, goal = (28, 20), (50, 20)
    apf = ClassicAPFPlanner().plan(grid, start, goal)
    assert not apf.found and apf.reason in ("local minimum", "oscillation")
    r = MidpointPlanner().plan(grid, start, goal)
    assert r.found
    assert_valid_path(inflate(grid), r, start, goal)


def test_classic_apf_reaches_goal_in_open_space():
    grid = GridMap(np.zeros((30, 30), bool))
    r = ClassicAPFPlanner().plan(grid, (2, 3), (25, 20))
    assert r.found and tuple(r.waypoints[-1].astype(int)) == (25, 20)


@pytest.mark.parametrize("radius, passes", [(0.0, True), (2.4, True), (2.6, False)])
def test_gap_wider_than_robot_passes_narrower_does_not(radius, passes):
    occ = np.zeros((31, 40), bool)
    occ[:, 20] = True
    occ[13:18, 20] = False  # a 5-cell gap: a robot of diameter <= 5 cells fits
    grid = GridMap(occ)
    r = MidpointPlanner().plan(grid, (5, 15), (35, 15), robot_radius_cells=radius)
    a = AStarPlanner().plan(grid, (5, 15), (35, 15), robot_radius_cells=radius)
    assert r.found is passes and a.found is passes
    if passes:
        assert_valid_path(inflate(grid, radius), r, (5, 15), (35, 15))
        assert r.min_clearance >= radius + 0.5 - 1e-6
    else:
        assert r.reason == "start and goal are not connected"
        assert r.waypoints.shape == (0, 2)


def test_goal_beside_a_wall_is_reached():
    occ = np.zeros((20, 30), bool)
    occ[5:15, 15] = True
    occ[14, 15:25] = True
    grid = GridMap(occ)
    goal = (16, 13)  # in the corner of the L, touching both walls
    r = MidpointPlanner().plan(grid, (5, 10), goal)
    assert r.found and tuple(r.waypoints[-1].astype(int)) == goal
    assert_valid_path(inflate(grid), r, (5, 10), goal)


def test_blocked_endpoint_is_a_result_and_outside_is_an_error():
    occ = np.zeros((10, 10), bool)
    occ[5, 5] = True
    grid = GridMap(occ)
    r = MidpointPlanner().plan(grid, (5, 5), (1, 1))
    assert not r.found and "obstacle" in r.reason
    r = MidpointPlanner().plan(grid, (5, 6), (1, 1), robot_radius_cells=1.0)
    assert not r.found and "radius" in r.reason
    with pytest.raises(ValueError, match="goal"):
        MidpointPlanner().plan(grid, (1, 1), (10, 3))


def test_anytime_first_yield_gives_first_midpoint_and_last_is_final():
    grid = GridMap(u_trap())
    steps = list(MidpointPlanner().iter_plan(grid, (28, 20), (50, 20)))
    first, last = steps[0], steps[-1]
    assert not first.complete and len(first.midpoints) == 1
    np.testing.assert_array_equal(first.waypoints[1], first.midpoints[0])
    assert last.complete and last.found
    full = MidpointPlanner().plan(grid, (28, 20), (50, 20))
    np.testing.assert_array_equal(last.waypoints, full.waypoints)
    assert [len(s.midpoints) for s in steps[:-1]] == list(range(1, len(steps)))


def test_allowed_mask_confines_the_plan():
    occ = np.zeros((30, 40), bool)
    occ[8:22, 20] = True
    grid = GridMap(occ)
    allowed = np.ones_like(occ)
    allowed[:8, :] = False  # forbid going over the top of the wall
    r = MidpointPlanner().plan(grid, (10, 15), (30, 15), allowed=allowed)
    assert r.found and (r.waypoints[:, 1] >= 22).any()
    assert_valid_path(inflate(grid).restrict(allowed), r, (10, 15), (30, 15))
    allowed[22:, :] = False  # and the bottom: no way round
    assert not MidpointPlanner().plan(grid, (10, 15), (30, 15), allowed=allowed).found


def test_coarse_to_fine_on_a_large_map_matches_fine_only():
    rng = np.random.default_rng(11)
    occ = np.zeros((300, 300), bool)
    for _ in range(60):
        x, y = rng.integers(0, 290, 2)
        w, h = rng.integers(3, 30, 2)
        occ[y:y + h, x:x + w] = True
    occ[:5, :5] = occ[-5:, -5:] = False
    occ[150, :] = True
    occ[150, 101:103] = False  # a 2-cell door: closed on any coarse grid
    grid = GridMap(occ)
    field = inflate(grid)
    coarse = MidpointPlanner().plan(grid, (1, 1), (298, 298), field=field)
    fine = MidpointPlanner(coarse_factor=1).plan(grid, (1, 1), (298, 298), field=field)
    opt = AStarPlanner().plan(grid, (1, 1), (298, 298), field=field)
    assert coarse.found and fine.found and opt.found
    for r in (coarse, fine):
        assert_valid_path(field, r, (1, 1), (298, 298))
        assert r.length <= 1.2 * opt.length
    assert any(149 <= y <= 151 and 100 <= x <= 103 for x, y in coarse.waypoints)


def test_precomputed_field_gives_the_same_plan():
    grid = GridMap(u_trap())
    field = inflate(grid, 1.5)
    a = MidpointPlanner().plan(grid, (28, 20), (50, 20), robot_radius_cells=1.5)
    b = MidpointPlanner().plan(grid, (28, 20), (50, 20), field=field)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)


# --- threshold search: the max-min (widest path) property -------------------------

def _connected(mask: np.ndarray, blocked: np.ndarray, a, b, diagonal: bool = True) -> bool:
    """BFS over 8-neighbours without corner cutting (4-neighbours if not diagonal),
    restricted to mask."""
    rows, cols = mask.shape
    seen = np.zeros_like(mask)
    seen[a[1], a[0]] = True
    dq = deque([a])
    while dq:
        x, y = dq.popleft()
        if (x, y) == b:
            return True
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                nx, ny = x + dx, y + dy
                if (dx or dy) and 0 <= nx < cols and 0 <= ny < rows and mask[ny, nx] \
                        and not seen[ny, nx]:
                    if dx and dy and (not diagonal or blocked[y, nx] or blocked[ny, x]):
                        continue
                    seen[ny, nx] = True
                    dq.append((nx, ny))
    return False


@pytest.mark.parametrize("seed", range(6))
def test_threshold_is_the_widest_path_value(seed):
    rng = np.random.default_rng(seed)
    occ = rng.random((24, 24)) < 0.25
    a, b = (1, 1), (22, 22)
    occ[a[1], a[0]] = occ[b[1], b[0]] = False
    field = inflate(occ)
    res = midpoint_search(field, a, b, g=30.0, gamma=1.0)
    u = potential.potential(field, a, b, g=30.0, gamma=1.0)
    reach = _connected(~field.blocked, field.blocked, a, b)
    assert res.found is reach
    if not reach or res.midpoint is None:
        return
    t = res.threshold
    mx, my = res.midpoint
    assert u[my, mx] == pytest.approx(t, rel=1e-5)
    # {U >= t*} connects a and b; slightly above t* (beyond one queue bucket) it does not
    # (the NumPy fallback labels 4-connected components)
    assert _connected(u >= t - 1e-6 * abs(t), field.blocked, a, b, diagonal=NATIVE)
    eps = 4e-3 * abs(t) + 1e-9 if NATIVE else 1e-9
    assert not _connected(u > t + eps, field.blocked, a, b, diagonal=NATIVE)


def test_fallback_threshold_search_agrees(monkeypatch):
    rng = np.random.default_rng(7)
    occ = rng.random((30, 30)) < 0.2
    a, b = (0, 0), (29, 29)
    occ[0, 0] = occ[29, 29] = False
    field = inflate(occ)
    nat = midpoint_search(field, a, b, g=40.0)
    monkeypatch.setattr(threshold, "_native", None)
    fb = midpoint_search(field, a, b, g=40.0)
    assert fb.found == nat.found
    if fb.found:  # 4- vs 8-connectivity and bucket rounding may move t* slightly
        assert fb.threshold == pytest.approx(nat.threshold, rel=0.05, abs=0.05)


def test_fallback_planner_end_to_end(monkeypatch):
    monkeypatch.setattr(threshold, "_native", None)
    monkeypatch.setattr(lines, "_native", None)
    grid = GridMap(u_trap())
    r = MidpointPlanner().plan(grid, (28, 20), (50, 20))
    assert r.found
    assert_valid_path(inflate(grid), r, (28, 20), (50, 20))


# --- kernels: native vs reference --------------------------------------------------

@pytest.mark.skipif(not NATIVE, reason="compiled kernels not built")
def test_native_edt_equals_scipy():
    rng = np.random.default_rng(3)
    for shape, p in (((37, 53), 0.2), ((64, 9), 0.02), ((1, 17), 0.3)):
        occ = rng.random(shape) < p
        occ.flat[0] = True
        np.testing.assert_allclose(distance_transform(occ, use_native=True),
                                   distance_transform(occ, use_native=False), atol=1e-5)
    assert np.isinf(distance_transform(np.zeros((4, 5), bool), use_native=True)).all()


def _touches(cell, p, q) -> bool:
    """Exact test: does the closed unit square of ``cell`` meet segment p-q (centres)?"""
    from fractions import Fraction as F

    cx, cy = cell
    lo_x, hi_x, lo_y, hi_y = F(2 * cx - 1, 2), F(2 * cx + 1, 2), F(2 * cy - 1, 2), F(2 * cy + 1, 2)
    t0, t1 = F(0), F(1)
    for s, d, lo, hi in ((p[0], q[0] - p[0], lo_x, hi_x), (p[1], q[1] - p[1], lo_y, hi_y)):
        if d == 0:
            if not lo <= s <= hi:
                return False
            continue
        a, b = (lo - s) / d, (hi - s) / d
        a, b = min(a, b), max(a, b)
        t0, t1 = max(t0, a), min(t1, b)
    return t0 <= t1


@settings(max_examples=60, deadline=None)
@given(st.tuples(st.integers(0, 12), st.integers(0, 12)),
       st.tuples(st.integers(0, 12), st.integers(0, 12)))
def test_supercover_is_exactly_the_touched_cells(p, q):
    cells = {tuple(c) for c in supercover(p, q).tolist()}
    truth = {(x, y) for x in range(13) for y in range(13) if _touches((x, y), p, q)}
    assert cells == truth
    blocked = np.zeros((13, 13), np.uint8)
    for c in truth:  # blocking any one touched cell blocks the line, natively too
        blocked[c[1], c[0]] = 1
        assert line_min(blocked, p, q) == -1.0
        assert line_min(blocked, p, q, use_native=False) == -1.0
        blocked[c[1], c[0]] = 0
    assert line_min(blocked, p, q) == 0.0


# --- properties on random maps vs A* ------------------------------------------------

@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), size=st.integers(8, 40),
       density=st.floats(0.0, 0.45), radius=st.sampled_from([0.0, 0.0, 1.0]),
       coarse=st.sampled_from([1, 2, 4]))
def test_midpoint_finds_a_path_exactly_when_astar_does(seed, size, density, radius, coarse):
    rng = np.random.default_rng(seed)
    occ = rng.random((size, size + 3)) < density
    free = np.argwhere(~occ)
    if len(free) < 2:
        return
    i, j = rng.choice(len(free), 2, replace=False)
    start, goal = tuple(free[i][::-1].tolist()), tuple(free[j][::-1].tolist())
    grid = GridMap(occ)
    field = inflate(grid, radius)
    r = MidpointPlanner(coarse_factor=coarse).plan(grid, start, goal, field=field)
    a = AStarPlanner().plan(grid, start, goal, field=field)
    assert r.found == a.found
    if r.found:
        assert_valid_path(field, r, start, goal)
        assert r.min_clearance >= radius + 0.5 - 1e-6 or radius == 0.0
        # each free supercover segment holds a 4-connected cell path of length
        # |dx| + |dy| <= sqrt(2) * Euclid, so the 8-connected optimum is <= sqrt(2) x ours
        assert r.length >= a.length / math.sqrt(2) - 1e-6


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), density=st.floats(0.0, 0.4))
def test_native_astar_equals_python_astar(seed, density):
    rng = np.random.default_rng(seed)
    occ = rng.random((15, 18)) < density
    occ[0, 0] = occ[14, 17] = False
    c1, cost1 = astar_cells(occ, (0, 0), (17, 14))
    c2, cost2 = astar_cells(occ, (0, 0), (17, 14), use_native=False)
    assert (c1 is None) == (c2 is None)
    if c1 is not None:
        assert cost1 == pytest.approx(cost2)
        steps = np.abs(np.diff(c1, axis=0))
        assert steps.max() <= 1 and (steps.sum(axis=1) >= 1).all()
        assert cost1 == pytest.approx(float(np.hypot(*np.diff(c1, axis=0).T).sum()))


@pytest.mark.skipif(not NATIVE, reason="compiled kernels not built")
def test_child_search_stays_inside_parent_cluster():
    grid = GridMap(u_trap())
    field = inflate(grid)
    ws = threshold.SearchWorkspace(field.shape)
    parent = midpoint_search(field, (28, 20), (50, 20), g=20.0, workspace=ws)
    m = parent.midpoint
    child = midpoint_search(field, (28, 20), m, g=10.0, within=parent.search_id, workspace=ws)
    assert child.found
    assert set(child.visited.tolist()) <= set(parent.visited.tolist())
    # the same search unrestricted may leave the parent's cluster, never the reverse
    free = midpoint_search(field, (28, 20), m, g=10.0, workspace=ws)
    assert free.found and free.n_visited >= child.n_visited


def test_anytime_with_coarse_stage_reports_fine_cells():
    occ = random_boxes(np.random.default_rng(5))
    grid = GridMap(occ)
    planner = MidpointPlanner()
    steps = list(planner.iter_plan(grid, (1, 1), (298, 298)))
    assert planner.last_coarse_factor == 2
    for s in steps[:-1]:
        assert not s.complete
        assert tuple(s.waypoints[0]) == (1, 1) and tuple(s.waypoints[-1]) == (298, 298)
        assert ((s.waypoints >= 0) & (s.waypoints < 300)).all()
    final = planner.plan(grid, (1, 1), (298, 298))
    np.testing.assert_array_equal(steps[-1].waypoints, final.waypoints)
    assert_valid_path(inflate(grid), final, (1, 1), (298, 298))


def test_astar_guard_stays_inside_the_parent_cluster():
    """The recursion's A* guard joins a pair inside the region it is given: here the
    parent's cluster excludes the short opening, so the chain takes the long one."""
    from types import SimpleNamespace

    from apfnav.nav.midpoint import _astar_chain
    from apfnav.nav.potential import inflate

    occ = np.zeros((9, 11), dtype=bool)
    occ[:, 5] = True
    occ[3, 5] = False          # short opening, beside the straight line
    occ[8, 5] = False          # long way round
    field = inflate(occ, 0.0)
    region = ~occ
    region[3, 5] = False       # the parent's cluster does not hold the short opening
    parent = SimpleNamespace(search_id=None, visited=np.flatnonzero(region))
    chain = _astar_chain(field, (1, 4), (9, 4), parent)
    assert chain, "a path exists inside the region"
    assert all(region[r, c] for c, r in chain)
    assert (5, 8) in chain
    # without a parent the guard may use every free cell: the short opening
    assert (5, 3) in _astar_chain(field, (1, 4), (9, 4), None)
