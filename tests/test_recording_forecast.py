"""What ``/predictions`` and the live view draw: the session predictor's own forecast
(Markov occupancy cells and mean, the constant-velocity Gaussian, nothing for ``none``),
and the scene built from it."""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.tracking.cv import ConstantVelocityPredictor
from apfnav.tracking.markov import MarkovPredictor
from apfnav.tracking.predictors import NullPredictor
from apfnav.tracking.tracker import Track

from apfnav.recording import messages as fm
from apfnav.recording.forecast import drawn_steps, ellipse_xy, forecasts


def make_track(x, y, vx, vy, pid=1, var_v=0.0):
    P = np.diag([1e-4, var_v, 1e-4, var_v])
    return Track(id=pid, x=np.array([x, vx, y, vy], float), P=P, confirmed=True,
                 history=[(0.0, x, y)])


def test_drawn_steps_are_every_whole_second_of_the_chain():
    assert drawn_steps(0.25, 16, 1.0).tolist() == [4, 8, 12, 16]
    assert drawn_steps(0.25, 6, 1.0).tolist() == [4]
    assert drawn_steps(0.5, 3, 0.1).tolist() == [1, 2, 3]     # at least every step


def test_markov_forecast_is_the_chains_own_distribution():
    """Mean at every step = window_mean_xy of predict_windows; the drawn cells are exactly
    the window's cells with p >= p_min at 1, 2, 3, 4 s, with their probabilities."""
    pred = MarkovPredictor((-5, -5, 5, 5), 0.25, 0.25)
    tracks = [make_track(-1.13, 0.37, 0.6, -0.35, pid=3, var_v=0.005),
              make_track(2.0, 2.0, 0.0, 0.5, pid=8)]
    fc = forecasts(pred, tracks, 4.0, p_min=0.02)
    assert [f.track_id for f in fc] == [3, 8] and all(f.model == "markov" for f in fc)
    wins = pred.predict_windows(tracks, 4.0)
    centres = pred.cell_centres()
    for f, win in zip(fc, wins, strict=True):
        assert np.allclose(f.times_s, np.arange(17) * 0.25)
        assert np.array_equal(f.mean_xy_m, pred.window_mean_xy(win))
        assert f.cov_m2 is None and f.cell_m == 0.25
        assert sorted(set(f.cells_t_s.tolist())) == [1.0, 2.0, 3.0, 4.0]
        for n, t in ((4, 1.0), (8, 2.0), (12, 3.0), (16, 4.0)):
            p = win.probs[n]
            r, c = np.nonzero(p >= 0.02)
            at = f.cells_t_s == t
            want = {(round(x, 9), round(y, 9)): p[i, j] for i, j, (x, y) in
                    zip(r, c, centres[win.row0 + r, win.col0 + c], strict=True)}
            got = {(round(x, 9), round(y, 9)): q for (x, y), q in
                   zip(f.cells_xy_m[at], f.cells_p[at], strict=True)}
            assert got == pytest.approx(want)
    # no counts yet: the chain is the Kalman-velocity prior shrunk by alpha / (alpha + 9 eps)
    shrink = pred.prior_strength / (pred.prior_strength + 9 * pred.smoothing)
    exact = tracks[0].position + shrink * np.outer(fc[0].times_s, tracks[0].velocity)
    assert np.allclose(fc[0].mean_xy_m, exact, atol=1e-9)


def test_markov_forecast_respects_walls_where_constant_velocity_would_not():
    """A wall across the mover's way (blocked cells): the chain puts no probability on
    it, so the drawn cells never lie on the wall, while p + v t crosses it."""
    pred0 = MarkovPredictor((-3, -3, 3, 3), 0.25, 0.25)
    blocked = np.zeros(pred0.shape, bool)
    centres = pred0.cell_centres()
    wall = (np.abs(centres[..., 0] - 1.0) < 0.2)
    blocked[wall] = True
    pred = MarkovPredictor((-3, -3, 3, 3), 0.25, 0.25, blocked=blocked)
    tr = make_track(0.0, 0.0, 0.6, 0.0)
    f, = forecasts(pred, [tr], 3.0)
    on_wall = np.abs(f.cells_xy_m[:, 0] - 1.0) < 0.2
    assert len(f.cells_p) > 0 and not on_wall.any()
    assert f.mean_xy_m[-1, 0] < 0.9          # held in front of the wall
    assert tr.position[0] + 3.0 * tr.velocity[0] == pytest.approx(1.8)  # cv: through it


def test_cv_forecast_is_the_gaussian_and_none_predicts_nothing():
    pred = ConstantVelocityPredictor((-5, -5, 5, 5), 0.25, 0.25)
    tr = make_track(1.0, -1.0, 0.5, 0.25, pid=4, var_v=0.01)
    f, = forecasts(pred, [tr], 2.0)
    mu, cov = pred.position_distribution(tr, 8)
    assert f.model == "cv" and np.array_equal(f.mean_xy_m, mu) and np.array_equal(f.cov_m2, cov)
    assert np.allclose(f.mean_xy_m[-1], [2.0, -0.5]) and len(f.cells_p) == 0
    assert forecasts(NullPredictor((-5, -5, 5, 5)), [tr], 2.0) == []
    assert forecasts(None, [tr], 2.0) == []
    assert forecasts(pred, [], 2.0) == []


def test_ellipse_points_lie_at_n_sigma_mahalanobis_distance():
    S = np.array([[0.09, 0.03], [0.03, 0.04]])
    pts = ellipse_xy([1.0, 2.0], S, n_sigma=2.0, n=16)
    d = pts - [1.0, 2.0]
    m2 = np.einsum("ni,ij,nj->n", d, np.linalg.inv(S), d)
    assert np.allclose(m2, 4.0)
    flat = ellipse_xy([0.0, 0.0], np.diag([0.04, 0.0]), n_sigma=1.0, n=4)
    assert np.allclose(flat[:, 1], 0.0) and np.abs(flat[:, 0]).max() == pytest.approx(0.2)


def test_predictions_scene_draws_cells_mean_and_ellipses():
    pred = MarkovPredictor((-5, -5, 5, 5), 0.25, 0.25)
    f, = forecasts(pred, [make_track(0.0, 0.0, 0.5, 0.0, pid=2, var_v=0.01)], 2.0)
    msg = fm.predictions_scene([f], None, "odom", 3.0)
    e, = msg.entities
    assert e.id == "prediction/2" and e.frame_id == "odom"
    meta = {m.key: m.value for m in e.metadata}
    assert meta == {"model": "markov", "horizon_s": "2", "cells": str(len(f.cells_p))}
    assert len(e.cubes) == len(f.cells_p) > 0
    assert all(c.size.x == pytest.approx(0.95 * 0.25) for c in e.cubes)
    # the most likely cell of each drawn step is the most opaque of that step
    for t in (1.0, 2.0):
        at = np.flatnonzero(f.cells_t_s == t)
        alphas = np.array([e.cubes[i].color.a for i in at])
        assert alphas.argmax() == f.cells_p[at].argmax()
        assert alphas.max() == pytest.approx(0.65)
    line = e.lines[0]
    assert np.allclose([(p.x, p.y) for p in line.points], f.mean_xy_m)
    assert e.texts[0].text == "#2 markov +2.0 s"
    cv = ConstantVelocityPredictor((-5, -5, 5, 5), 0.25, 0.25)
    g, = forecasts(cv, [make_track(0.0, 0.0, 0.5, 0.0, pid=5, var_v=0.01)], 2.0)
    e, = fm.predictions_scene([g], None, "map", 3.0).entities
    assert len(e.lines) == 1 + 2 and not e.cubes             # mean + ellipses at 1 s, 2 s
    loop = np.array([(p.x, p.y) for p in e.lines[2].points])
    d = loop - g.mean_xy_m[8]
    assert np.allclose(np.einsum("ni,ij,nj->n", d, np.linalg.inv(g.cov_m2[8]), d), 4.0,
                       rtol=1e-5)
