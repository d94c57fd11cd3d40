"""Refuge search: analytic cases in a corridor (see apfnav.nav.yielding)."""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.nav.grid import GridMap
from apfnav.nav.potential import inflate
from apfnav.nav.yielding import YieldParams, in_lane, lane_distance, refuge, walker_arrival_s

RES = 0.05


def _corridor(width_m: float, length_m: float = 10.0) -> tuple[GridMap, np.ndarray]:
    rows = int(round((width_m + 0.2) / RES))
    cols = int(round(length_m / RES))
    occ = np.zeros((rows, cols), dtype=bool)
    occ[:2, :] = True
    occ[-2:, :] = True
    grid = GridMap(occ, RES, (0.0, -0.1))
    return grid, inflate(occ, 0.23 / RES).blocked


def test_lane_distance_is_the_distance_to_the_swept_segment():
    pts = np.array([[0.0, 1.0], [5.0, 0.0], [-1.0, 0.0], [2.0, -0.5]])
    d = lane_distance(pts, np.array([0.0, 0.0]), np.array([1.0, 0.0]), horizon_s=4.0)
    np.testing.assert_allclose(d, [1.0, 1.0, 1.0, 0.5])
    still = lane_distance(pts, np.array([0.0, 0.0]), np.array([0.01, 0.0]), horizon_s=4.0)
    np.testing.assert_allclose(still, np.hypot(*pts.T))
    t = walker_arrival_s(np.array([[3.0, 1.0], [-2.0, 0.0]]), np.zeros(2), np.array([0.5, 0.0]))
    np.testing.assert_allclose(t, [6.0, 0.0])


def test_head_on_in_a_2_5_m_corridor_steps_out_of_the_lane_to_the_side():
    grid, blocked = _corridor(2.5)
    robot = np.array([3.0, 1.25])
    walker, v = np.array([6.0, 1.25]), np.array([-1.0, 0.0])
    R = 0.18 + 0.25 + 0.1
    p = YieldParams()
    assert in_lane(robot, walker, v, R, p)
    q = refuge(robot, np.array([1.0, 0.0]), blocked, grid, walker, v, R, 0.5, p)
    assert q is not None
    # outside the lane by the margin, at the nearest such distance (one cell of slack)
    assert lane_distance(q, walker, v, p.horizon_s)[0] >= R + p.margin_m
    assert R + p.margin_m <= abs(q[1] - 1.25) <= R + p.margin_m + 2 * RES
    assert abs(q[0] - robot[0]) <= 2 * RES
    assert not in_lane(q, walker, v, R, p)


def test_no_refuge_in_a_corridor_too_narrow_to_step_aside():
    grid, blocked = _corridor(1.2)
    q = refuge(np.array([3.0, 0.6]), np.array([1.0, 0.0]), blocked, grid,
               np.array([6.0, 0.6]), np.array([-1.0, 0.0]), 0.53, 0.5)
    assert q is None


def test_refuge_must_be_reached_before_the_walker():
    grid, blocked = _corridor(2.5)
    # the walker is 0.9 m away at 1.5 m/s: 0.6 s, too soon to walk 0.68 m at 0.5 m/s
    q = refuge(np.array([3.0, 1.25]), np.array([1.0, 0.0]), blocked, grid,
               np.array([3.9, 1.25]), np.array([-1.5, 0.0]), 0.53, 0.5,
               YieldParams(max_radius_m=0.8))
    assert q is None or np.hypot(*(q - [3.0, 1.25])) / 0.5 < (q[0] - 3.9) / -1.5 + 1e-9 \
        or q[0] > 3.9


def test_pass_a_slower_walker_on_the_side_with_clearance():
    from apfnav.nav.passing import is_overtaking, passing_path

    grid, blocked = _corridor(2.5)
    robot, walker, v = np.array([1.0, 1.25]), np.array([2.5, 1.25]), np.array([0.25, 0.0])
    path = np.array([[1.0, 1.25], [9.5, 1.25]])
    R, speed = 0.53, 0.7
    assert is_overtaking(path[1] - path[0], v, speed)
    assert not is_overtaking(path[1] - path[0], -v, speed)  # head-on is no overtaking
    got = passing_path(robot, path, walker, v, R, speed, blocked, grid)
    assert got is not None
    wp, T = got
    assert T == pytest.approx((1.5 + 2 * R) / (speed - 0.25))
    np.testing.assert_allclose(wp[0], robot)
    np.testing.assert_allclose(wp[-1], path[-1])        # still ends at the goal
    L = R + 0.15
    np.testing.assert_allclose(abs(wp[1, 1] - 1.25), L)  # beside the walker now
    np.testing.assert_allclose(wp[2, 0], 2.5 + 0.25 * T + R)  # ahead of where it will be
    # the robot is level with each waypoint no earlier than the walker could block it:
    # at the time the robot is at wp[2] (T), the walker is R behind it along the line
    assert wp[2, 0] - (2.5 + 0.25 * T) == pytest.approx(R)


def test_no_pass_in_a_corridor_too_narrow():
    from apfnav.nav.passing import passing_path

    grid, blocked = _corridor(1.2)
    got = passing_path(np.array([1.0, 0.6]), np.array([[1.0, 0.6], [9.5, 0.6]]),
                       np.array([2.5, 0.6]), np.array([0.25, 0.0]), 0.53, 0.7, blocked, grid)
    assert got is None
