"""The midpoint planner on the map classes of benchmarks/planner.py (issue 17).

Known answers: the octile optimum (our A*) and Theta*'s any-angle length bound
the path length; the planner finds a path exactly when A* does; the one-call
compiled query, the step-by-step (anytime) query and the previous recursion
("cluster") agree within the stated bound.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.nav import potential, threshold
from apfnav.nav.astar import astar_cells
from apfnav.nav.grid import GridMap
from apfnav.nav.lines import line_free
from apfnav.nav.midpoint import LENGTH_BOUND, MidpointPlanner
from apfnav.nav.potential import inflate
from apfnav.nav.threshold import SearchWorkspace, midpoint_search
from testkit import load_benchmark

NATIVE = potential._native is not None
needs_native = pytest.mark.skipif(not NATIVE, reason="compiled kernels not built")

bench = load_benchmark("planner")

SIZE = 64


def class_cases(radius: int, per_bucket: int = 1, seed: int = 3):
    rng = np.random.default_rng(seed)
    for name, fn in bench.CLASSES.items():
        occ = fn(SIZE, rng, radius)
        field = inflate(occ, float(radius))
        if field.blocked.all():
            continue
        yield name, occ, field, bench.bucket_queries(field.blocked, rng, per_bucket)


def assert_valid(field, res, s, g):
    w = res.waypoints.astype(int)
    assert tuple(w[0]) == s and tuple(w[-1]) == g
    for p, q in zip(w[:-1], w[1:], strict=True):
        assert line_free(field.blocked, tuple(p), tuple(q)), (p, q)


@pytest.mark.parametrize("radius", [0, 2, 4])
def test_length_within_the_bound_of_the_octile_optimum_on_every_class(radius):
    planner = MidpointPlanner()
    n_paths = 0
    for name, occ, field, queries in class_cases(radius):
        grid = GridMap(occ)
        for s, g, _ in queries:
            cells, opt = astar_cells(field.blocked_u8, s, g)
            r = planner.plan(grid, s, g, field=field)
            assert r.found == (cells is not None), (name, s, g)
            if r.found:
                n_paths += 1
                assert_valid(field, r, s, g)
                assert r.length <= LENGTH_BOUND * opt + 1e-9, (name, s, g, r.length / opt)
                assert r.length >= math.dist(s, g) - 1e-9
    assert n_paths >= 20


@needs_native
@pytest.mark.parametrize("radius", [0, 2])
def test_one_call_query_equals_the_step_by_step_query_and_the_previous_recursion(radius):
    """The fixed-cost path (``plan`` with a field: one compiled call) gives exactly
    the waypoints of the anytime path (``iter_plan``: the same operations step by
    step); the previous recursion (children inside the whole parent cluster) finds
    a path on the same queries, and the new paths are never much longer."""
    new, old = MidpointPlanner(), MidpointPlanner(refine="cluster")
    for name, occ, field, queries in class_cases(radius, seed=5):
        grid = GridMap(occ)
        for s, g, _ in queries:
            a = new.plan(grid, s, g, field=field)
            steps = list(new.iter_plan(grid, s, g, field=field))
            b = steps[-1]
            assert b.complete and a.found == b.found
            np.testing.assert_array_equal(a.waypoints, b.waypoints)
            assert all(not p.complete for p in steps[:-1])
            assert [len(p.midpoints) for p in steps[:-1]] == list(range(1, len(steps)))
            c = old.plan(grid, s, g, field=field)
            assert c.found == a.found, (name, s, g)
            if a.found:
                assert_valid(field, c, s, g)
                assert a.length <= LENGTH_BOUND * c.length + 1e-9, (name, s, g)


@needs_native
def test_maze_is_flooded_once_per_pair_not_once_per_level(monkeypatch):
    """On a maze the tree refinement runs one flood for the start-goal pair (one
    threshold search counted, as the session's work clock charges them); the
    midpoints along the corridor come from the recursion along its route."""
    rng = np.random.default_rng(0)
    occ = bench.maze_class(121, rng, 1, 0)
    field = inflate(occ)
    free = np.argwhere(~occ)
    s, g = tuple(free[0][::-1].tolist()), tuple(free[-1][::-1].tolist())
    ws_calls = []
    planner = MidpointPlanner()
    orig = threshold._native.flood

    def counting(*args):
        ws_calls.append(1)
        return orig(*args)

    res = planner.plan(GridMap(occ), s, g, field=field)
    # the anytime path goes through midpoint_search: count its floods
    monkeypatch.setattr(threshold._native, "flood", counting)
    last = list(planner.iter_plan(GridMap(occ), s, g, field=field))[-1]
    monkeypatch.undo()
    _, opt = astar_cells(field.blocked_u8, s, g)
    assert res.found and last.found and len(ws_calls) == 1
    assert res.n_threshold_searches == 1 and last.n_threshold_searches == 1
    assert len(res.midpoints) > 10  # many corridor turns, each a midpoint
    assert res.length <= LENGTH_BOUND * opt


@needs_native
@pytest.mark.parametrize("seed", range(4))
def test_theta_star_lies_between_euclid_and_the_octile_optimum(seed):
    rng = np.random.default_rng(seed)
    occ = rng.random((40, 50)) < 0.25
    occ[0, 0] = occ[-1, -1] = False
    s, g = (0, 0), (49, 39)
    blk = np.ascontiguousarray(occ, dtype=np.uint8)
    out = np.empty(2 * blk.size, np.int32)
    length, n = potential._native.theta_star(blk, 40, 50, *s, *g, out)
    cells, opt = astar_cells(occ, s, g)
    assert (length >= 0) == (cells is not None)
    if cells is not None:
        pts = out[:2 * n].reshape(n, 2)
        assert tuple(pts[0]) == s and tuple(pts[-1]) == g
        for p, q in zip(pts[:-1], pts[1:], strict=True):
            assert line_free(occ, tuple(p), tuple(q))
        assert math.dist(s, g) - 1e-9 <= length <= opt + 1e-9
        assert length == pytest.approx(float(np.hypot(*np.diff(pts, axis=0).T).sum()))
    empty = np.zeros((40, 50), np.uint8)
    length, n = potential._native.theta_star(empty, 40, 50, *s, *g, out)
    assert n == 2 and length == pytest.approx(math.dist(s, g))


@needs_native
@pytest.mark.parametrize("shortest", [False, True])
def test_search_route_is_a_valid_chain_whose_minimum_is_the_threshold(shortest):
    """The route read off a threshold search: an 8-connected chain a..b without
    corner cutting; the tree route holds the midpoint, and along either route the
    minimum of the pair's potential is the threshold t* (0.1 % bucket resolution)."""
    rng = np.random.default_rng(7)
    occ = bench.random_class(60, rng, 0.25, 0)
    occ[2, 2] = occ[57, 57] = False
    field = inflate(occ)
    a, b = (2, 2), (57, 57)
    if astar_cells(occ, a, b)[0] is None:
        pytest.skip("seed gives no path")
    ws = SearchWorkspace(field.shape)
    res = midpoint_search(field, a, b, g=10 * math.dist(a, b), workspace=ws, want_chain=True,
                          shortest_route=shortest)
    chain = [(int(c % 60), int(c // 60)) for c in res.chain]
    assert chain[0] == a and chain[-1] == b
    for (x0, y0), (x1, y1) in zip(chain[:-1], chain[1:], strict=True):
        assert max(abs(x1 - x0), abs(y1 - y0)) == 1 and not occ[y1, x1]
        if x1 != x0 and y1 != y0:
            assert not occ[y0, x1] and not occ[y1, x0]
    u = potential.potential(field, a, b, g=10 * math.dist(a, b))
    umin = min(u[y, x] for x, y in chain[1:-1])
    assert umin == pytest.approx(res.threshold, rel=2e-3)
    if not shortest:
        assert res.midpoint in chain and chain.index(res.midpoint) == res.chain_first


def test_planner_parameters_are_validated():
    with pytest.raises(ValueError, match="relax"):
        MidpointPlanner(relax=-0.1)
    with pytest.raises(ValueError, match="route"):
        MidpointPlanner(route="longest")
    with pytest.raises(ValueError, match="refine"):
        MidpointPlanner(refine="none")
