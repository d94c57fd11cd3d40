"""A planar scan from a depth image, the way ``depthimage_to_laserscan`` makes one.

For every image column ``u`` the pixels of the ``scan_height`` rows centred on the
principal row ``cy`` are back-projected (pinhole: ``X = (u - cx) z / fx``, ``Z = z``
in the optical frame) and the column's range is the nearest valid one,
``r = sqrt(X^2 + Z^2)`` with ``range_min_m <= r <= range_max_m`` (ROS
``depthimage_to_laserscan``, ``DepthImageToLaserScan::convert_msg``: ``use_point``
keeps the smaller valid range). A column with no valid pixel reads ``+inf`` (no
return; the measurement model skips it, as AMCL skips max-range readings).
The bearing of column ``u`` in the sensor frame (x forward, y left) is
``atan2(-(u - cx), fx)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Scan:
    """One planar scan in the sensor frame.

    ranges_m : (B,) range per beam (m); ``inf`` = no return.
    angles_rad : (B,) bearing per beam in the sensor frame (rad, x forward, y left).
    range_min_m, range_max_m : the sensor's valid range (m).
    sensor_in_base : ``(x_m, y_m, yaw_rad)`` of the sensor in the robot base frame.
    """

    ranges_m: np.ndarray
    angles_rad: np.ndarray
    range_min_m: float
    range_max_m: float
    sensor_in_base: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        r = np.asarray(self.ranges_m, dtype=float)
        a = np.asarray(self.angles_rad, dtype=float)
        if r.ndim != 1 or r.shape != a.shape:
            raise ValueError(f"ranges_m and angles_rad must be equal-length 1-D arrays, got "
                             f"{r.shape} and {a.shape}")
        if not (0.0 <= self.range_min_m < self.range_max_m):
            raise ValueError(f"need 0 <= range_min_m < range_max_m, got "
                             f"{self.range_min_m!r}, {self.range_max_m!r}")
        object.__setattr__(self, "ranges_m", r)
        object.__setattr__(self, "angles_rad", a)

    @property
    def valid(self) -> np.ndarray:
        """(B,) bool: beams with a return inside the valid range."""
        r = self.ranges_m
        return np.isfinite(r) & (r >= self.range_min_m) & (r < self.range_max_m)

    def endpoints(self, pose_xyt: np.ndarray) -> np.ndarray:
        """(B, 2) world (x, y) of each beam's end for the base pose ``(x, y, theta)``."""
        x, y, th = (float(v) for v in pose_xyt)
        sx, sy, syaw = self.sensor_in_base
        c, s = np.cos(th), np.sin(th)
        ox, oy = x + c * sx - s * sy, y + s * sx + c * sy
        b = th + syaw + self.angles_rad
        r = np.where(np.isfinite(self.ranges_m), self.ranges_m, self.range_max_m)
        return np.column_stack([ox + r * np.cos(b), oy + r * np.sin(b)])


def depth_to_scan(depth_m: np.ndarray, fx_px: float, cx_px: float, cy_px: float, *,
                  scan_height: int = 10, range_min_m: float = 0.45,
                  range_max_m: float = 4.0,
                  sensor_in_base: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Scan:
    """A :class:`Scan` from a depth image (see the module docstring).

    Parameters
    ----------
    depth_m : (H, W) depth along the optical axis (m); 0 / NaN = no reading.
    fx_px, cx_px, cy_px : pinhole focal length and principal point (px).
    scan_height : number of rows centred on ``cy`` used per column (TurtleBot: 10).
    range_min_m, range_max_m : valid range (m); ``depthimage_to_laserscan`` default
        minimum 0.45 m, the Kinect's far limit 4.0 m.
    sensor_in_base : the camera's ``(x, y, yaw)`` in the base frame.

    Returns
    -------
    :class:`Scan` with ``W`` beams, ordered by column (left of the image first:
    positive bearings first).
    """
    depth = np.asarray(depth_m, dtype=float)
    if depth.ndim != 2:
        raise ValueError(f"depth_m must be 2-D, got shape {depth.shape}")
    if scan_height < 1:
        raise ValueError(f"scan_height must be >= 1, got {scan_height}")
    h, w = depth.shape
    top = int(round(cy_px - 0.5 * (scan_height - 1)))
    top = min(max(top, 0), max(h - scan_height, 0))
    band = depth[top:top + scan_height]
    u = np.arange(w, dtype=float) - cx_px
    xz = np.sqrt((u / fx_px) ** 2 + 1.0)            # r = z sqrt(((u - cx)/fx)^2 + 1)
    r = band * xz[None, :]
    ok = np.isfinite(r) & (band > 0) & (r >= range_min_m) & (r <= range_max_m)
    ranges = np.where(ok, r, np.inf).min(axis=0)
    angles = np.arctan2(-u, fx_px)
    return Scan(ranges, angles, range_min_m, range_max_m, tuple(sensor_in_base))


def beam_indices(n_beams: int, max_beams: int) -> np.ndarray:
    """Indices of ``max_beams`` beams spread evenly over ``n_beams`` (AMCL:
    ``step = (range_count - 1) / (max_beams - 1)``); all of them if fewer."""
    if max_beams < 2 or n_beams <= max_beams:
        return np.arange(n_beams) if max_beams >= 2 or n_beams <= 1 else np.array([0])
    return np.round(np.arange(max_beams) * (n_beams - 1) / (max_beams - 1)).astype(int)


def beams_on_movers(scan: Scan, pose_xyt: np.ndarray, movers_xy_m: np.ndarray,
                    radius_m: float | np.ndarray) -> np.ndarray:
    """(B,) bool: beams whose end lies within ``radius_m`` of a tracked mover.

    The ends are placed with the current pose estimate ``pose_xyt``; such beams
    are left out of the measurement update (a person is not in the map).
    ``movers_xy_m`` is (M, 2) in the map frame; ``radius_m`` a scalar or (M,).
    """
    movers = np.asarray(movers_xy_m, dtype=float).reshape(-1, 2)
    if len(movers) == 0:
        return np.zeros(len(scan.ranges_m), dtype=bool)
    ends = scan.endpoints(pose_xyt)
    d2 = ((ends[:, None, :] - movers[None, :, :]) ** 2).sum(axis=2)
    rad = np.broadcast_to(np.asarray(radius_m, dtype=float), (len(movers),))
    return np.isfinite(scan.ranges_m) & (d2 <= rad[None, :] ** 2).any(axis=1)
