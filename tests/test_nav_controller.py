"""APF local controller: known answers and closed-loop unicycle runs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.nav.controller import (
    APFController,
    ControllerParams,
    free_distance_ahead,
    point_ahead,
    project_on_path,
    repulsive_force,
    wrap_angle,
)
from testkit import DT_S as DT
from testkit import unicycle_step


def run(ctrl: APFController, pose, path, obstacles=None, t_max_s=60.0, sense_m=1.5):
    pose = np.asarray(pose, float)
    obstacles = np.zeros((0, 2)) if obstacles is None else np.asarray(obstacles, float)
    traj, cmds = [pose], []
    for _ in range(int(t_max_s / DT)):
        near = obstacles[np.hypot(*(obstacles - pose[:2]).T) < sense_m] if len(obstacles) \
            else obstacles
        v, w = ctrl.command(pose, path, near, DT)
        cmds.append((v, w))
        pose = unicycle_step(pose, v, w)
        traj.append(pose)
        if ctrl.reached(pose, path[-1]) and abs(v) < 1e-9:
            break
    return np.array(traj), np.array(cmds)


def test_straight_path_reaches_max_speed_after_the_ramp_and_drives_straight():
    P = ControllerParams()
    c = APFController(P)
    path = np.array([[0.0, 0.0], [10.0, 0.0]])
    pose = np.array([0.0, 0.0, 0.0])
    vs = []
    for _ in range(60):
        v, w = c.command(pose, path, None, DT)
        vs.append(v)
        assert w == 0.0
        pose = unicycle_step(pose, v, w)
    ramp = int(round(P.max_speed_m_s / (P.max_accel_m_s2 * DT)))  # 15 ticks
    assert vs[:ramp] == pytest.approx([P.max_accel_m_s2 * DT * (k + 1) for k in range(ramp)])
    assert vs[ramp:] == pytest.approx([P.max_speed_m_s] * (60 - ramp))
    assert pose[1] == 0.0 and pose[2] == 0.0


def test_obstacle_to_the_left_turns_right_and_to_the_right_turns_left():
    path = np.array([[0.0, 0.0], [5.0, 0.0]])
    for side, sign in ((+1, -1), (-1, +1)):
        c = APFController()
        c.reset(v_m_s=0.4)
        _, w = c.command((0.0, 0.0, 0.0), path, np.array([[0.35, 0.2 * side]]), DT)
        assert np.sign(w) == sign
        assert c.min_clearance_m == pytest.approx(math.hypot(0.35, 0.2) - 0.18)


def test_repulsion_is_khatibs_formula_and_zero_outside_influence():
    f, rho = repulsive_force(np.zeros(2), np.array([[0.0, 0.4]]), k_rep=0.02,
                             influence_m=0.3, robot_radius_m=0.18)
    r = 0.4 - 0.18
    assert rho == pytest.approx(r)
    assert f == pytest.approx([0.0, -0.02 * (1 / r - 1 / 0.3) / r ** 2])
    f, rho = repulsive_force(np.zeros(2), np.array([[0.0, 0.5]]), 0.02, 0.3, 0.18)
    assert (f == 0).all() and rho == pytest.approx(0.32)
    f, rho = repulsive_force(np.zeros(2), np.zeros((0, 2)), 0.02, 0.3, 0.18)
    assert (f == 0).all() and rho == math.inf


def test_goal_behind_turns_in_place():
    c = APFController()
    v, w = c.command((0.0, 0.0, 0.0), np.array([[0.0, 0.0], [-3.0, 0.1]]), None, DT)
    assert v == 0.0 and w > 0  # rate-limited towards +omega_max (goal slightly to the left)
    for _ in range(30):
        v, w = c.command((0.0, 0.0, 0.0), np.array([[0.0, 0.0], [-3.0, 0.1]]), None, DT)
    assert v == 0.0 and w == pytest.approx(c.params.max_omega_rad_s)


def test_limits_hold_for_random_situations():
    rng = np.random.default_rng(11)
    P = ControllerParams(max_speed_m_s=0.4, max_omega_rad_s=1.5, max_accel_m_s2=0.8,
                         max_alpha_rad_s2=3.0)
    c = APFController(P)
    prev_v, prev_w = 0.0, 0.0
    for _ in range(2000):
        pose = rng.uniform([-2, -2, -math.pi], [2, 2, math.pi])
        path = rng.uniform(-3, 3, (rng.integers(1, 5), 2))
        obs = rng.uniform(-3, 3, (rng.integers(0, 30), 2))
        scale = float(rng.choice([0.3, 1.0, 1.4]))
        v, w = c.command(pose, path, obs, DT, speed_scale=scale)
        # the cap is approached no faster than the deceleration limit allows
        assert 0.0 <= v <= max(P.max_speed_m_s * scale, prev_v - P.max_accel_m_s2 * DT) + 1e-12
        assert v <= P.max_speed_m_s * 1.4 + 1e-12
        assert abs(w) <= P.max_omega_rad_s + 1e-12
        assert abs(v - prev_v) <= P.max_accel_m_s2 * DT + 1e-12
        assert abs(w - prev_w) <= P.max_alpha_rad_s2 * DT + 1e-12
        prev_v, prev_w = v, w


def test_reaches_the_goal_on_an_empty_map_and_stops():
    c = APFController()
    path = np.array([[0.0, 0.0], [2.0, 1.0], [4.0, -1.0], [6.0, 0.0]])
    traj, cmds = run(c, (0.0, 0.0, math.pi / 2), path, t_max_s=60)
    assert c.reached(traj[-1], path[-1])
    assert cmds[-1][0] == 0.0
    length = np.hypot(*np.diff(path, axis=0).T).sum()
    # roughly nominal speed: within 1.6x of length / v_max plus the ramps and the initial turn
    assert len(cmds) * DT < 1.6 * length / c.params.max_speed_m_s + 3.0


def test_passes_a_wall_gap_without_touching():
    gap_half = 0.4
    ys = np.arange(-3.0, 3.0001, 0.02)
    wall = np.array([[2.0, y] for y in ys if abs(y) >= gap_half])
    path = np.array([[0.0, -1.0], [1.5, 0.0], [2.5, 0.0], [4.0, 1.0]])
    c = APFController()
    traj, cmds = run(c, (0.0, -1.0, 0.0), path, wall)
    assert c.reached(traj[-1], path[-1])
    dmin = min(np.hypot(*(wall - p[:2]).T).min() for p in traj)
    assert dmin > c.params.robot_radius_m
    # no stalls: it never stops to turn in place on the way
    assert (cmds[20:-20, 0] > 0).all()


def test_repulsion_deviates_around_a_post_beside_the_path():
    post = np.array([[2.0, 0.12]])  # 12 cm left of the path: in the robot's swept corridor
    path = np.array([[0.0, 0.0], [4.0, 0.0]])
    plain = APFController(ControllerParams(k_rep=0.0))
    traj_plain, _ = run(plain, (0.0, 0.0, 0.0), path, post, t_max_s=20.0)
    apf = APFController()
    traj_apf, _ = run(apf, (0.0, 0.0, 0.0), path, post, t_max_s=20.0)
    # without repulsion it brakes and stands in front of the post; with it, it goes round
    assert not plain.reached(traj_plain[-1], path[-1])
    assert np.hypot(*(traj_plain[:, :2] - post).T).min() > 0.18
    assert apf.reached(traj_apf[-1], path[-1])
    assert np.hypot(*(traj_apf[:, :2] - post).T).min() > 0.18


def test_path_helpers():
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    seg, frac, q = project_on_path(path, np.array([1.0, 0.5]))
    assert (seg, frac) == (0, 0.5) and q == pytest.approx([1.0, 0.0])
    assert point_ahead(path, 0, 0.5, 1.5) == pytest.approx([2.0, 0.5])
    assert point_ahead(path, 0, 0.5, 10.0) == pytest.approx([2.0, 2.0])
    assert wrap_angle(3 * math.pi) == pytest.approx(-math.pi)


def test_bad_parameters_raise():
    with pytest.raises(ValueError, match="max_speed_m_s"):
        ControllerParams(max_speed_m_s=0.0)
    with pytest.raises(ValueError, match="dt_s"):
        APFController().command((0, 0, 0), np.array([[1.0, 0.0]]), None, 0.0)
    with pytest.raises(ValueError, match="waypoints_m"):
        APFController().command((0, 0, 0), np.zeros((0, 2)), None, DT)


def test_advance_index_skips_passed_waypoints_only():
    c = APFController()
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    assert c.advance_index((0.5, 0.1, 0.0), path, 1) == 1
    assert c.advance_index((1.5, 0.1, 0.0), path, 1) == 2
    assert c.advance_index((1.95, 0.0, 0.0), path, 1) == 3  # within tolerance of (2, 0)
    assert c.advance_index((2.0, 1.95, 0.0), path, 1) == 3  # the last is never passed
    assert c.advance_index((0.0, 0.0, 0.0), path, 2) == 2   # never goes back


def test_brakes_and_stands_before_a_wall_across_the_path():
    wall = np.array([[2.0, y] for y in np.arange(-1.0, 1.0001, 0.02)])
    path = np.array([[0.0, 0.0], [4.0, 0.0]])  # straight through the wall
    c = APFController()
    traj, cmds = run(c, (0.0, 0.0, 0.0), path, wall, t_max_s=10.0, sense_m=0.7)
    gap = 2.0 - traj[:, 0].max() - c.params.robot_radius_m
    assert 0.0 < gap <= c.params.stop_margin_m + 0.02
    assert cmds[-30:, 0] == pytest.approx(0.0)
    assert (cmds[:, 0] <= cmds[:, 0].max()).all() and cmds[:, 0].max() == pytest.approx(0.5)


def test_free_distance_ahead_known_answers():
    r = 0.18
    p = np.zeros(2)
    assert free_distance_ahead(p, 0.0, np.array([[1.0, 0.0]]), r) == pytest.approx(0.82)
    assert free_distance_ahead(p, 0.0, np.array([[1.0, 0.1]]), r) == pytest.approx(
        1.0 - math.sqrt(r * r - 0.01))
    assert free_distance_ahead(p, 0.0, np.array([[1.0, 0.2], [-1.0, 0.0]]), r) == math.inf
    assert free_distance_ahead(p, math.pi / 2, np.array([[0.0, 0.5]]), r) == pytest.approx(0.32)
    assert free_distance_ahead(p, 0.0, np.array([[0.1, 0.0]]), r) == 0.0
