"""The look stage holds its looks while the robot stands in a learned walker lane
(rule 5 of apfnav.nav.looking): the real stage, a real costmap and phantom set, and
a learned flow that either runs through the robot's position or lies 2 m away."""

from __future__ import annotations

import math

import numpy as np
from apfnav.nav.anticipation import AnticipationParams
from apfnav.nav.costmap import Costmap
from apfnav.nav.looking import LookParams, LookTarget
from apfnav.robot.odometry import Pose2D

from apfnav.stages.anticipate import AnticipateStage
from apfnav.stages.plan import PlanState
from apfnav.stages.types import Command, Perception, Tick

RES = 0.05


def stage_with_lane(lane_y_m: float, *, lane_hold: bool = True) -> tuple[AnticipateStage,
                                                                          Tick]:
    costmap = Costmap((100, 100), RES)
    grid = costmap.as_grid()
    flow = np.zeros(costmap.shape)
    row = int(grid.world_to_cell(np.array([0.0, lane_y_m]))[1])
    flow[row, :] = 1.0
    stage = AnticipateStage(costmap, AnticipationParams(), hfov_deg=57.0, range_min_m=0.8,
                            range_max_m=4.0, n_columns=64, lookahead_m=3.0,
                            robot_radius_m=0.2, flow=lambda: flow,
                            look=LookParams(lane_hold=lane_hold))
    tick = Tick(t_s=1.0, dt_s=1 / 30, pose=Pose2D(1.0, 2.0, 0.0), feedback=None)
    stage.observe(tick, Perception(t_s=1.0, sensor_xy_m=tick.xy,
                                   obstacle_points_m=np.zeros((0, 3)),
                                   floor_xy_m=np.zeros((0, 2))))
    plan = PlanState(waypoints_m=np.array([[1.0, 2.0], [4.5, 2.0]]), index=1, found=True)
    stage.run(tick, plan, 0.5)
    # a hazard on the left of the path, out of view (as find_look_target gives it)
    stage.target = LookTarget((2.0, 3.5), 1.0, math.atan2(1.5, 1.0))
    return stage, tick


def test_no_look_starts_while_the_robot_stands_in_a_learned_lane() -> None:
    stage, tick = stage_with_lane(2.0)
    assert stage.in_lane
    cmd = Command(0.4, 0.0, "controller")
    assert stage.look(tick, cmd, busy=False) == cmd
    assert stage.looker.stats.looks == 0 and stage.looker.stats.lane_holds == 1


def test_the_same_hazard_draws_a_look_outside_the_lane_or_with_the_rule_off() -> None:
    for lane_y, hold in ((4.0, True), (2.0, False)):
        stage, tick = stage_with_lane(lane_y, lane_hold=hold)
        assert not stage.in_lane
        out = stage.look(tick, Command(0.4, 0.0, "controller"), busy=False)
        assert out.source == "look" and out.v_m_s == 0.0 and out.omega_rad_s > 0
        assert stage.looker.stats.looks == 1 and stage.looker.stats.lane_holds == 0
