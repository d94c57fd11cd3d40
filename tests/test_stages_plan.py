"""The plan stage's replanning triggers do what docs/config.md says (nav.replan)."""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.nav.astar import AStarPlanner
from apfnav.nav.costmap import Costmap
from apfnav.nav.costmap_planner import CostmapPlanner, CostmapPlannerParams
from apfnav.nav.grid import GridMap
from apfnav.nav.planner import polyline_length

from apfnav.stages.plan import MIN_REPLAN_S, PlanStage, ReplanPolicy

RES = 0.1
START = np.array([0.5, 1.5])
GOAL = np.array([3.5, 1.5])


def _hall() -> GridMap:
    """4 m x 3 m, a wall at x = 2 m with a near door (y 1.2-1.8 m, on the straight
    line) and a far door (y 2.3-2.9 m)."""
    occ = np.zeros((30, 40), dtype=bool)
    grid = GridMap(occ, RES, (0.0, 0.0))
    for y in np.arange(0.05, 3.0, RES):
        if 1.2 < y < 1.8 or 2.3 < y < 2.9:
            continue
        c, r = grid.world_to_cell(np.array([2.05, y]))
        occ[r, c] = True
    return GridMap(occ, RES, (0.0, 0.0))


def _door_points() -> np.ndarray:
    return np.array([[2.05, y] for y in np.arange(1.25, 1.8, 0.05)])


def _stage(policy: ReplanPolicy) -> tuple[PlanStage, Costmap]:
    costmap = Costmap.like(_hall(), known=True)
    for _ in range(3):  # a sensed obstacle closes the near door
        costmap.update(_door_points(), START)
    planner = CostmapPlanner(AStarPlanner(), costmap, CostmapPlannerParams(inflation_m=0.15))
    return PlanStage(planner, costmap, policy), costmap


def _through_near_door(wp: np.ndarray) -> bool:
    return bool(np.all(np.abs(wp[:, 1] - 1.5) < 0.35))


@pytest.mark.parametrize("on_map_change", [True, False])
def test_map_change_replans_onto_a_shorter_path(on_map_change):
    stage, costmap = _stage(ReplanPolicy(on_blocked=True, on_map_change=on_map_change,
                                         rate_hz=0.0))
    plan = stage.run(0.0, START, GOAL)
    assert plan.found and not _through_near_door(plan.waypoints_m)
    long_path = polyline_length(plan.waypoints_m)
    v0 = costmap.version
    beyond = np.array([[2.6, y] for y in np.arange(1.3, 1.75, 0.05)])
    for _ in range(12):  # the door is seen open: rays through it clear it
        costmap.clear_rays(beyond, START)
    assert costmap.version != v0 and not costmap.occupied[15, 20]
    plan = stage.run(1.0, START, GOAL)
    if on_map_change:
        assert _through_near_door(plan.waypoints_m)
        assert polyline_length(plan.waypoints_m) < 0.9 * long_path
        assert plan.triggers.get("map_change") == 1
    else:
        assert not _through_near_door(plan.waypoints_m)
        assert plan.plans == 1


@pytest.mark.parametrize("on_blocked", [True, False])
def test_blocked_path_forces_a_replan(on_blocked):
    stage, costmap = _stage(ReplanPolicy(on_blocked=on_blocked, on_map_change=False,
                                         rate_hz=0.0))
    plan = stage.run(0.0, START, GOAL)
    first = plan.waypoints_m.copy()
    assert plan.found
    # a box appears on the path just before the far door
    door_y = float(np.max(first[:, 1]))
    box = np.array([[x, door_y + dy] for x in np.arange(1.6, 1.95, 0.05)
                    for dy in (-0.1, -0.05, 0.0, 0.05, 0.1)])
    for _ in range(3):
        costmap.update(box, START)
    assert stage.planner.path_blocked(plan.waypoints_m, plan.index, START)
    plan = stage.run(1.0, START, GOAL)
    if on_blocked:
        assert plan.triggers.get("blocked") == 1 and plan.plans == 2
        assert not stage.planner.path_blocked(plan.waypoints_m, plan.index, START) \
            or not plan.found
    else:
        assert plan.plans == 1
        np.testing.assert_array_equal(plan.waypoints_m, first)


def test_map_triggers_wait_min_replan_interval():
    stage, costmap = _stage(ReplanPolicy(on_blocked=True, on_map_change=True, rate_hz=0.0))
    stage.run(0.0, START, GOAL)
    costmap.update(np.array([[1.0, 0.5]]), START)
    costmap.update(np.array([[1.0, 0.5]]), START)
    plan = stage.run(0.5 * MIN_REPLAN_S, START, GOAL)
    assert plan.plans == 1
    plan = stage.run(MIN_REPLAN_S, START, GOAL)
    assert plan.plans == 2


def test_work_budget_is_deterministic_and_counts_searches():
    """The 'work' clock cuts the anytime plan after the same number of threshold
    searches however loaded the machine is; a large budget finishes the plan."""
    from apfnav.nav.costmap_planner import SEARCH_MS, plan_within_budget
    from apfnav.nav.midpoint import MidpointPlanner
    from apfnav.nav.potential import inflate
    from apfnav.nav.synthetic import random_boxes

    occ = random_boxes(np.random.default_rng(5))
    grid = GridMap(occ)
    field = inflate(grid)
    cut = [plan_within_budget(MidpointPlanner(), grid, (1, 1), (298, 298), field,
                              budget_s=0.5 * SEARCH_MS * 1e-3) for _ in range(3)]
    assert all(r.found and not r.complete for r in cut)
    assert len({r.n_threshold_searches for r in cut}) == 1
    assert len({tuple(map(tuple, r.waypoints)) for r in cut}) == 1
    full = plan_within_budget(MidpointPlanner(), grid, (1, 1), (298, 298), field, budget_s=10.0)
    assert full.found and full.complete
