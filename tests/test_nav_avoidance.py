"""Avoidance: speed scaling from conflict-zone timing, local replanning windows."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.nav.avoidance import (
    AvoidanceParams,
    LocalReplanParams,
    MoverIntrusion,
    arc_length_to,
    choose_scale,
    decide,
    replan_window,
    scale_bounds,
)
from apfnav.nav.grid import GridMap

PATH = np.array([[0.0, 0.0], [10.0, 0.0]])
V = 0.5
P = AvoidanceParams(lead_time_s=8.0, speed_scale_min=0.3, speed_scale_max=1.4,
                    robot_radius_m=0.18, clearance_m=0.1)
R = 0.18 + 0.25 + 0.1  # conflict radius


def crossing(time_s: float) -> MoverIntrusion:
    """A mover crossing the path at x = 2 m going +y at 0.5 m/s."""
    return MoverIntrusion(time_s, (2.0, 0.0), 0.25, (0.0, 0.5))


def min_separation(scale: float, c: MoverIntrusion, t_end: float = 20.0) -> float:
    """Simulate the robot along PATH at scale * V and the mover at constant velocity."""
    t = np.linspace(0.0, t_end, 200001)
    robot = np.stack([scale * V * t, np.zeros_like(t)], axis=1)
    v = np.asarray(c.mover_velocity_m_s)
    mover = np.asarray(c.point_m) + (t - c.time_s)[:, None] * v
    return float(np.hypot(*(robot - mover).T).min())


def test_slow_down_to_let_the_mover_pass():
    c = crossing(4.0)
    d = decide(c, PATH, V, P)
    # mover in the disc during 4 -+ R/0.5; robot at nominal during (2 -+ R)/0.5: overlap
    assert d.mover_window_s == pytest.approx((4 - R / 0.5, 4 + R / 0.5))
    assert d.k_fast == pytest.approx((2 + R) / (V * (4 - R / 0.5)))   # 1.72 > 1.4
    assert d.k_slow == pytest.approx((2 - R) / (V * (4 + R / 0.5)))   # 0.581
    assert d.action == "slow_down" and d.scale == pytest.approx(d.k_slow)
    assert d.arc_length_m == pytest.approx(2.0) and d.path_offset_m == pytest.approx(0.0)
    # closed loop: at the chosen scale the two stay at least R apart; at nominal they do not
    assert min_separation(d.scale, c) >= R - 1e-3
    assert min_separation(1.0, c) < R


def test_speed_up_to_pass_first_when_that_is_closer_to_one():
    c = crossing(5.0)
    d = decide(c, PATH, V, P)
    assert d.k_fast == pytest.approx((2 + R) / (V * (5 - R / 0.5)))  # 1.28
    assert d.k_slow == pytest.approx((2 - R) / (V * (5 + R / 0.5)))  # 0.49: farther from 1
    assert d.action == "speed_up" and d.scale == pytest.approx(d.k_fast)
    assert min_separation(d.scale, c) >= R - 1e-3
    assert min_separation(1.0, c) < R


def test_no_action_when_the_nominal_speed_is_safe_or_beyond_the_lead_time():
    late = decide(crossing(10.0), PATH, V, P)
    assert late.action == "none" and late.scale == 1.0 and late.k_fast < 1.0
    far = decide(crossing(4.0), PATH, V, AvoidanceParams(lead_time_s=3.0))
    assert far.action == "none" and far.scale == 1.0


def test_replan_when_no_scale_in_bounds_works():
    grid = GridMap(np.zeros((40, 100), bool), 0.1)  # 10 m x 4 m
    path = np.array([[0.0, 2.0], [10.0, 2.0]])
    c = MoverIntrusion(4.0, (2.0, 2.0), 0.25, (0.0, 0.5))
    params = AvoidanceParams(lead_time_s=8.0, speed_scale_min=0.9, speed_scale_max=1.1,
                             robot_radius_m=0.18, clearance_m=0.12)
    d = decide(c, path, V, params, grid)
    assert d.action == "replan" and d.scale == 1.0
    w = d.window
    D = 2 * (0.18 + 0.25)
    assert w.axis == pytest.approx((0.0, 1.0))
    assert w.half_along_m == pytest.approx(2 * D) and w.half_across_m == pytest.approx(D)
    # x in [2 - 0.86, 2 + 0.86] -> cols 11..28; y in [0.28, 3.72] -> rows 2..37
    assert w.cells == (11, 2, 29, 38)
    # mover corridor: cell centres within 0.37 m of x = 2 (8 columns) over the window's rows
    cols = sorted(set(w.blocked_cells[:, 0].tolist()))
    assert cols == list(range(16, 24))
    assert len(w.blocked_cells) == 8 * 34  # centres y in [0.35, 3.65]
    assert w.entry_m == pytest.approx((2 - D, 2.0), abs=0.02)
    assert w.exit_m == pytest.approx((2 + D, 2.0), abs=0.02)
    assert (w.entry_index, w.exit_index) == (0, 1)
    assert w.mask(grid.shape).sum() == (29 - 11) * (38 - 2)
    # without local replanning (or without a grid) the robot stops
    assert decide(c, path, V, AvoidanceParams(speed_scale_min=0.9, speed_scale_max=1.1,
                                               lead_time_s=8.0,
                                               local_replan=LocalReplanParams(enabled=False)),
                  grid).action == "stop"


def test_a_standing_mover_blocks_for_ever_so_only_replanning_helps():
    c = MoverIntrusion(2.0, (2.0, 0.0), 0.3, (0.0, 0.0))
    grid = GridMap(np.zeros((40, 100), bool), 0.1, (0.0, -2.0))
    d = decide(c, PATH, V, P, grid)
    assert d.mover_window_s == (-math.inf, math.inf)
    assert d.action == "replan"
    assert d.window.axis == pytest.approx((1.0, 0.0))  # robot's heading
    # a disc of radius 0.4 m around the point, clipped to the window
    xy = grid.cell_to_world(d.window.blocked_cells)
    assert (np.hypot(*(xy - [2.0, 0.0]).T) <= 0.3 + 0.1 + 1e-9).all()
    assert len(xy) == pytest.approx(math.pi * 0.4 ** 2 / 0.01, rel=0.15)


def test_window_sizes_clip_to_bounds_and_grid():
    grid = GridMap(np.zeros((20, 20), bool), 0.1)
    big = MoverIntrusion(1.0, (0.25, 0.25), 2.0, (1.0, 0.0))
    w = replan_window(big, grid, AvoidanceParams(local_replan=LocalReplanParams(max_half_m=1.0)))
    assert w.half_along_m == 1.0 and w.half_across_m == 1.0
    assert w.cells == (0, 7, 13, 20)  # x, y in [-0.75, 1.25], clipped to the grid


def test_predictor_window_is_used_when_given():
    c = MoverIntrusion(4.0, (2.0, 0.0), 0.25, (0.0, 0.5), window_s=(3.5, 4.5))
    d = decide(c, PATH, V, P)
    assert d.mover_window_s == (3.5, 4.5)
    assert d.k_slow == pytest.approx((2 - R) / (V * 4.5))


def test_scale_bounds_and_choice_edge_cases():
    assert scale_bounds(0.3, V, (1.0, 2.0), R)[1] == -math.inf  # robot already in the disc
    assert scale_bounds(2.0, V, (-1.0, 2.0), R)[0] == math.inf  # mover already there
    assert choose_scale(0.8, 0.5, 0.3, 1.4) == 1.0
    assert choose_scale(2.0, 0.2, 0.3, 1.4) is None
    assert choose_scale(1.2, 0.9, 0.3, 1.4) == pytest.approx(0.9)
    assert choose_scale(1.05, 0.5, 0.3, 1.4) == pytest.approx(1.05)
    with pytest.raises(ValueError, match="speed_m_s"):
        scale_bounds(1.0, 0.0, (1.0, 2.0), R)
    with pytest.raises(ValueError, match="speed_scale_min"):
        AvoidanceParams(speed_scale_min=1.2)


def test_arc_length_along_a_bent_path():
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 3.0]])
    s, off = arc_length_to(path, (2.5, 1.0))
    assert s == pytest.approx(3.0) and off == pytest.approx(0.5)
    assert arc_length_to(path[:1], (3.0, 4.0)) == (0.0, 5.0)


def test_blocked_mask_matches_cells():
    grid = GridMap(np.zeros((40, 100), bool), 0.1)
    w = replan_window(MoverIntrusion(2.0, (5.0, 2.0), 0.25, (0.5, 0.0)), grid, P)
    m = w.blocked_mask(grid.shape)
    assert m.sum() == len(w.blocked_cells)
    assert m[w.blocked_cells[:, 1], w.blocked_cells[:, 0]].all()


def _cv_prediction(pose, goal, v_nom, m0, mv, t, r_sum, horizon_s=4.0, step_s=0.1):
    """Test-side predictor: the robot along its straight path at the nominal
    speed against a constant-velocity mover; the first time they are closer
    than ``r_sum``, with the point where the mover crosses the path."""
    p = np.asarray(pose[:2], float)
    d = np.asarray(goal, float) - p
    L = float(np.hypot(*d))
    u = d / max(L, 1e-9)
    for tau in np.arange(0.0, horizon_s, step_s):
        rp = p + u * min(v_nom * tau, L)
        mp = m0 + mv * (t + tau)
        if np.hypot(*(rp - mp)) < r_sum:
            return MoverIntrusion(float(tau), (float(mp[0]), float(rp[1])), 0.25, tuple(mv))
    return None


@pytest.mark.parametrize("avoid", [False, True])
def test_closed_loop_with_the_controller_avoids_a_crossing_mover(avoid):
    from apfnav.nav.controller import APFController

    dt = 1.0 / 30.0
    goal = np.array([8.0, 0.0])
    path = np.array([[0.0, 0.0], goal])
    m0, mv = np.array([4.0, -4.1]), np.array([0.0, 0.5])  # reaches the path with the robot
    ctrl = APFController()
    params = AvoidanceParams(lead_time_s=3.0)
    pose = np.zeros(3)
    scale, d_min, actions = 1.0, math.inf, set()
    for k in range(int(40 / dt)):
        t = k * dt
        if avoid:
            pc = _cv_prediction(pose, goal, 0.5, m0, mv, t, R)
            if pc is None:
                scale = 1.0
            else:
                d = decide(pc, np.vstack([pose[:2], goal]), 0.5, params)
                actions.add(d.action)
                if d.action != "none":
                    scale = d.scale
        v, w = ctrl.command(pose, path, None, dt, speed_scale=scale)
        pose = pose + [v * dt * math.cos(pose[2]), v * dt * math.sin(pose[2]), w * dt]
        d_min = min(d_min, float(np.hypot(*(pose[:2] - (m0 + mv * (t + dt))))))
        if ctrl.reached(pose, goal):
            break
    assert ctrl.reached(pose, goal)
    contact = 0.18 + 0.25
    if avoid:
        assert "slow_down" in actions
        assert d_min > contact
    else:
        assert d_min < contact
