"""Odometry from ticks: exact kinematics, int32 wrap, and the alpha-model covariance."""

import math

import numpy as np
import pytest
from apfnav.robot.drive import WheelFeedback, WheelParams
from apfnav.robot.odometry import Odometry, sample_motion_odometry, tick_delta

W = WheelParams()
M_PER_TICK = W.radius_m * W.rad_per_tick


def fb(left: int, right: int, t_us: int = 0) -> WheelFeedback:
    return WheelFeedback(t_us, left, right)


def feed(odo: Odometry, d_left_m: np.ndarray, d_right_m: np.ndarray, start=(0, 0)) -> None:
    """Feed cumulative ticks of the given per-sample wheel travels (m)."""
    tl, tr = np.cumsum(d_left_m), np.cumsum(d_right_m)
    odo.update(fb(*start))
    for a, b in zip(tl, tr, strict=True):
        odo.update(fb(start[0] + int(round(a / M_PER_TICK)), start[1] + int(round(b / M_PER_TICK))))


def test_first_sample_initialises_without_motion():
    odo = Odometry(W, x0=(1.0, 2.0, 0.5))
    pose = odo.update(fb(123456, -98765))
    assert (pose.x_m, pose.y_m, pose.theta_rad) == (1.0, 2.0, 0.5)


def test_straight_line_exact():
    odo = Odometry(W)
    n = int(round(1.0 / M_PER_TICK))           # ticks for 1 m
    odo.update(fb(0, 0))
    for k in range(1, 101):
        odo.update(fb(k * n // 100, k * n // 100))
    assert odo.pose.x_m == pytest.approx(n * M_PER_TICK, abs=1e-12)
    assert odo.pose.y_m == 0.0 and odo.pose.theta_rad == 0.0


def test_turn_on_the_spot_half_turn():
    odo = Odometry(W)
    arc = math.pi * W.separation_m / 2          # each wheel's travel for pi rad
    n = int(round(arc / M_PER_TICK))
    odo.update(fb(0, 0))
    odo.update(fb(-n, n))
    assert abs(odo.pose.theta_rad) == pytest.approx(math.pi, abs=2 * M_PER_TICK / W.separation_m)
    assert math.hypot(odo.pose.x_m, odo.pose.y_m) < 1e-12


def test_arc_matches_circle():
    """Constant curvature: radius R, quarter circle -> (R, R, pi/2) (midpoint rule error tiny)."""
    R = 0.5
    theta = math.pi / 2
    n = 400
    dl = np.full(n, (R - W.separation_m / 2) * theta / n)
    dr = np.full(n, (R + W.separation_m / 2) * theta / n)
    odo = Odometry(W)
    feed(odo, dl, dr)
    assert odo.pose.x_m == pytest.approx(R, abs=2e-4)
    assert odo.pose.y_m == pytest.approx(R, abs=2e-4)
    assert odo.pose.theta_rad == pytest.approx(theta, abs=1e-3)


def test_int32_wrap_is_seamless():
    start = (2**31 - 50, -(2**31) + 50)
    a, b = Odometry(W), Odometry(W)
    d = np.full(20, 10 * M_PER_TICK)
    feed(a, d, -d, start=(0, 0))
    # the same motion across the int32 boundary (left wraps up, right wraps down)
    b.update(fb(*start))
    for k in range(1, 21):
        left = ((start[0] + 10 * k + 2**31) % 2**32) - 2**31
        right = ((start[1] - 10 * k + 2**31) % 2**32) - 2**31
        b.update(fb(left, right))
    assert b.pose == a.pose
    assert tick_delta(-(2**31), 2**31 - 1) == 1


def test_straight_line_variance_is_alpha3_model():
    """Known answer: alphas (0, 0, a3, 0), 2 m in 0.2 m keys -> var_x = 10 a3 0.2^2."""
    a3 = 0.01
    odo = Odometry(W, alphas=(0, 0, a3, 0), key_distance_m=0.195)
    d = np.full(200, 0.01)                     # 200 x 1 cm = 2 m, keys every 20 samples
    feed(odo, d, d)
    P = odo.covariance
    assert P[0, 0] == pytest.approx(10 * a3 * 0.2 ** 2, rel=2e-3)
    assert P[1, 1] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("curvature", [0.0, 0.8])
def test_covariance_matches_monte_carlo_of_motion_model(curvature):
    """The propagated covariance equals the spread of poses sampled from the same model."""
    alphas = (0.02, 0.004, 0.01, 0.002)
    key = 0.195
    step = 0.01
    n_keys = 10
    theta_step = curvature * step
    dl = np.full(20 * n_keys, step - theta_step * W.separation_m / 2)
    dr = np.full(20 * n_keys, step + theta_step * W.separation_m / 2)
    odo = Odometry(W, alphas=alphas, key_distance_m=key, key_angle_rad=10.0)
    feed(odo, dl, dr)
    # the same 10 key segments: a 0.2 m arc with turn dth is rot1 = rot2 = dth / 2,
    # trans = chord = 2 (s / dth) sin(dth / 2)
    rng = np.random.default_rng(7)
    poses = np.zeros((40000, 3))
    # the odometry sees rounded ticks: use its own segment motion for the samples
    seg_l = np.round(np.cumsum(dl) / M_PER_TICK)
    seg_r = np.round(np.cumsum(dr) / M_PER_TICK)
    for k in range(n_keys):
        i1 = 20 * (k + 1) - 1
        i0 = 20 * k - 1
        l = (seg_l[i1] - (seg_l[i0] if k else 0)) * M_PER_TICK
        r = (seg_r[i1] - (seg_r[i0] if k else 0)) * M_PER_TICK
        s, dth = (l + r) / 2, (r - l) / W.separation_m
        chord = s if dth == 0 else 2 * s / dth * math.sin(dth / 2)
        poses = sample_motion_odometry(poses, dth / 2, chord, dth / 2, alphas, rng)
    sample = np.cov(poses.T)
    P = odo.covariance
    for i in range(3):
        assert P[i, i] == pytest.approx(sample[i, i], rel=0.06), (i, P, sample)
    # the x-y / y-theta correlations too (linearisation is excellent at these noise levels)
    assert P[1, 2] == pytest.approx(sample[1, 2], rel=0.08, abs=1e-5)


def test_covariance_grows_with_distance():
    odo = Odometry(W)
    d = np.full(300, 0.01)
    feed(odo, d, d)
    traces = []
    for _ in range(3):
        traces.append(np.trace(odo.covariance))
        feed(odo, d, d, start=odo._last)
    assert traces[0] < traces[1] < traces[2]


@pytest.mark.parametrize("kwargs, name", [({"alphas": (0.1, -1, 0, 0)}, "alphas"),
                                          ({"alphas": (0.1, 0.1)}, "alphas"),
                                          ({"x0": (0, 0)}, "x0"),
                                          ({"key_distance_m": 0}, "key_distance_m")])
def test_bad_parameters_named(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Odometry(W, **kwargs)
