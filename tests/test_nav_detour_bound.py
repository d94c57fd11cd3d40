"""Without a prior map the midpoint plan keeps to the detour ellipse
(``CostmapPlannerParams.max_detour``, nav/costmap_planner.py): a hallway whose
wall has a 0.9 m door beside the robot and a wide opening 5 m further on, the goal
in the unexplored room beyond. The widest path goes by the far opening through
never-observed (unknown = free) space; with the bound the plan takes the door."""

from __future__ import annotations

import numpy as np
from apfnav.nav.costmap import Costmap
from apfnav.nav.costmap_planner import CostmapPlanner, CostmapPlannerParams
from apfnav.nav.midpoint import MidpointPlanner
from apfnav.nav.planner import polyline_length

RES = 0.05
START = np.array([1.0, 5.0])
GOAL = np.array([2.0, 2.9])


def _learned_hallway(known: bool = False) -> Costmap:
    """10 m x 8 m: the hallway's south wall (y = 4.45 m) seen, with a door at
    x 1.55-2.45 m and an opening at x 6.5-8.5 m; nothing else observed."""
    cm = Costmap((160, 200), RES, (0.0, 0.0))
    for x in np.arange(0.0, 10.0, RES / 2):
        if 1.55 < x < 2.45 or 6.5 < x < 8.5:
            continue
        c, r = cm.world_to_cell(np.array([x, 4.45]))
        cm.log_odds[r, c] = 3.0
    if known:
        cm.known = cm.log_odds > 1.0
    cm._refresh()
    return cm


def _plan(max_detour: float, known: bool = False) -> np.ndarray:
    cm = _learned_hallway(known)
    planner = CostmapPlanner(MidpointPlanner(g=1.0, gamma=1.0, relax=0.0), cm, CostmapPlannerParams(
        inflation_m=0.23, plan_budget_ms=1e6, max_detour=max_detour))
    res = planner.plan(START, GOAL)
    assert res.found and res.complete
    return np.asarray(res.waypoints_m)


def _shortest_m() -> float:
    """Robot to the door's middle, then to the goal (a lower bound of any path, m)."""
    door = np.array([2.0, 4.45])
    return float(np.linalg.norm(door - START) + np.linalg.norm(GOAL - door))


def test_the_unbounded_widest_path_detours_through_unexplored_space():
    wp = _plan(0.0)
    assert wp[:, 0].max() > 6.0                      # by the far opening
    assert polyline_length(wp) > 3.0 * _shortest_m()


def test_the_bound_takes_the_door():
    wp = _plan(1.5)
    assert wp[:, 0].max() < 2.6                      # through the door, no detour east
    assert polyline_length(wp) <= 1.5 * _shortest_m() + 0.2


def test_the_bound_is_off_with_a_prior_map():
    wp = _plan(1.5, known=True)                      # the paper's widest path, unchanged
    assert np.allclose(wp, _plan(0.0, known=True))
