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

