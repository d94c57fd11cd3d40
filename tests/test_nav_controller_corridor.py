"""Pure-pursuit follower with corridor-aware repulsion; smoothness metrics (issue 14)."""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.nav.controller import (
    CONTROLLERS,
    APFController,
    ControllerParams,
    PurePursuitController,
    make_controller,
)
from apfnav.nav.metrics import angle_over_length_rad_m, jerk_rms_m_s3
from testkit import DT_S as DT
from testkit import unicycle_step

R_ROBOT = ControllerParams().robot_radius_m


def corridor(width_m: float, length_m: float = 12.0) -> np.ndarray:
    """Wall points every 5 cm on both sides of a straight corridor along x, centred on y=0."""
    xs = np.arange(-1.0, length_m + 1.0, 0.05)
    h = width_m / 2.0
    return np.concatenate([np.stack([xs, np.full_like(xs, h)], 1),
                           np.stack([xs, np.full_like(xs, -h)], 1)])


def drive(ctrl, start, path, walls, t_max_s=40.0, sense_m=1.5):
    pose = np.asarray(start, float)
    traj, vs = [pose], []
    for _ in range(int(t_max_s / DT)):
        near = walls[np.hypot(*(walls - pose[:2]).T) < sense_m]
        v, w = ctrl.command(pose, path, near, DT)
        vs.append(v)
        pose = unicycle_step(pose, v, w)
        traj.append(pose)
        if ctrl.reached(pose, path[-1]) and v < 1e-9:
            break
    traj = np.array(traj)
    clearance = min(float(np.hypot(*(walls - p[:2]).T).min()) - R_ROBOT for p in traj)
    return traj, np.array(vs), clearance


@pytest.mark.parametrize("width_m, path_y_m, band_rad", [
    (1.1, 0.0, 0.05),    # centred plan, start 0.2 m off it, heading 0.3 rad off
    (1.1, 0.25, 0.05),   # plan hugging one wall (0.12 m surface clearance)
    (0.9, 0.0, 0.12),    # narrow: both walls inside the influence range all the way
])
def test_pure_pursuit_drives_a_corridor_without_weaving(width_m, path_y_m, band_rad):
    path = np.array([[0.0, path_y_m], [10.0, path_y_m]])
    start = (0.3, path_y_m + (0.2 if path_y_m == 0 else -0.2), 0.3)
    traj, vs, clearance = drive(PurePursuitController(), start, path, corridor(width_m))
    assert np.hypot(*(traj[-1, :2] - path[-1])) <= ControllerParams().goal_tolerance_m
    assert clearance > 0.0
    settled = traj[:, 0] > 2.5
    assert np.abs(traj[settled, 2]).max() < band_rad
    # the whole drive including the initial correction, then the settled part
    assert angle_over_length_rad_m(traj[:, :2], traj[:, 2]) < 0.3
    assert angle_over_length_rad_m(traj[settled, :2], traj[settled, 2]) < 0.03
    # no stop-and-go: the speed stays at the limit between the ramp and the goal zone
    cruise = (traj[1:, 0] > 2.5) & (traj[1:, 0] < 9.0)
    assert vs[cruise].min() > 0.9 * ControllerParams().max_speed_m_s


def test_pure_pursuit_curvature_is_coulters_arc():
    P = ControllerParams()
    c = PurePursuitController(P)
    # on a straight path along x, 0.1 m to its right, heading along it: target at
    # (lookahead, +0.1) in the robot frame; kappa = 2 y / (x^2 + y^2)
    kappa = 2 * 0.1 / (P.pursuit_lookahead_m ** 2 + 0.1 ** 2)
    c.reset(v_m_s=P.max_speed_m_s, omega_rad_s=P.max_speed_m_s * kappa)
    v, w = c.command((2.0, -0.1, 0.0), np.array([[0.0, 0.0], [10.0, 0.0]]), None, DT)
    assert v == pytest.approx(P.max_speed_m_s)
    assert w == pytest.approx(P.max_speed_m_s * kappa)
    assert c.target_m == pytest.approx([2.0 + P.pursuit_lookahead_m, 0.0])


def test_across_correction_is_bounded_and_pushes_away_from_the_near_wall():
    P = ControllerParams()
    c = PurePursuitController(P)
    wall = np.stack([np.arange(0.0, 4.0, 0.05), np.full(80, 0.30)], 1)  # 0.12 m from the disc
    path = np.array([[0.0, 0.0], [10.0, 0.0]])
    for _ in range(200):
        c.command((2.0, 0.0, 0.0), path, wall, DT)
    assert c.correction_m == pytest.approx(-P.max_correction_m)  # saturated, to the right
    assert c.target_m[1] == pytest.approx(-P.max_correction_m)


def test_an_obstacle_ahead_only_brakes_along_the_path():
    P = ControllerParams()
    c = PurePursuitController(P)
    post = np.array([[2.45, 0.0]])  # straight ahead, 0.27 m to the disc's front
    c.reset(v_m_s=P.max_speed_m_s)
    v, w = c.command((2.0, 0.0, 0.0), np.array([[0.0, 0.0], [10.0, 0.0]]), post, DT)
    assert w == pytest.approx(0.0)
    assert v < P.max_speed_m_s


def test_controller_registry():
    assert set(CONTROLLERS) == {"apf", "pure_pursuit"}
    assert type(make_controller("apf")) is APFController
    assert isinstance(make_controller("pure_pursuit"), PurePursuitController)
    with pytest.raises(ValueError, match="pure_pursuit"):
        make_controller("dwa")


def test_angle_over_length_known_answers():
    th = np.linspace(0.0, 2 * np.pi, 2001)
    circle = 2.0 * np.stack([np.cos(th), np.sin(th)], 1)
    # a circle of radius R turns 2 pi over 2 pi R: 1/R
    assert angle_over_length_rad_m(circle) == pytest.approx(0.5, rel=1e-3)
    assert angle_over_length_rad_m(circle, th + np.pi / 2) == pytest.approx(0.5, rel=1e-5)
    line = np.stack([np.linspace(0, 5, 50), np.zeros(50)], 1)
    assert angle_over_length_rad_m(line) == 0.0
    zigzag = np.array([[0, 0], [1, 1], [2, 0], [3, 1]], float)  # 2 turns of pi/2, 3 sqrt 2 m
    assert angle_over_length_rad_m(zigzag) == pytest.approx(np.pi / (3 * np.sqrt(2)))
    assert angle_over_length_rad_m(np.zeros((5, 2))) == 0.0


def test_jerk_rms_known_answers():
    t = np.linspace(0.0, 3.0, 91)
    assert jerk_rms_m_s3(t, 0.2 + 0.1 * t) == pytest.approx(0.0, abs=1e-9)
    assert jerk_rms_m_s3(t, t ** 2) == pytest.approx(2.0)
    assert jerk_rms_m_s3(t[:2], t[:2]) == 0.0
    with pytest.raises(ValueError):
        jerk_rms_m_s3(t[::-1], t)
