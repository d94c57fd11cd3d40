"""Markov predictor: hand-computed chains, sparse stencil, velocity prior, patrol learning."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from apfnav.tracking.chain import expected_first_entry_steps, first_entry_pmf, propagate
from apfnav.tracking.collision import path_cells
from apfnav.tracking.markov import MarkovPredictor, velocity_stencil
from apfnav.tracking.metrics import ade_fde
from apfnav.tracking.synthetic import (
    PolylineMover,
    crossing_scenario,
    noisy_detection,
)
from apfnav.tracking.tracker import MultiTargetTracker, Track

SENSOR = np.array([0.0, -4.0])
# a 4-state chain, A = {2, 3}; from state 0 the taboo matrix is Q = P[{0,1}][:, {0,1}]
P4 = np.array([[0.5, 0.3, 0.2, 0.0],
               [0.2, 0.4, 0.1, 0.3],
               [0.0, 0.5, 0.0, 0.5],
               [0.1, 0.0, 0.6, 0.3]])
A4 = np.array([False, False, True, True])


def make_track(x, y, vx, vy, pid=1, var_v=0.0, history=None):
    P = np.diag([1e-4, var_v, 1e-4, var_v])
    return Track(id=pid, x=np.array([x, vx, y, vy], float), P=P, confirmed=True,
                 history=history or [(0.0, x, y)])


def test_first_entry_of_hand_computed_chain():
    f = first_entry_pmf(sp.csr_matrix(P4), np.array([1.0, 0, 0, 0]), A4, steps=3)
    # f1 = P(0->A) = 0.2; f2 = 0.5*0.2 + 0.3*0.4 = 0.22; f3 = 0.31*0.2 + 0.27*0.4 = 0.17
    assert np.allclose(f, [0.0, 0.2, 0.22, 0.17])
    # E[T] = e0 (I - Q)^-1 1 = (0.6 + 0.3) / 0.24 = 3.75
    assert expected_first_entry_steps(P4, np.array([1.0, 0, 0, 0]), A4) == pytest.approx(3.75)
    long = first_entry_pmf(P4, np.array([1.0, 0, 0, 0]), A4, steps=400)
    assert long.sum() == pytest.approx(1.0) and np.arange(401) @ long == pytest.approx(3.75)
    # starting inside A: entry at step 0
    assert first_entry_pmf(P4, np.array([0, 0, 1.0, 0]), A4, 2).tolist() == [1.0, 0.0, 0.0]


def test_summing_per_state_first_passage_is_wrong():
    """PyDTMC-style per-target first passage summed over A double counts (module doc)."""
    e0 = np.array([1.0, 0, 0, 0])
    per_state = sum(first_entry_pmf(P4, e0, np.arange(4) == s, 60) for s in (2, 3))
    exact = first_entry_pmf(P4, e0, A4, 60)
    assert per_state.sum() > 1.5  # a "probability" above one
    assert exact.sum() == pytest.approx(1.0, abs=1e-6)


def test_first_entry_matches_monte_carlo_of_the_chain():
    rng = np.random.default_rng(0)
    pred = MarkovPredictor((0, 0, 3, 3), 0.25, 0.25)
    tr = make_track(1.0, 1.0, 0.5, 0.3, var_v=0.02)
    target = np.zeros(pred.shape, bool)
    target[:, 9:] = True  # x > 2.25 m
    pmf, et = pred.first_entry(tr, target, 12)
    P = pred.transition_matrix(tr).toarray()
    cum = np.cumsum(P, axis=1)
    pi0 = pred.predict(tr, 0.0)[0].ravel()
    hits = np.zeros(13)
    flat = target.ravel()
    n = 20000
    s = rng.choice(len(pi0), size=n, p=pi0)
    alive = ~flat[s]
    hits[0] = n - alive.sum()
    for k in range(1, 13):
        u = rng.random(n)
        s = np.minimum((cum[s] < u[:, None]).sum(axis=1), P.shape[0] - 1)
        new = alive & flat[s]
        hits[k] = new.sum()
        alive &= ~new
    assert np.allclose(hits / n, pmf, atol=0.015)
    assert et == pytest.approx(np.arange(13) @ pmf / pmf.sum() * 0.25)


def test_transition_matrix_is_sparse_stochastic_and_propagation_is_exact():
    pred = MarkovPredictor((0, 0, 2, 1.5), 0.25, 0.25)
    tr = make_track(0.9, 0.7, 0.4, -0.2, var_v=0.01)
    P = pred.transition_matrix(tr)
    assert sp.issparse(P) and P.shape == (48, 48)
    assert np.allclose(np.asarray(P.sum(axis=1)).ravel(), 1.0)
    assert np.max(np.diff(P.tocsr().indptr)) <= 9
    r, c = np.divmod(np.arange(48), 8)
    i, j = P.nonzero()
    assert np.all(np.abs(r[i] - r[j]) <= 1) and np.all(np.abs(c[i] - c[j]) <= 1)
    # window prediction == full-grid propagation == dense matrix power
    pi0 = pred.predict(tr, 0.0)[0].ravel()
    full = propagate(P.T.tocsr(), pi0, 6)
    dense = np.array([pi0 @ np.linalg.matrix_power(P.toarray(), k) for k in range(7)])
    win = pred.predict(tr, 1.5).reshape(7, -1)
    assert np.allclose(win, full) and np.allclose(full, dense)
    assert np.allclose(win.sum(axis=1), 1.0)


def test_velocity_stencil_is_the_exact_one_step_transition():
    st = velocity_stencil(np.array([0.5, 0.0]), None, 0.25, 0.25)  # half a cell to the right
    expect = np.zeros(9)
    expect[4], expect[5] = 0.5, 0.5
    assert np.allclose(st, expect)
    st = velocity_stencil(np.array([0.0, 0.4]), None, 0.25, 0.25)  # +y is one row up
    assert st[1] == pytest.approx(0.4) and st[4] == pytest.approx(0.6)
    assert velocity_stencil(np.zeros(2), None, 0.25, 0.25)[4] == 1.0


def test_straight_mover_without_counts_predicts_constant_velocity():
    pred = MarkovPredictor((-5, -5, 5, 5), 0.25, 0.25)
    tr = make_track(-1.13, 0.37, 0.6, -0.35, var_v=0.005)
    win = pred.predict_window(tr, 2.0)
    mean = pred.window_mean_xy(win)
    cv = tr.position + np.outer(np.arange(9) * 0.25, tr.velocity)
    # mixing rule: rows alpha V + eps over 9 neighbours, the symmetric eps adds no drift,
    # so the mean moves at alpha / (alpha + 9 eps) of the Kalman velocity
    shrink = pred.prior_strength / (pred.prior_strength + 9 * pred.smoothing)
    exact = tr.position + shrink * np.outer(np.arange(9) * 0.25, tr.velocity)
    assert np.allclose(mean, exact, atol=1e-9)
    assert np.max(np.hypot(*(mean - cv).T)) < 0.025  # 1.5 % of 1.4 m
    assert np.allclose(win.probs.sum(axis=(1, 2)), 1.0)


def test_patrol_loop_markov_beats_constant_velocity_at_turns():
    rng = np.random.default_rng(11)
    m = PolylineMover(np.array([[-2, -1.2], [1.5, -1.2], [1.5, 1.3], [-2, 1.3]]), 0.7)
    lap = m.length_m / m.speed_m_s
    trk = MultiTargetTracker()
    pred = MarkovPredictor((-4, -4, 4, 4), 0.25, 0.25)
    dt = 1 / 15
    mk, cv = [], []
    for k in range(int(6 * lap / dt)):
        t = k * dt
        dets = [noisy_detection(m.position(t), SENSOR, rng)] if rng.random() > 0.1 else []
        trk.update(dets, t)
        pred.learn(trk.confirmed_tracks)
        if t > 4 * lap and k % 5 == 0:
            tr = trk.confirmed_tracks[0]
            tn = np.arange(1, 9) * 0.25
            truth = m.position(t + tn)
            d0, d1 = truth[1] - truth[0], truth[-1] - truth[-2]
            cosang = d0 @ d1 / np.linalg.norm(d0) / np.linalg.norm(d1)
            if cosang > 0.5:
                continue  # not a turn within the 2 s window
            mk.append(ade_fde(pred.window_mean_xy(pred.predict_window(tr, 2.0))[1:], truth)[1])
            cv.append(ade_fde(tr.position + np.outer(tn, tr.velocity), truth)[1])
    assert len(trk.tracks) == 1 and trk.tracks[0].id == 1  # one track all along
    assert len(mk) >= 8
    assert np.mean(mk) < 0.75 * np.mean(cv)


def test_first_entry_time_into_a_corridor_matches_simulation():
    """Movers crossing a corridor (the robot's path): expected entry time at 2 s lead."""
    rng = np.random.default_rng(4)
    errs = []
    for _ in range(6):
        sc = crossing_scenario(rng, speed_m_s=(0.4, 0.9), angle_rad=0.4,
                               path_offset_m=(0.0, 0.0), start_x_m=1.0)
        m = sc.mover
        trk = MultiTargetTracker()
        pred = MarkovPredictor((-5, -5, 5, 5), 0.25, 0.25)
        for t in sc.times_s:
            trk.update([noisy_detection(m.position(t), SENSOR, rng)]
                       if rng.random() > 0.1 else [], t)
            pred.learn(trk.confirmed_tracks)
            if t >= sc.entry_s - 2.0:
                tr = trk.confirmed_tracks[0]
                A = path_cells(pred, sc.path_xy_m, 0.2 + tr.radius_m)
                pmf, et = pred.first_entry(tr, A, 24)
                assert pmf.sum() > 0.95
                errs.append(et - (sc.entry_s - t))
                break
    assert np.mean(np.abs(errs)) < 0.3


def test_learning_is_incremental():
    hist = [(0.05 * k, -1.0 + 0.03 * k, 0.5 + 0.01 * k) for k in range(120)]
    a = MarkovPredictor((-3, -3, 3, 3))
    tr = make_track(0, 0, 0, 0, history=list(hist))
    a.learn([tr])
    b = MarkovPredictor((-3, -3, 3, 3))
    tr2 = make_track(0, 0, 0, 0, history=list(hist[:50]))
    b.learn([tr2])
    tr2.history.extend(hist[50:])
    b.learn([tr2])
    assert np.array_equal(a.counts(1), b.counts(1)) and np.array_equal(a.counts(), b.counts())
    # 0.6 m/s, 0.25 s steps: 23 transitions over 5.95 s of history
    assert a.counts().sum() == 23
    b.forget(1)
    assert b.counts(1).sum() == 0


def test_bad_and_degenerate_input():
    with pytest.raises(ValueError, match="cell_m"):
        MarkovPredictor((0, 0, 0.5, 0.5), cell_m=0.25)  # 2x2 cells: too coarse
    with pytest.raises(ValueError, match="step_s"):
        MarkovPredictor((0, 0, 5, 5), cell_m=0.25, step_s=0.5)  # 0.5 m/s max < 1 m/s
    with pytest.raises(ValueError, match="bounds_m"):
        MarkovPredictor((0, 0, -1, 5))
    pred = MarkovPredictor((-2, -2, 2, 2))
    one = make_track(0.3, 0.2, 0.4, 0.0)  # a track with one history point
    pred.learn([one])
    assert pred.counts().sum() == 0
    p0 = pred.predict(one, 0.0)  # zero horizon: the start distribution
    assert p0.shape == (1, 16, 16) and p0.sum() == pytest.approx(1.0)
    win = pred.predict_window(one, 0.0)
    assert np.allclose(pred.window_mean_xy(win)[0], [0.3, 0.2])
    with pytest.raises(ValueError, match="horizon_s"):
        pred.predict(one, -1.0)
    with pytest.raises(ValueError, match="horizon_steps"):
        pred.first_entry(one, np.zeros((16, 16), bool), -1)
    with pytest.raises(ValueError, match="target_cells"):
        pred.first_entry(one, np.zeros((5, 5), bool), 3)
    outside = make_track(10.0, 10.0, 0.0, 0.0)
    assert pred.predict(outside, 1.0).sum() == 0.0
    pmf, et = pred.first_entry(outside, np.ones((16, 16), bool), 4)
    assert pmf.sum() == 0.0 and et == float("inf")


def test_batched_windows_equal_single_predictions():
    pred = MarkovPredictor((-3, -3, 3, 3), 0.25, 0.25)
    hist = [(0.05 * k, -2.0 + 0.03 * k, 0.5) for k in range(100)]
    tracks = [make_track(0.1, 0.2, 0.5, 0.1, pid=1, var_v=0.01, history=hist),
              make_track(-2.9, 2.9, -0.3, 0.4, pid=2),  # at the corner: clipped window
              make_track(9.0, 9.0, 0.0, 0.0, pid=3),  # outside the grid
              make_track(1.0, -1.0, 0.0, 0.0, pid=4)]
    pred.learn(tracks)
    batch = pred.predict_windows(tracks, 2.0)
    for tr, b in zip(tracks, batch, strict=True):
        one = pred.predict_window(tr, 2.0)
        assert (b.row0, b.col0) == (one.row0, one.col0) and b.probs.shape == one.probs.shape
        assert np.allclose(b.probs, one.probs)
    assert batch[2].probs.size == 0
    assert np.allclose(batch[1].probs.sum(axis=(1, 2)), 1.0)


def test_blocked_cells_get_no_mass():
    blocked = np.zeros((16, 16), bool)
    blocked[:, 10] = True  # a wall at x in [0.5, 0.75)
    pred = MarkovPredictor((-2, -2, 2, 2), 0.25, 0.25, blocked=blocked)
    tr = make_track(0.0, 0.0, 0.8, 0.0, var_v=0.01)  # walking into the wall
    p = pred.predict(tr, 3.0)
    assert np.all(p[:, blocked] == 0) and np.allclose(p.sum(axis=(1, 2)), 1.0)
    assert p[-1][:, 11:].sum() == 0  # nothing passes through
    with pytest.raises(ValueError, match="blocked"):
        MarkovPredictor((-2, -2, 2, 2), 0.25, 0.25, blocked=np.zeros((3, 3), bool))


def test_nan_state_is_handled():
    pred = MarkovPredictor((-2, -2, 2, 2))
    st = velocity_stencil(np.array([np.nan, 0.3]), None, 0.25, 0.25)
    assert st[4] == 1.0 and st.sum() == pytest.approx(1.0)
    assert pred.predict(make_track(np.nan, 0.0, 0.1, 0.1), 1.0).sum() == 0.0
