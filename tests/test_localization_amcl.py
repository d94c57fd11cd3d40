"""The particle filter on a non-symmetric synthetic room (ground truth by ray casting):
convergence from a 0.5 m / 20 deg error, no drift when stationary, global
localization, kidnap detection and recovery, movers left out of the update."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.localization import Amcl, AmclParams, LikelihoodField
from apfnav.localization.divergence import DivergenceMonitor
from apfnav.localization.scan import beams_on_movers
from apfnav.localization.synthetic import ROOM_START as START
from apfnav.localization.synthetic import cast_scan, kinect_angles
from apfnav.localization.synthetic import pose_error as errors
from apfnav.localization.synthetic import room_filter as make_filter


def spin(amcl: Amcl, field: LikelihoodField, rng: np.random.Generator, truth: np.ndarray,
         odom: np.ndarray, steps: int, *, kidnap_at: int | None = None,
         kidnap_to: np.ndarray | None = None, rate_rad: float = 0.05):
    """Turn on the spot (odometry over-reads the turn by 1 %); yields after each update."""
    for k in range(steps):
        if kidnap_at is not None and k == kidnap_at:
            truth = kidnap_to.copy()
        truth = truth + [0.0, 0.0, rate_rad]
        odom = odom + [0.0, 0.0, rate_rad * 1.01]
        scan = cast_scan(field, truth, kinect_angles(160), noise_m=0.01, rng=rng)
        if amcl.update(odom, scan):
            yield truth, odom


@pytest.mark.parametrize("seed", [1, 2])
def test_converges_from_half_a_metre_and_twenty_degrees(seed):
    amcl, field, rng = make_filter(seed)
    wrong = START + [0.4, 0.3, math.radians(20.0)]              # 0.5 m, 20 deg off
    assert errors(wrong, START) == pytest.approx((0.5, 20.0))
    amcl.set_initial_pose(wrong, [0.25, 0.25, 0.12])
    errs = [errors(amcl.pose, truth)
            for truth, _ in spin(amcl, field, rng, START.copy(), np.zeros(3), 260)]
    assert len(errs) >= 60
    late = np.array(errs[40:])                     # bounded: converged by update 40
    assert late[:, 0].max() < 0.10
    assert late[:, 1].max() < 3.0


def test_a_stationary_robot_does_not_update_or_drift():
    amcl, field, rng = make_filter(3)
    truth = np.array([4.2, 1.0, 2.23])          # looking into the corner of the L wall
    amcl.set_initial_pose(truth, [0.0025, 0.0025, 0.003])
    odom = np.zeros(3)
    assert amcl.update(odom, cast_scan(field, truth, kinect_angles(160), noise_m=0.01,
                                       rng=rng))
    # standing still: odometry jitter under the gates runs no update, for 500 scans
    before, est = amcl.particles.copy(), amcl.pose.copy()
    for _ in range(500):
        scan = cast_scan(field, truth, kinect_angles(160), noise_m=0.01, rng=rng)
        assert not amcl.update(odom + rng.normal(0.0, 1e-3, 3), scan)
    np.testing.assert_array_equal(amcl.particles, before)
    np.testing.assert_array_equal(amcl.pose, est)
    # rocking on the spot (0.5 rad back and forth): no drift of the estimate
    poses = []
    for k in range(600):
        step = 0.05 if (k // 10) % 2 == 0 else -0.05
        truth = truth + [0.0, 0.0, step]
        odom = odom + [0.0, 0.0, step * 1.01]
        scan = cast_scan(field, truth, kinect_angles(160), noise_m=0.01, rng=rng)
        if amcl.update(odom, scan):
            poses.append((*amcl.pose, *truth))
    poses = np.array(poses)
    assert len(poses) >= 50
    e = np.array([errors(p[:3], p[3:]) for p in poses])
    assert e[:, 0].max() < 0.10 and e[:, 1].max() < 3.0
    drift = np.hypot(*(poses[-20:, :2].mean(axis=0) - poses[:20, :2].mean(axis=0)))
    assert drift < 0.03


def test_global_localization_from_a_uniform_prior():
    amcl, field, rng = make_filter(4, max_particles=5000)
    amcl.global_localization()
    col, row = field.cells(amcl.particles[:, :2])
    assert len(amcl.particles) == 5000 and not field.occupied[row, col].any()
    errs = [errors(amcl.pose, truth)
            for truth, _ in spin(amcl, field, rng, START.copy(), np.zeros(3), 300)]
    late = np.array(errs[40:])
    assert late[:, 0].max() < 0.10 and late[:, 1].max() < 3.0
    assert amcl.converged


def test_kidnapping_is_detected_and_recovered_from():
    amcl, field, rng = make_filter(1, max_particles=5000, lost_beam_fit=0.5,
                                   recovery_alpha_slow=0.001, recovery_alpha_fast=0.1)
    amcl.set_initial_pose(START, [0.01, 0.01, 0.003])
    away = np.array([5.5, 1.0, 2.0])
    log = []
    for truth, _ in spin(amcl, field, rng, START.copy(), np.zeros(3), 600, kidnap_at=150,
                         kidnap_to=away):
        log.append((amcl.updates, amcl.lost_events, *errors(amcl.pose, truth)))
    log = np.array(log)
    kidnap_update = int(150 * 0.05 / 0.2 * 1.01)      # odometry turns 0.2 rad per update
    before = log[(log[:, 0] > 20) & (log[:, 0] < kidnap_update)]
    assert before[:, 2].max() < 0.10 and before[:, 1].max() == 0
    detected = log[log[:, 1] >= 1][0, 0]
    assert detected - kidnap_update <= 6                 # noticed within a few updates
    after = log[log[:, 0] >= detected + 60]
    assert len(after) > 20
    assert after[:, 2].max() < 0.10 and after[:, 3].max() < 3.0


def test_kidnapping_is_detected_from_the_likelihood_alone():
    # no beam-fit check: the filter's own expected per-beam likelihood collapses
    amcl, field, rng = make_filter(1, max_particles=5000, lost_likelihood_ratio=0.5)
    amcl.set_initial_pose(START, [0.01, 0.01, 0.003])
    log = []
    for truth, _ in spin(amcl, field, rng, START.copy(), np.zeros(3), 600, kidnap_at=150,
                         kidnap_to=np.array([5.5, 1.0, 2.0])):
        log.append((amcl.updates, amcl.lost_events, *errors(amcl.pose, truth)))
    log = np.array(log)
    kidnap_update = int(150 * 0.05 / 0.2 * 1.01)
    assert log[log[:, 0] < kidnap_update, 1].max() == 0       # no false alarm before
    detected = log[log[:, 1] >= 1][0, 0]
    assert detected - kidnap_update <= 6 and amcl.lost_reason == "likelihood"
    assert log[-1, 1] == 1                                      # and none after recovery
    after = log[log[:, 0] >= detected + 60]
    assert after[:, 2].max() < 0.10 and after[:, 3].max() < 3.0


def test_divergence_monitor_known_sequences():
    m = DivergenceMonitor(0.5, alpha_slow=0.05, alpha_fast=0.5, updates=3, warmup=5)
    assert not any(m.update(0.1, True) for _ in range(50))      # steady: never
    assert m.fit_ratio == pytest.approx(1.0)
    # a fall to a tenth: after k updates q_fast = 0.01 + 0.09 * 0.5^k, q_slow = 0.01 +
    # 0.09 * 0.95^k; ratio 0.576 at k = 1, 0.356 at k = 2 (the first low update), so
    # the third low update in a row is k = 4
    assert [m.update(0.01, True) for _ in range(4)] == [False, False, False, True]
    assert math.isnan(m.fit_ratio)                              # restarted
    m2 = DivergenceMonitor(0.5, updates=3, warmup=5)
    for _ in range(10):
        m2.update(0.1, True)
    assert not m2.update(0.01, True) and not m2.update(0.01, False)   # not converged
    assert not any(m2.update(0.01, True) for _ in range(5))     # warm-up after restart
    assert not m2.update(float("nan"), True)


def test_beams_on_a_crowd_are_left_out():
    amcl, field, rng = make_filter(5)
    amcl.set_initial_pose(START, [0.01, 0.01, 0.003])
    truth, odom = START.copy(), np.zeros(3)
    # three people walking alongside, 0.8-1.2 m ahead, always in view
    errs = []
    for _ in range(200):
        truth = truth + [0.0, 0.0, 0.05]
        odom = odom + [0.0, 0.0, 0.0505]
        ahead = truth[2] + np.array([-0.3, 0.0, 0.3])
        dist = np.array([0.8, 1.2, 0.9])
        crowd = np.column_stack([truth[0] + dist * np.cos(ahead),
                                 truth[1] + dist * np.sin(ahead), np.full(3, 0.25)])
        scan = cast_scan(field, truth, kinect_angles(160), noise_m=0.01, rng=rng,
                         extra_discs=crowd)
        mask = beams_on_movers(scan, amcl.pose, crowd[:, :2], 0.35)
        if amcl.update(odom, scan, exclude=mask):
            errs.append(errors(amcl.pose, truth))
    errs = np.array(errs)
    assert errs[:, 0].max() < 0.10 and errs[:, 1].max() < 3.0


def test_params_are_validated():
    for bad in (dict(min_particles=0), dict(min_particles=10, max_particles=5),
                dict(pf_err=0.0), dict(alpha3=-1.0), dict(robot_model_type="ackermann"),
                dict(resample_interval=0), dict(recovery_alpha_fast=2.0)):
        with pytest.raises(ValueError):
            AmclParams(**bad)
