"""Coasting tracks (issue 13): unseen tracks grow their uncertainty with the coast noise,
and the Markov and constant-velocity predictions spread with it."""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.tracking.cv import ConstantVelocityPredictor
from apfnav.tracking.markov import MarkovPredictor
from apfnav.tracking.synthetic import noisy_detection, straight_mover
from apfnav.tracking.tracker import (
    MultiTargetTracker,
    TrackerParams,
    cv_process_noise,
    cv_transition,
)

SENSOR = np.array([0.0, -4.0])
DT = 1 / 15


def run(coast_noise: float, hidden: bool, seconds_unseen: float = 2.0):
    """A walker tracked for 2 s, then (``hidden``) out of view for ``seconds_unseen``;
    returns the tracker and the position-covariance trace of every unseen frame."""
    rng = np.random.default_rng(5)
    p = TrackerParams(coast_process_noise_m_s2=coast_noise, max_cov_trace_m2=50.0)
    trk = MultiTargetTracker(p)
    m = straight_mover([-2.0, 0.0], [0.6, 0.0], 10.0)
    t_hide = 2.0
    traces = []
    n = int(round((t_hide + seconds_unseen) / DT))
    for k in range(n + 1):
        t = k * DT
        unseen = hidden and t >= t_hide
        dets = [] if unseen else [noisy_detection(m.position(t), SENSOR, rng)]
        trk.update(dets, t, observable=(lambda xy: False) if unseen else (lambda xy: True))
        if unseen:
            (tr,) = trk.tracks
            traces.append(float(np.trace(tr.position_covariance)))
    return trk, np.array(traces)


def test_covariance_grows_monotonically_and_faster_than_with_normal_noise():
    _, coast = run(1.0, hidden=True)
    _, normal = run(0.5, hidden=True)  # coast noise = the tracker's own Q
    assert len(coast) == len(normal) > 20
    assert np.all(np.diff(coast) > 0)
    assert np.all(coast[1:] > normal[1:])
    (tr,) = run(1.0, hidden=True)[0].tracks
    assert tr.coasting and tr.misses == 0


def test_coasting_covariance_is_the_cv_propagation_with_the_coast_noise():
    """Known answer: unseen frames give P_n = F P_{n-1} F^T + Q(dt, coast sigma)."""
    trk, _ = run(1.0, hidden=True, seconds_unseen=0.0)
    (tr,) = trk.tracks
    P = tr.P.copy()
    for _ in range(10):
        trk.update([], trk.t_s + DT, observable=lambda xy: False)
        P = cv_transition(DT) @ P @ cv_transition(DT).T + cv_process_noise(DT, 1.0)
    assert np.allclose(trk.tracks[0].P, P, rtol=1e-9, atol=1e-15)


def test_the_coasting_track_is_flagged_and_a_seen_one_is_not():
    seen, _ = run(1.0, hidden=False)
    assert not seen.tracks[0].coasting


def _spread(pred: MarkovPredictor, tr, horizon_s: float) -> float:
    """sqrt(trace of the covariance) of the predicted occupancy at ``horizon_s`` (m)."""
    win = pred.predict_window(tr, horizon_s)
    wr, wc = win.probs.shape[1:]
    xy = pred.cell_centres()[win.row0:win.row0 + wr, win.col0:win.col0 + wc]
    p = win.probs[-1] / win.probs[-1].sum()
    mean = (p[..., None] * xy).sum(axis=(0, 1))
    return float(np.sqrt((p * ((xy - mean) ** 2).sum(axis=-1)).sum()))


def test_prediction_after_coasting_2_s_is_wider_than_for_a_seen_track():
    (coasted,) = run(1.0, hidden=True)[0].tracks
    (seen,) = run(1.0, hidden=False)[0].tracks
    pred = MarkovPredictor((-5, -5, 5, 5), 0.25, 0.25)
    s_coast, s_seen = _spread(pred, coasted, 2.0), _spread(pred, seen, 2.0)
    assert s_coast > 1.5 * s_seen
    # the start distribution itself is the Gaussian of the (wide) coasted position
    win0 = pred.predict_window(coasted, 0.0)
    assert np.count_nonzero(win0.probs[0]) > 4
    assert pred.window_mean_xy(win0)[0] == pytest.approx(coasted.position, abs=0.05)
    cv = ConstantVelocityPredictor((-5, -5, 5, 5))
    _, S_coast = cv.position_distribution(coasted, 8)
    _, S_seen = cv.position_distribution(seen, 8)
    assert np.trace(S_coast[-1]) > 2.0 * np.trace(S_seen[-1])
