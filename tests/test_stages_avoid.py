"""The avoid stage hands the predictor's conflict window to avoidance (issue 15: the
window was never filled in the session, so the branch of :func:`decide` that uses it
ran only in unit tests). That the predictors fill it is tested in
tests/test_tracking_predictors.py."""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.nav.avoidance import AvoidanceParams, MoverIntrusion, mover_window
from apfnav.tracking.collision import CollisionPrediction
from apfnav.tracking.markov import MarkovPredictor
from apfnav.tracking.tracker import Track

from apfnav.stages.avoid import AvoidStage, PredictionQuery

QUERY = PredictionQuery(step_s=0.1, horizon_s=6.0, probability=0.2, robot_radius_m=0.18,
                        cruise_m_s=0.5)


def stage(predictor) -> AvoidStage:
    return AvoidStage(predictor, planner=None, params=AvoidanceParams(), query=QUERY)


def test_the_predictors_window_reaches_the_intrusion_unchanged():
    tr = Track(id=7, x=np.array([-2.0, 0.6, 0.0, 0.0]), P=np.eye(4) * 1e-3, confirmed=True,
               radius_m=0.3)
    p = CollisionPrediction(time_s=3.0, point_m=np.array([0.0, 0.0]), track_id=7,
                            probability=0.4, window_s=(2.5, 3.6))
    c = stage(MarkovPredictor((-5.0, -5.0, 5.0, 5.0)))._collision(p, [tr])
    assert isinstance(c, MoverIntrusion)
    assert c.window_s == (2.5, 3.6) and c.probability == pytest.approx(0.4)
    assert c.mover_radius_m == pytest.approx(0.3) and c.mover_velocity_m_s == (0.6, 0.0)
    # avoidance then uses the predictor's window, not the one derived from the velocity
    assert mover_window(c, 0.5) == (2.5, 3.6)



def test_a_yield_moves_its_refuge_out_of_a_second_walkers_lane() -> None:
    """The robot yields to walker 1 (head-on) and waits at its refuge; walker 2 comes
    down the side of the hall where that refuge lies: the refuge moves out of both
    lanes (the real stage, a real inflated costmap of a 4 m hall)."""
    from apfnav.nav.costmap import Costmap
    from apfnav.nav.costmap_planner import CostmapPlanner, CostmapPlannerParams
    from apfnav.nav.registry import make_planner
    from apfnav.nav.yielding import YieldParams, lane_distance

    from apfnav.stages.avoid import _Yield
    from apfnav.stages.plan import PlanState

    res = 0.05
    occ = np.zeros((84, 200), bool)
    occ[:2, :] = True
    occ[-2:, :] = True
    costmap = Costmap(occ.shape, res, (0.0, -0.1), known=occ)
    planner = CostmapPlanner(make_planner("midpoint"), costmap,
                             CostmapPlannerParams(inflation_m=0.23))
    avoid = AvoidStage(MarkovPredictor((0.0, -0.1, 10.0, 4.1)), planner=planner,
                       params=AvoidanceParams(), query=QUERY)
    robot = np.array([3.0, 1.9])
    w1 = Track(id=1, x=np.array([6.0, -1.0, 1.9, 0.0]), P=np.eye(4) * 1e-3, confirmed=True,
               radius_m=0.25)
    R = 0.18 + 0.25 + AvoidanceParams().clearance_m
    # the refuge chosen against walker 1 alone lies above its lane
    above = np.array([3.0, 1.9 + R + YieldParams().margin_m + 0.05])
    avoid._yield = _Yield(above.copy(), 1, 10.0)
    plan = PlanState(waypoints_m=np.array([robot, [9.0, 1.9]]), found=True)
    # walker 2 comes down the upper half, its lane over that refuge (x = [x, vx, y, vy])
    w2 = Track(id=2, x=np.array([7.0, -0.8, 2.9, 0.0]), P=np.eye(4) * 1e-3, confirmed=True,
               radius_m=0.25)
    assert avoid._yield_step(1.0, robot, plan, [w1, w2])
    q = avoid._yield.target_m
    p = YieldParams()
    for w in (w1, w2):
        assert lane_distance(q, w.position, w.velocity, p.horizon_s)[0] >= R + p.margin_m
    assert q[1] < 1.9 and avoid.stats.refuge_moves == 1
    # without walker 2 the refuge stays where it was
    avoid._yield = _Yield(above.copy(), 1, 10.0)
    assert avoid._yield_step(1.1, robot, plan, [w1])
    np.testing.assert_allclose(avoid._yield.target_m, above)
    assert avoid.stats.refuge_moves == 1
