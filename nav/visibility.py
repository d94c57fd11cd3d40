"""Cells a column-scanning depth sensor observed free in one frame.

One range per image column (e.g. the nearest return in the obstacle height band,
as depthimage_to_laserscan does), at bearings relative to the sensor's yaw. A
cell is *observed free* when its whole square lies in the field of view, between
the observed range limits, and in front of the first hit of its column:

* ``|bearing| <= hfov / 2`` (cell centre), and ``dist + res / 2 <= hit`` where
  ``hit`` is the smaller range of the two columns bracketing the cell's bearing
  (conservative at occlusion edges), clipped to ``range_max_m``;
* a column with no return (``nan``, ``inf`` or ``<= 0``) is free up to
  ``range_max_m``: anything in ``[range_min, range_max]`` would have returned;
* the blind range (``dist - res / 2 < range_min_m``, the Kinect's 0.8 m) is not
  measured. With ``blind_rays_clear`` (default) a column *with* a return clears
  its blind segment too: the light travelled through it to the hit and back, so
  nothing stands there. So does a column in which the floor was seen beyond the
  blind range (``blind_clear``). A column with neither leaves its blind segment
  unobserved (it may hold an object too close to measure). ``False`` gives the
  literal rule: the blind range is never observed.
* cells behind a hit are in its shadow: not observed.

Cells follow :mod:`apfnav.nav.grid` (``grid[row, col]``, ``origin_m`` the
lower-left corner). Only the bounding box of the field-of-view sector is evaluated.
"""

from __future__ import annotations

import math

import numpy as np
from apfnav.robot.odometry import wrap_angle


def visible_free_mask(shape: tuple[int, int], resolution_m: float,
                      origin_m: tuple[float, float], sensor_xy_m: tuple[float, float],
                      sensor_yaw_rad: float, bearings_rad: np.ndarray, ranges_m: np.ndarray,
                      range_min_m: float, range_max_m: float, hfov_rad: float,
                      blind_rays_clear: bool = True,
                      blind_clear: np.ndarray | None = None) -> np.ndarray:
    """(rows, cols) bool: the cells observed free this frame (see the module docstring).

    Parameters
    ----------
    shape, resolution_m, origin_m: the grid (cells of ``resolution_m``; ``origin_m``
        the world position of the lower-left corner, m).
    sensor_xy_m, sensor_yaw_rad: the sensor's world pose.
    bearings_rad: (K,) column bearings relative to the sensor's yaw (left positive).
    ranges_m: (K,) first hit per column (m); ``nan``/``inf``/``<= 0`` = no return.
    range_min_m, range_max_m, hfov_rad: observed range and horizontal field of view.
    blind_rays_clear: a column with a return also clears its blind segment.
    blind_clear: optional (K,) bool, columns whose blind segment is known clear for
        another reason (e.g. the floor was seen beyond it: anything standing in the
        blind range would have hidden it); used with ``blind_rays_clear``.
    """
    rows, cols = int(shape[0]), int(shape[1])
    res = float(resolution_m)
    out = np.zeros((rows, cols), bool)
    b = np.asarray(bearings_rad, float).ravel()
    r = np.asarray(ranges_m, float).ravel()
    if b.shape != r.shape:
        raise ValueError(f"bearings_rad {b.shape} and ranges_m {r.shape} differ in shape")
    if len(b) == 0:
        return out
    order = np.argsort(b)
    b, r = b[order], r[order]
    has_return = np.isfinite(r) & (r > 0)
    if blind_clear is not None:
        bc = np.asarray(blind_clear, bool).ravel()
        if bc.shape != r.shape:
            raise ValueError(f"blind_clear {bc.shape} and ranges_m {r.shape} differ in shape")
        clears = has_return | bc[order]
    else:
        clears = has_return
    hit = np.where(has_return, np.minimum(r, range_max_m), range_max_m)
    sx, sy = float(sensor_xy_m[0]), float(sensor_xy_m[1])
    ox, oy = float(origin_m[0]), float(origin_m[1])
    # window: bounding box of the field-of-view sector (sensor + arc at range_max)
    reach = range_max_m + res
    ang = sensor_yaw_rad + np.linspace(-hfov_rad / 2.0, hfov_rad / 2.0, 33)
    xs = np.concatenate([[sx], sx + reach * np.cos(ang)])
    ys = np.concatenate([[sy], sy + reach * np.sin(ang)])
    x_lo, x_hi = xs.min() - res, xs.max() + res
    y_lo, y_hi = ys.min() - res, ys.max() + res
    c0 = max(int(math.floor((x_lo - ox) / res)), 0)
    c1 = min(int(math.ceil((x_hi - ox) / res)) + 1, cols)
    # rows count from the top: row = rows - 1 - floor((y - oy) / res)
    r0 = max(rows - 1 - int(math.floor((y_hi - oy) / res)), 0)
    r1 = min(rows - int(math.floor((y_lo - oy) / res)), rows)
    if c0 >= c1 or r0 >= r1:
        return out
    xc = ox + (np.arange(c0, c1) + 0.5) * res
    yc = oy + (rows - np.arange(r0, r1) - 0.5) * res
    dx = xc[None, :] - sx
    dy = yc[:, None] - sy
    dist = np.hypot(dx, dy)
    bear = wrap_angle(np.arctan2(dy, dx) - sensor_yaw_rad)
    i = np.clip(np.searchsorted(b, bear), 1, len(b)) if len(b) > 1 else np.zeros_like(
        bear, dtype=int)
    if len(b) > 1:
        lo, hi = i - 1, np.minimum(i, len(b) - 1)
        col_hit = np.minimum(hit[lo], hit[hi])
        col_ret = clears[lo] & clears[hi]
    else:
        col_hit, col_ret = np.full(bear.shape, hit[0]), np.full(bear.shape, clears[0])
    free = (np.abs(bear) <= hfov_rad / 2.0) & (dist + res / 2.0 <= col_hit)
    beyond_min = dist - res / 2.0 >= range_min_m
    if blind_rays_clear:
        free &= beyond_min | col_ret
    else:
        free &= beyond_min
    out[r0:r1, c0:c1] = free
    return out


def column_ranges(points_xy_world: np.ndarray, sensor_xy_m: tuple[float, float],
                  sensor_yaw_rad: float, hfov_rad: float, n_columns: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Per-column first hit from a frame's obstacle points (as depthimage_to_laserscan).

    The field of view is cut into ``n_columns`` equal bearing bins; each column's
    range is the nearest point in its bin (points already cut to the obstacle
    height band, world frame, m), ``nan`` when the bin holds none.

    Returns
    -------
    bearings_rad: (n_columns,) bin centres relative to the sensor's yaw.
    ranges_m: (n_columns,) nearest range per bin, ``nan`` = no return.
    """
    n = int(n_columns)
    if n < 1:
        raise ValueError(f"n_columns must be >= 1, got {n_columns!r}")
    width = hfov_rad / n
    bearings = -hfov_rad / 2.0 + width * (np.arange(n) + 0.5)
    ranges = np.full(n, np.inf)
    p = np.asarray(points_xy_world, float).reshape(-1, 2)
    if len(p):
        d = p - np.asarray(sensor_xy_m, float)
        b = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - sensor_yaw_rad)
        ok = np.abs(b) <= hfov_rad / 2.0
        idx = np.clip(((b[ok] + hfov_rad / 2.0) / width).astype(int), 0, n - 1)
        np.minimum.at(ranges, idx, np.hypot(d[ok, 0], d[ok, 1]))
    ranges[np.isinf(ranges)] = np.nan
    return bearings, ranges
