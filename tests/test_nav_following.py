"""Following limit: keep a walker ahead at the distance where the Kinect still sees it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.nav.following import FollowParams, following_speed_limit

P = FollowParams(distance_m=1.15, gain_1_s=1.0, reach_m=2.0, corridor_margin_m=0.1,
                 min_speed_m_s=0.15)
H = np.array([1.0, 0.0])


def lim(xy, v, params=P, h=H) -> float:
    return following_speed_limit(np.zeros(2), h, np.array([xy]), np.array([v]), 0.2, 0.25,
                                 params)


def test_a_walker_ahead_going_the_same_way_is_matched_at_the_distance() -> None:
    # at exactly distance_m the robot matches the walker's speed along its travel
    assert lim((1.15, 0.0), (0.5, 0.0)) == pytest.approx(0.5)
    # 0.3 m farther: 0.3 m/s more (gain 1/s); 0.3 m closer: 0.3 m/s less
    assert lim((1.45, 0.0), (0.5, 0.0)) == pytest.approx(0.8)
    assert lim((0.85, 0.0), (0.5, 0.0)) == pytest.approx(0.2)
    # only the component along the travel counts: a diagonal walker at 0.5 m/s
    assert lim((1.15, 0.0), (0.5 * math.cos(0.5), 0.5 * math.sin(0.5))) == pytest.approx(
        0.5 * math.cos(0.5))


def test_a_walker_turning_back_stops_the_robot_short_of_the_blind_range() -> None:
    # coming back towards the robot: its speed counts as 0, the distance term alone
    assert lim((1.35, 0.0), (-0.5, 0.0)) == pytest.approx(0.2)
    assert lim((1.0, 0.0), (-0.5, 0.0)) == 0.0


def test_walkers_behind_beside_far_or_standing_do_not_limit() -> None:
    assert lim((-0.9, 0.0), (0.5, 0.0)) == math.inf          # behind
    half = 0.2 + 0.25 + 0.1
    assert lim((1.0, half + 0.01), (0.5, 0.0)) == math.inf    # beside the corridor
    assert lim((1.0, half - 0.01), (0.5, 0.0)) < math.inf
    assert lim((3.2, 0.0), (0.5, 0.0)) == math.inf           # beyond distance + reach
    assert lim((1.0, 0.0), (0.1, 0.0)) == math.inf           # standing: the map's
    assert following_speed_limit(np.zeros(2), None, np.array([[1.0, 0.0]]),
                                 np.array([[0.5, 0.0]]), 0.2, 0.25, P) == math.inf


def test_the_nearest_constraint_wins_among_several_walkers() -> None:
    xy = np.array([[2.0, 0.1], [1.15, 0.0]])
    v = np.array([[0.6, 0.0], [0.3, 0.0]])
    assert following_speed_limit(np.zeros(2), H, xy, v, 0.2, 0.25, P) == pytest.approx(0.3)


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ValueError):
        FollowParams(distance_m=0.0)
    with pytest.raises(ValueError):
        FollowParams(reach_m=-1.0)
