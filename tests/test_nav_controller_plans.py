"""Both local controllers (APF, pure pursuit) follow real midpoint plans of every
bundled scenario and floor plan.

Kinematic unicycle (no physics), the known static map as the costmap, the
controller parameters from each config: every goal is reached and the robot
never touches a static obstacle of the ground-truth grid.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from apfnav.nav.controller import make_controller
from apfnav.nav.midpoint import MidpointPlanner
from scipy import ndimage

from apfnav.config import load_config

ROOT = Path(__file__).resolve().parents[1] / "configs"
# the bundled scenarios with both controllers; the (long) floor tours with the default one
CASES = [(p, k) for p in sorted(ROOT.glob("*.yaml")) for k in ("apf", "pure_pursuit")] + [
    (p, "pure_pursuit") for p in sorted((ROOT / "floors").glob("*.yaml"))]
DT = 1.0 / 30.0


@pytest.mark.parametrize("path, kind", CASES,
                         ids=[f"{p.parent.name}/{p.stem}-{k}" for p, k in CASES])
def test_follows_the_midpoint_plan_to_every_goal(path, kind):
    cfg = load_config(path)
    grid = cfg.static_grid()
    costmap = cfg.make_costmap(grid)
    clearance = ndimage.distance_transform_edt(~grid.occupied) * grid.resolution_m
    planner = MidpointPlanner(cfg.nav.g, cfg.nav.gamma)
    ctrl = make_controller(kind, cfg.controller_params())
    pose = np.array([*cfg.session.start.xy_m, cfg.session.start.yaw_rad])
    sense_m = cfg.robot.radius_m + cfg.nav.controller.influence_m
    t, worst = 0.0, math.inf
    for goal in cfg.goals:
        start_cell = tuple(int(v) for v in grid.world_to_cell(pose[:2]))
        goal_cell = tuple(int(v) for v in grid.world_to_cell(np.asarray(goal)))
        plan = planner.plan(grid, start_cell, goal_cell,
                            robot_radius_cells=cfg.inflation_m / grid.resolution_m)
        assert plan.found, plan.reason
        waypoints = np.asarray(plan.waypoints_m, float)
        waypoints[0], waypoints[-1] = pose[:2], goal
        while t < cfg.session.timeout_s and not ctrl.reached(pose, goal):
            obstacles = costmap.obstacle_points_near(pose[:2], sense_m)
            v, w = ctrl.command(pose, waypoints, obstacles, DT)
            pose = pose + [v * DT * math.cos(pose[2]), v * DT * math.sin(pose[2]), w * DT]
            t += DT
            col, row = grid.world_to_cell(pose[:2])
            worst = min(worst, clearance[row, col])
        assert ctrl.reached(pose, goal), f"goal {goal} not reached by t={t:.1f} s"
    # centre-to-centre clearance to the nearest obstacle cell, minus the robot radius
    # (the narrowest scenario, narrow_passage, measured 0.12 m)
    assert worst - cfg.robot.radius_m > 0.05
