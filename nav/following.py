"""Following a walker ahead: stay far enough back to keep it in the depth camera's range.

A walker who goes the robot's way and is followed closely stands, to the Kinect,
inside its 0.8 m minimum range: the depth image has no return from it, its track
coasts on in a straight line, and when the walker stops or turns back (the end of
a pacer's beat, a person who changes their mind) the robot learns of it only by
contact. So the robot keeps each walker that is ahead of it, in its swept
corridor, at least ``distance_m`` away (centre to centre; default the camera's
minimum range plus a walker radius plus ``margin_m``, the nearest distance at
which the walker's near side is still measured), matching its speed there:

    v_max = max(u, 0) + gain_1_s * (d - distance_m),   clipped to >= 0

with ``d`` the centre distance to the walker and ``u = v_w . h`` its speed along
the robot's direction of travel ``h``. A walker counts when it is ahead
(``(p - x) . h > 0``), within ``reach_m`` of ``distance_m``, and its line offset
``|(p - x) x h|`` is below robot radius + walker radius + ``corridor_margin_m``
(a walker beside the corridor, as one being passed, does not hold the robot back).
Walkers slower than ``min_speed_m_s`` are left to the map: a standing person is
mapped as a static object and planned around. Passing a slower walker
(:mod:`apfnav.nav.passing`) moves the robot out of the walker's corridor, which
ends the limit.

Pure NumPy; metres, seconds, world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FollowParams:
    """See the module docstring (m, s, m/s)."""

    distance_m: float = 1.15
    """Centre distance kept to a walker ahead."""
    gain_1_s: float = 1.0
    """Speed per metre of distance beyond ``distance_m`` (1/s)."""
    reach_m: float = 2.0
    """Walkers farther than ``distance_m + reach_m`` are ignored."""
    corridor_margin_m: float = 0.1
    """Added to robot + walker radius for the corridor half-width."""
    min_speed_m_s: float = 0.15
    """Slower tracks are left to the map (see the module docstring)."""

    def __post_init__(self) -> None:
        for name in ("distance_m", "gain_1_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("reach_m", "corridor_margin_m", "min_speed_m_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")


def following_speed_limit(robot_xy_m: np.ndarray, travel_dir: np.ndarray | None,
                          walkers_xy_m: np.ndarray, walkers_v_m_s: np.ndarray,
                          robot_radius_m: float, walker_radius_m: float,
                          params: FollowParams = FollowParams()) -> float:
    """The speed limit (m/s) that keeps walkers ahead at ``distance_m``; ``inf`` if none.

    Parameters
    ----------
    robot_xy_m: (2,) robot position (m).
    travel_dir: (2,) unit direction of travel, or ``None`` (no limit).
    walkers_xy_m, walkers_v_m_s: (N, 2) walker positions (m) and velocities (m/s).
    robot_radius_m, walker_radius_m: disc radii (m).
    """
    if travel_dir is None:
        return math.inf
    p = np.asarray(walkers_xy_m, float).reshape(-1, 2)
    v = np.asarray(walkers_v_m_s, float).reshape(-1, 2)
    if not len(p):
        return math.inf
    h = np.asarray(travel_dir, float)
    d = p - np.asarray(robot_xy_m, float)
    ahead = d @ h
    lateral = np.abs(d[:, 0] * h[1] - d[:, 1] * h[0])
    dist = np.hypot(d[:, 0], d[:, 1])
    speed = np.hypot(v[:, 0], v[:, 1])
    half = robot_radius_m + walker_radius_m + params.corridor_margin_m
    sel = ((ahead > 0) & (lateral < half) & (dist <= params.distance_m + params.reach_m)
           & (speed >= params.min_speed_m_s))
    if not sel.any():
        return math.inf
    u = np.maximum(v[sel] @ h, 0.0)
    lim = u + params.gain_1_s * (dist[sel] - params.distance_m)
    return float(max(lim.min(), 0.0))
