"""Collision prediction against the constant-velocity disc formula and analytic cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.tracking.collision import (
    cv_time_to_collision,
    path_cells,
    predict_collision,
    predict_intrusions,
)
from apfnav.tracking.markov import MarkovPredictor
from apfnav.tracking.tracker import Track


def track(x, y, vx, vy, pid=1, radius=0.25, confirmed=True):
    return Track(id=pid, x=np.array([x, vx, y, vy], float), P=np.diag([1e-4, 1e-3, 1e-4, 1e-3]),
                 confirmed=confirmed, radius_m=radius)


def test_cv_time_to_collision_analytic():
    assert cv_time_to_collision([5.0, 0.0], [-1.0, 0.0], 1.0) == pytest.approx(4.0)
    # offset 0.6, R = 1: contact when the along-track gap is sqrt(1 - 0.36) = 0.8
    assert cv_time_to_collision([5.0, 0.6], [-2.0, 0.0], 1.0) == pytest.approx((5 - 0.8) / 2)
    assert cv_time_to_collision([0.5, 0.0], [1.0, 0.0], 1.0) == 0.0  # already touching
    assert cv_time_to_collision([5.0, 0.0], [1.0, 0.0], 1.0) == math.inf  # moving apart
    assert cv_time_to_collision([5.0, 1.5], [-1.0, 0.0], 1.0) == math.inf  # passes by
    assert cv_time_to_collision([5.0, 0.0], [0.0, 0.0], 1.0) == math.inf
    with pytest.raises(ValueError, match="radius_sum_m"):
        cv_time_to_collision([1.0, 0.0], [0.0, 0.0], -1.0)


def test_head_on_mover_collides_with_a_stationary_robot_when_cv_says():
    pred = MarkovPredictor((-5, -5, 5, 5), 0.25, 0.25)
    tr = track(3.0, 0.0, -1.0, 0.0)
    times = np.array([0.0, 10.0])
    xy = np.zeros((2, 2))
    cp = predict_collision(times, xy, 0.2, [tr], pred, threshold=0.3, horizon_s=4.0)
    ttc = cv_time_to_collision(tr.position, tr.velocity, 0.45)  # 2.55 s
    assert cp is not None and cp.track_id == 1
    assert abs(cp.time_s - ttc) <= 0.25 + 1e-9  # one chain step
    assert 0.3 <= cp.probability <= 1.0
    assert np.hypot(*(cp.point_m - [0.45, 0.0])) < 0.3
    # moving away, or passing 2 m to the side: nothing
    assert predict_collision(times, xy, 0.2, [track(3.0, 0.0, 1.0, 0.0)], pred) is None
    assert predict_collision(times, xy, 0.2, [track(3.0, 2.0, -1.0, 0.0)], pred) is None
    # a tentative track is ignored unless asked for
    tent = track(3.0, 0.0, -1.0, 0.0, confirmed=False)
    assert predict_collision(times, xy, 0.2, [tent], pred, horizon_s=4.0) is None
    assert predict_collision(times, xy, 0.2, [tent], pred, horizon_s=4.0,
                             confirmed_only=False) is not None


def test_moving_robot_crossing_mover_earliest_of_several_tracks():
    pred = MarkovPredictor((-5, -5, 5, 5), 0.25, 0.25)
    # robot drives +x at 0.5 m/s from (-1.5, 0); mover drives -y at 0.5 m/s from (0, 1.5):
    # both reach the origin at t = 3 s
    times = np.linspace(0.0, 6.0, 25)
    xy = np.stack([-1.5 + 0.5 * times, np.zeros_like(times)], axis=1)
    a = track(0.0, 1.5, 0.0, -0.5, pid=7)
    far = track(4.0, 4.0, 0.0, -0.3, pid=8)
    cp = predict_collision(times, xy, 0.2, [far, a], pred, threshold=0.3, horizon_s=5.0)
    ttc = cv_time_to_collision(a.position - xy[0], a.velocity - [0.5, 0.0], 0.45)
    assert cp is not None and cp.track_id == 7
    assert abs(cp.time_s - ttc) <= 0.5
    # a higher threshold can only delay (or remove) the prediction
    cp9 = predict_collision(times, xy, 0.2, [far, a], pred, threshold=0.9, horizon_s=5.0)
    assert cp9 is None or cp9.time_s >= cp.time_s
    # zero horizon: only the present is checked
    assert predict_collision(times, xy, 0.2, [a], pred, horizon_s=0.0) is None


def test_path_cells_rasterisation_rule():
    pred = MarkovPredictor((0, 0, 4, 4), 0.25, 0.25)
    cells = path_cells(pred, np.array([[0.5, 2.0], [3.5, 2.0]]), 0.3)
    C = pred.cell_centres()
    # centres within 0.3 + 0.125 of the segment x in [0.5, 3.5], y = 2
    dx = np.clip(C[..., 0], 0.5, 3.5) - C[..., 0]
    expect = np.hypot(dx, C[..., 1] - 2.0) <= 0.425
    assert np.array_equal(cells, expect) and cells.sum() > 0
    with pytest.raises(ValueError, match="path_xy_m"):
        path_cells(pred, np.zeros((0, 2)), 0.3)


def test_bad_input():
    pred = MarkovPredictor((-5, -5, 5, 5), 0.25, 0.25)
    tr = track(1.0, 0.0, -1.0, 0.0)
    t, xy = np.array([0.0, 1.0]), np.zeros((2, 2))
    with pytest.raises(ValueError, match="threshold"):
        predict_collision(t, xy, 0.2, [tr], pred, threshold=0.0)
    with pytest.raises(ValueError, match="robot_xy_m"):
        predict_collision(t, np.zeros((3, 2)), 0.2, [tr], pred)
    with pytest.raises(ValueError, match="increasing"):
        predict_collision(np.array([1.0, 0.0]), xy, 0.2, [tr], pred)
    with pytest.raises(ValueError, match="horizon_s"):
        predict_collision(t, xy, 0.2, [tr], pred, horizon_s=-1.0)
    coarse = MarkovPredictor((-5, -5, 5, 5), 1.0, 0.25, max_speed_m_s=1.0)
    with pytest.raises(ValueError, match="cell_m"):
        predict_collision(t, xy, 0.1, [track(1.0, 0.0, -1.0, 0.0, radius=0.1)], coarse)
    assert predict_collision(t, xy, 0.2, [], pred) is None


def test_intrusion_time_and_point_of_a_crossing_mover():
    pred = MarkovPredictor((-5, -5, 5, 5), 0.25, 0.25)
    path = np.array([[-3.0, 0.1], [3.0, 0.1]])
    # mover at (0.5, 2.0) going -y at 0.6 m/s; disc radius 0.2 + 0.25: entry at y = 0.55
    crossing = track(0.5, 2.0, 0.0, -0.6, pid=3)
    parallel = track(0.0, 2.0, 0.6, 0.0, pid=4)
    out = predict_intrusions(path, 0.2, [parallel, crossing], pred, horizon_s=5.0)
    assert [i.track_id for i in out] == [3]
    it = out[0]
    assert it.probability > 0.95 and it.pmf.shape == (21,)
    # grid aliasing bounds the error by half a cell / speed
    assert abs(it.time_s - (2.0 - 0.55) / 0.6) <= 0.125 / 0.6 + 0.05
    assert abs(it.point_m[0] - 0.5) < 0.1 and abs(it.point_m[1] - 0.55) < 0.2
    with pytest.raises(ValueError, match="min_probability"):
        predict_intrusions(path, 0.2, [crossing], pred, min_probability=2.0)


def test_interpolated_intrusion_time_removes_grid_aliasing():
    """Straight approach, exact state: the two-raster interpolation is exact up to the
    smoothing drift; a single raster errs by up to half a cell / speed."""
    rng = np.random.default_rng(5)
    pred = MarkovPredictor((-5, -5, 5, 5), 0.25, 0.25)
    shrink = pred.prior_strength / (pred.prior_strength + 9 * pred.smoothing)
    e_int, e_ras = [], []
    for _ in range(12):
        yc, v = rng.uniform(0.0, 0.25), rng.uniform(0.4, 0.9)
        path = np.array([[-3.0, yc], [3.0, yc]])
        tr = Track(id=1, x=np.array([rng.uniform(-1, 1), 0.0, yc + 0.45 + 2.0 * v, -v]),
                   P=np.diag([1e-4, 0.0, 1e-4, 0.0]), confirmed=True, radius_m=0.25)
        true_s = 2.0 / shrink  # the chain's mean moves at shrink * v
        e_int.append(predict_intrusions(path, 0.2, [tr], pred, 6.0)[0].time_s - true_s)
        e_ras.append(predict_intrusions(path, 0.2, [tr], pred, 6.0,
                                        interpolate=False)[0].time_s - true_s)
        assert abs(e_ras[-1]) <= 0.125 / v * 1.15 + 0.02
    assert np.max(np.abs(e_int)) < 0.03
    assert np.std(e_ras) > 3 * np.std(e_int)
