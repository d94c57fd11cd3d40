"""Kalman multi-target tracker against synthetic ground truth."""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.tracking.detect import Detection
from apfnav.tracking.metrics import MotAccumulator
from apfnav.tracking.synthetic import noisy_detection, straight_mover
from apfnav.tracking.tracker import (
    H_CV,
    MultiTargetTracker,
    TrackerParams,
    cv_process_noise,
    cv_transition,
)

SENSOR = np.array([0.0, -4.5])


def det_at(xy, R=None, radius=0.25):
    R = np.diag([0.03**2, 0.03**2]) if R is None else R
    return Detection(np.asarray(xy, float), np.array([0.5, 0.5]), R, 40, 3.0, radius)


def test_model_matrices():
    F = cv_transition(0.1)
    assert np.allclose(F @ [1, 2, 3, 4], [1.2, 2, 3.4, 4])
    Q = cv_process_noise(0.1, 0.5)
    G = np.array([0.5 * 0.1**2, 0.1])
    assert np.allclose(Q[:2, :2], np.outer(G, G) * 0.25) and np.allclose(Q[2:, 2:], Q[:2, :2])
    assert np.allclose(Q[:2, 2:], 0)
    trk = MultiTargetTracker()
    trk.update([det_at([1.0, 2.0])], 0.0)
    # set by hand, not by kinematic_kf (filterpy #206 / #229): picks x and y of [x, vx, y, vy]
    assert np.array_equal(H_CV, [[1, 0, 0, 0], [0, 0, 1, 0]])
    assert np.allclose(H_CV @ trk.tracks[0].x, [1.0, 2.0])


def test_filter_is_consistent_on_its_own_model():
    """Truth drawn from the CV model with the tracker's Q: mean NEES of the position is 2."""
    rng = np.random.default_rng(7)
    p = TrackerParams()
    dt = 1 / 30
    F, Q = cv_transition(dt), cv_process_noise(dt, p.process_noise_m_s2)
    R = np.array([[0.03**2, 0.0002], [0.0002, 0.05**2]])
    nees, sq, raw = [], [], []
    for _ in range(30):
        trk = MultiTargetTracker(p)
        x = np.array([0.0, rng.normal(0, 0.5), 0.0, rng.normal(0, 0.5)])
        for k in range(150):
            if k:
                x = F @ x + rng.multivariate_normal(np.zeros(4), Q)
            z = rng.multivariate_normal(H_CV @ x, R)
            trk.update([det_at(z, R)], k * dt)
            assert len(trk.tracks) == 1
            if k >= 30:
                tr = trk.tracks[0]
                e = tr.position - H_CV @ x
                nees.append(e @ np.linalg.solve(tr.position_covariance, e))
                sq.append(e @ e)
                raw.append(np.sum((z - H_CV @ x) ** 2))
    assert 1.6 < np.mean(nees) < 2.4
    # the filter beats the raw measurements
    assert np.sqrt(np.mean(sq)) < 0.8 * np.sqrt(np.mean(raw))


def crossing_scenario(n: int, speed=0.8, spacing_s=1.6):
    movers = []
    for i in range(n):
        th = np.pi * i / n
        v = speed * np.array([np.cos(th), np.sin(th)])
        t_cross = 2.0 + spacing_s * i
        movers.append(straight_mover(-v * t_cross, v, 20.0))
    return movers


@pytest.mark.parametrize("n", [2, 3, 5])
def test_crossing_movers_no_id_switch_and_rmse_within_noise(n):
    rng = np.random.default_rng(n)
    movers = crossing_scenario(n)
    dt, T = 1 / 30, 2.0 + 1.6 * n + 3.0
    ts = np.arange(0, T, dt)
    P = np.array([[m.position(t) for m in movers] for t in ts])  # (T, n, 2)
    dmin = min(np.min(np.hypot(*(P[:, i] - P[:, j]).T)) for i in range(n) for j in range(i))
    assert dmin > 0.8  # precondition: well separated
    trk = MultiTargetTracker()
    acc = MotAccumulator()
    meas_sq, frames_ok = [], 0
    for k, t in enumerate(ts):
        dets = []
        for m in movers:
            if rng.random() < 0.1:  # missed frame
                continue
            d = noisy_detection(m.position(t), SENSOR, rng)
            dets.append(d)
            meas_sq.append(np.sum((d.centroid_m - m.position(t)) ** 2))
        trk.update(dets, t)
        if k >= 10:
            acc.update({i: m.position(t) for i, m in enumerate(movers)}, trk.confirmed_tracks)
            frames_ok += len(trk.confirmed_tracks) == n
    assert acc.id_switches == 0
    assert acc.misses <= 2 * n and acc.false_tracks == 0
    assert frames_ok >= 0.98 * (len(ts) - 10)
    assert acc.rmse_m < np.sqrt(np.mean(meas_sq))  # filtered beats raw detections
    assert {t.id for t in trk.tracks} == set(range(1, n + 1))  # no re-birth, no duplicate


def test_life_cycle_birth_confirm_delete():
    p = TrackerParams(confirm_hits=3, tentative_max_misses=2, delete_misses=10)
    trk = MultiTargetTracker(p)
    dt = 0.1
    log = []
    for k in range(40):
        dets = [det_at([0.5 * k * dt, 1.0])] if k < 20 else []
        if k == 5:
            dets.append(det_at([3.0, -2.0]))  # one spurious detection
        trk.update(dets, k * dt)
        log.append({t.id: (t.confirmed, t.hits, t.misses) for t in trk.tracks})
    assert log[0] == {1: (False, 1, 0)}
    assert log[1][1] == (False, 2, 0)
    assert log[2][1] == (True, 3, 0)
    assert 2 in log[5] and log[5][2] == (False, 1, 0)
    assert 2 in log[6] and 2 not in log[7]  # tentative: dead after 2 misses
    assert log[28][1] == (True, 20, 9)  # coasting after the last hit at frame 19
    assert log[29] == {}  # 10th consecutive miss deletes it
    assert trk.tracks_created == 2 and trk.next_id == 3
    assert [t.id for t in trk.deleted] == []


def test_covariance_trace_deletes_and_time_must_not_decrease():
    trk = MultiTargetTracker()
    for k in range(5):
        trk.update([det_at([0.0, 0.0])], 0.1 * k)
    assert trk.confirmed_tracks
    trk.update([], 60.0)  # a long gap: the predicted covariance explodes
    assert trk.tracks == [] and [t.id for t in trk.deleted] == [1]
    with pytest.raises(ValueError, match="t_s"):
        trk.update([], 59.0)
    with pytest.raises(ValueError, match="t_s"):
        trk.update([], float("nan"))


def test_irregular_frames_and_bad_detections():
    rng = np.random.default_rng(3)
    m = straight_mover([-2.0, 0.0], [0.7, 0.2], 10.0)
    trk = MultiTargetTracker()
    t, errs = 0.0, []
    for k in range(150):
        t += rng.uniform(0.01, 0.08)  # jittered frame intervals
        dets = [noisy_detection(m.position(t), SENSOR, rng)]
        if k % 7 == 0:
            dets.append(det_at([np.nan, 0.0]))  # ignored
        trk.update(dets, t)
        if k > 40:
            errs.append(np.hypot(*(trk.tracks[0].position - m.position(t))))
            assert np.hypot(*(trk.tracks[0].velocity - [0.7, 0.2])) < 0.25
    assert len(trk.tracks) == 1 and np.sqrt(np.mean(np.square(errs))) < 0.03
    assert MultiTargetTracker().update([], 0.0) == []


def test_bad_params():
    with pytest.raises(ValueError, match="gate_probability"):
        MultiTargetTracker(TrackerParams(gate_probability=1.0))
    with pytest.raises(ValueError, match="confirm_hits"):
        MultiTargetTracker(TrackerParams(confirm_hits=0))


def test_unobservable_track_coasts_without_misses():
    """A mover that leaves the field of view is not forgotten while it cannot be seen:
    its track coasts on the constant-velocity prediction and counts no misses. Where it
    could have been seen and was not, misses count as usual."""
    # a large trace limit: this test is about misses, not about the coasting noise
    p = TrackerParams(confirm_hits=3, delete_misses=5, max_cov_trace_m2=50.0)
    dt = 0.1

    def walk(observable, frames_unseen):
        trk = MultiTargetTracker(p)
        for k in range(10):  # 0.5 m/s in +x, detected
            trk.update([det_at([0.05 * k, 0.0])], k * dt, observable=observable)
        for k in range(10, 10 + frames_unseen):
            trk.update([], k * dt, observable=observable)
        return trk

    coast = walk(lambda xy: xy[0] < 0.0, 20)  # out of view from x = 0 on
    (tr,) = coast.tracks
    assert tr.confirmed and tr.misses == 0
    assert tr.position[0] == pytest.approx(0.05 * 29, abs=0.15)  # 0.5 m/s for 2 s more
    seen = walk(None, 5)  # observable everywhere: 5 misses delete it
    assert seen.tracks == [] and [t.id for t in seen.deleted] == [1]
    assert walk(None, 4).tracks[0].misses == 4
