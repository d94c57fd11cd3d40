"""Synthetic rooms and scans for tests and benchmarks (ground truth by ray casting).

``cast_scan`` marches every beam through the occupancy grid in steps of
``resolution / 4`` and returns the distance to the first occupied cell (``inf``
past ``range_max_m``): exact to a quarter cell, which is all the likelihood
field resolves.
"""

from __future__ import annotations

import math

import numpy as np
from apfnav.localization.amcl import Amcl, AmclParams
from apfnav.localization.field import LikelihoodField
from apfnav.localization.scan import Scan
from apfnav.robot.odometry import wrap_angle

KINECT_PARAMS = dict(alpha1=0.02, alpha2=0.02, alpha3=0.02, alpha4=0.02, sigma_hit=0.1)
"""Filter parameters tuned for a Kinect-class scan (57 deg, 4 m; docs/localization.md):
odometry noise matched to the base, a sharper ``sigma_hit`` for its few-cm range noise."""
ROOM_START = np.array([1.5, 1.5, 0.3])
"""A start pose (x_m, y_m, theta_rad) in :func:`l_room` with walls in view."""


def l_room(resolution_m: float = 0.05) -> tuple[np.ndarray, float, tuple[float, float]]:
    """A non-symmetric 8 m x 6 m room: walls, an L-shaped inner wall, a pillar and a
    box in one corner. Returns ``(occupied (rows, cols), resolution_m, origin_m)``."""
    w, h = int(round(8.0 / resolution_m)), int(round(6.0 / resolution_m))
    occ = np.zeros((h, w), dtype=bool)
    t = max(int(round(0.1 / resolution_m)), 1)
    occ[:t, :] = occ[-t:, :] = True
    occ[:, :t] = occ[:, -t:] = True

    def box(x0: float, y0: float, x1: float, y1: float) -> None:
        c0, c1 = int(x0 / resolution_m), int(x1 / resolution_m)
        r0, r1 = h - int(y1 / resolution_m), h - int(y0 / resolution_m)
        occ[r0:r1, c0:c1] = True

    box(3.0, 0.0, 3.15, 2.5)          # inner wall from the bottom
    box(3.0, 2.35, 5.0, 2.5)          # its arm to the right
    box(6.0, 4.0, 6.5, 4.5)           # pillar
    box(0.0, 5.0, 1.2, 6.0)           # box in the top-left corner
    box(7.2, 0.0, 8.0, 1.0)           # box in the bottom-right corner
    return occ, resolution_m, (0.0, 0.0)


def cast_scan(field: LikelihoodField, pose_xyt: np.ndarray, angles_rad: np.ndarray, *,
              range_min_m: float = 0.45, range_max_m: float = 4.0,
              noise_m: float = 0.0, rng: np.random.Generator | None = None,
              extra_discs: np.ndarray | None = None) -> Scan:
    """The scan a sensor at base pose ``pose_xyt`` would see in ``field``'s map.

    ``extra_discs`` (K, 3) ``(x, y, radius)`` are obstacles not in the map (people);
    ``noise_m`` adds Gaussian range noise (m).
    """
    x, y, th = (float(v) for v in pose_xyt)
    a = np.asarray(angles_rad, dtype=float)
    step = field.resolution_m / 4.0
    r = np.arange(step, range_max_m + step, step)
    b = th + a
    px = x + r[None, :] * np.cos(b)[:, None]
    py = y + r[None, :] * np.sin(b)[:, None]
    col, row = field.cells(np.stack([px, py], axis=-1))
    inside = (col >= 0) & (col < field.cols) & (row >= 0) & (row < field.rows)
    hit = ~inside
    hit[inside] = field.occupied[row[inside], col[inside]]
    if extra_discs is not None:
        for dx, dy, dr in np.asarray(extra_discs, dtype=float).reshape(-1, 3):
            hit |= (px - dx) ** 2 + (py - dy) ** 2 <= dr ** 2
    first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
    ranges = np.where(first >= 0, r[np.maximum(first, 0)], np.inf)
    if noise_m > 0:
        if rng is None:
            raise ValueError("noise_m > 0 needs rng")
        ranges = ranges + noise_m * rng.standard_normal(len(ranges))
    ranges = np.where((ranges >= range_min_m) & (ranges <= range_max_m), ranges, np.inf)
    return Scan(ranges, a, range_min_m, range_max_m)


def kinect_angles(n: int = 160, hfov_deg: float = 57.0) -> np.ndarray:
    """(n,) bearings of the columns of a Kinect-like scan (left first)."""
    half = np.radians(hfov_deg) / 2.0
    return np.linspace(half, -half, n)


def room_filter(seed: int, **params: float) -> tuple[Amcl, LikelihoodField,
                                                      np.random.Generator]:
    """A particle filter on :func:`l_room` with :data:`KINECT_PARAMS` (``params``
    override them): ``(filter, its likelihood field, the generator it draws from)``."""
    occ, res, org = l_room()
    p = AmclParams(**{**KINECT_PARAMS, **params})
    field = LikelihoodField(occ, res, org, sigma_hit=p.sigma_hit,
                            range_max_m=p.laser_max_range)
    rng = np.random.default_rng(seed)
    return Amcl(field, p, rng), field, rng


def pose_error(est: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """``(position error in m, absolute heading error in deg)`` of ``est`` against
    ``truth`` (each ``(x_m, y_m, theta_rad)``)."""
    return (math.hypot(est[0] - truth[0], est[1] - truth[1]),
            abs(math.degrees(wrap_angle(est[2] - truth[2]))))
