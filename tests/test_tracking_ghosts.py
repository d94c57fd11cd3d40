"""No ghosts (issue 14): static structure seen from a wrong pose makes no moving track.

Synthetic frames (no PyBullet): the prior map's occupied cells as wall and
furniture points, mapped through a pose that is 0.2 m (and 1 degree) off and
drifts slowly, at 15 Hz for 6 s; the detector with the static prior and the
caller's pose sigma, then the tracker and its motion test.
"""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.nav.grid import GridMap
from apfnav.tracking.detect import DetectorParams, StaticPrior, detect
from apfnav.tracking.synthetic import (
    misplace,
    noisy_detection,
    occupied_cell_points,
    straight_mover,
    visible_cylinder_points,
)
from apfnav.tracking.tracker import MultiTargetTracker, Track, TrackerParams, is_moving

RES = 0.05


def furnished_room() -> GridMap:
    """6 m x 5 m room, walls one cell thick, two boxes (furniture) and a pillar."""
    cols, rows = int(6.0 / RES), int(5.0 / RES)
    occ = np.zeros((rows, cols), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[20:28, 80:92] = True   # a 0.6 x 0.4 m box near the far wall
    occ[70:76, 30:36] = True   # a 0.3 m pillar
    occ[40:48, 100:108] = True  # a 0.4 m cabinet
    return GridMap(occ, RES, (0.0, 0.0))


def run_frames(prior: GridMap, use_prior: bool, mover=None, seconds: float = 6.0):
    rng = np.random.default_rng(11)
    true_xy = np.array([1.5, 2.0])
    trk = MultiTargetTracker(TrackerParams())
    params = DetectorParams()
    static = StaticPrior(prior)
    confirmed, moving, mover_moving = set(), set(), False
    for k in range(int(seconds * 15)):
        t = k / 15.0
        phi = 0.3 * t  # the pose error turns slowly: 0.2 m off in a drifting direction
        off = 0.2 * np.array([np.cos(phi), np.sin(phi)]) + rng.normal(0, 0.01, 2)
        pts = occupied_cell_points(prior, true_xy, rng, range_max_m=4.5)
        if mover is not None:
            pts = np.vstack([pts, visible_cylinder_points(mover.position(t), 0.25, true_xy, rng)])
        pts = misplace(pts, true_xy, off, np.radians(1.0))
        believed = true_xy + off
        dets = detect(pts, prior, believed, params,
                      static_prior=static if use_prior else None,
                      pose_sigma_m=0.2 if use_prior else 0.0,
                      pose_sigma_rad=np.radians(1.0) if use_prior else 0.0)
        trk.update(dets, t)
        for tr in trk.confirmed_tracks:
            confirmed.add(tr.id)
        for tr in trk.moving_tracks():
            if mover is not None and np.hypot(*(tr.position - mover.position(t))) < 0.5:
                mover_moving = True
            else:
                moving.add(tr.id)
    return confirmed, moving, mover_moving


def test_static_room_from_a_pose_0p2_m_off_creates_no_confirmed_moving_track():
    prior = furnished_room()
    confirmed, moving, _ = run_frames(prior, use_prior=True)
    assert moving == set()
    assert confirmed == set()


def test_without_the_prior_option_the_same_frames_make_ghosts():
    """The control: the same data without the pose-aware prior makes confirmed tracks."""
    confirmed, _, _ = run_frames(furnished_room(), use_prior=False)
    assert len(confirmed) >= 1


def test_a_real_mover_is_still_detected_and_moves():
    """A walker 1 m clear of the furniture, with the prior option on, becomes a moving track."""
    m = straight_mover([4.5, 0.8], [0.0, 0.8], 6.0)
    confirmed, ghosts, mover_moving = run_frames(furnished_room(), True, mover=m)
    assert mover_moving and ghosts == set()


def _track(history, var_m2=1e-4, v=(0.5, 0.0)):
    t_last, x, y = history[-1]
    return Track(id=1, x=np.array([x, v[0], y, v[1]]), P=np.diag([var_m2, 0.01, var_m2, 0.01]),
                 confirmed=True, history=list(history), t_s=t_last,
                 history_var_m2=[var_m2] * len(history))


def test_motion_test_known_answers():
    p = TrackerParams(motion_window_s=1.0, min_displacement_m=0.25, motion_sigma_k=3.0,
                      min_speed_m_s=0.15)
    ts = np.arange(0, 2.0 + 1e-9, 0.1)
    walk = [(t, 0.5 * t, 0.0) for t in ts]  # 0.5 m over the last second
    assert is_moving(_track(walk), p)
    jitter = [(t, 0.1 * np.sin(7 * t), 0.0) for t in ts]  # never 0.25 m away
    assert not is_moving(_track(jitter), p)
    # moved 0.3 m, but the positions are uncertain by sigma = 0.1 m each: 3 sigma = 0.42 m
    assert not is_moving(_track([(t, 0.3 * t, 0.0) for t in ts], var_m2=0.01), p)
    # too little history (0.3 s < T / 2) and a slow velocity estimate
    assert not is_moving(_track(walk[-4:]), p)
    assert not is_moving(_track(walk, v=(0.1, 0.0)), p)
    tentative = _track(walk)
    tentative.confirmed = False
    assert not is_moving(tentative, p)


def test_motion_test_on_a_tracked_walker_and_a_standing_person():
    rng = np.random.default_rng(3)
    sensor = np.array([0.0, -3.0])
    trk = MultiTargetTracker()
    walker = straight_mover([-2.0, 0.0], [0.6, 0.0], 10.0)
    for k in range(60):
        t = k / 30
        trk.update([noisy_detection(walker.position(t), sensor, rng),
                    noisy_detection(np.array([1.5, 1.5]), sensor, rng)], t)
    moving = trk.moving_tracks()
    assert len(trk.confirmed_tracks) == 2 and len(moving) == 1
    assert moving[0].position[0] == pytest.approx(walker.position(59 / 30)[0], abs=0.1)


def test_a_young_walker_track_is_neither_moving_nor_static():
    """A walker confirmed a moment ago (velocity above the floor, too little history
    for the motion test) must not be written into the map; a young still track
    (a box that appeared) may be."""
    from apfnav.tracking.tracker import Track, TrackerParams, is_moving, is_static

    p = TrackerParams()
    tr = Track(id=1, x=np.array([0.0, 0.3, 0.0, 0.0]), P=np.eye(4) * 1e-4)  # x, vx, y, vy
    tr.confirmed = True
    tr.history = [(0.0, 0.0, 0.0), (0.2, 0.06, 0.0)]
    tr.history_var_m2 = [1e-4, 1e-4]
    assert not is_moving(tr, p) and not is_static(tr, p)
    tr.x = np.array([0.06, 0.02, 0.0, 0.0])
    assert is_static(tr, p)        # young and still: a box
    tr.history = [(0.0, 0.0, 0.0), (0.5 * p.motion_window_s, 0.0, 0.0),
                  (p.motion_window_s, 0.0, 0.0)]
    tr.history_var_m2 = [1e-4] * 3
    tr.x = np.array([0.0, 0.0, 0.0, 0.0])
    assert is_static(tr, p)
