"""A planar 360-degree lidar, RPLidar A1 class: beam angles, range limits and noise (pure NumPy).

The simulator (:class:`apfnav.robot.sim_lidar.SimLidar`) casts the rays and
hands the true ranges to :meth:`LidarModel.apply`; :func:`scan_to_world` turns
a scan into world points for a given robot pose.

Angles
------
Beam ``k`` points at ``angle_k = k * angle_step`` (rad) in the **robot frame**
(x forward, counter-clockwise positive, REP 103), ``k = 0 .. N - 1`` with
``N = round(360 deg / angle_step)``; one scan is taken at one instant (the
A1's rotation skew is not modelled).

Range model (Slamtec RPLIDAR A1M8 datasheet: range 0.15-12 m on white targets,
1 degree angular resolution at 5.5 Hz, scan rate 1-10 Hz, distance resolution
< 0.5 mm below 1.5 m and < 1 % of the distance over the whole range)
---------------------------------------------------------------------------
1. No return (``+inf``, as in ``sensor_msgs/LaserScan`` REP 117) where the true
   range is outside ``[range_min_m, range_max_m]`` (nothing within 12 m, or a
   surface closer than 0.15 m), or, with probability ``dropout_prob``
   (default 0), at random (dark or glancing surfaces).
2. Gaussian range noise ``N(0, sigma(r)^2)``, ``sigma(r) = max(sigma_min_m,
   sigma_frac r)``, defaults ``sigma_min_m = 5 mm`` and ``sigma_frac = 0.5 %``:
   the datasheet's 1 %-of-distance bound read as a 2-sigma band (the A1
   datasheet gives no accuracy figure; the A2 class states 1 % of the range up
   to 3 m), with a 5 mm floor for the triangulation's speckle.
3. Quantisation to ``quantum_m = 0.25 mm``: the A1 protocol reports distances
   as ``distance_q2`` in units of 1/4 mm.
A noisy reading that falls outside the range limits is also dropped (``+inf``).
Every reading that is returned is finite; select them with ``np.isfinite``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LidarScan:
    """One planar scan.

    ``time_s``: simulated time of the scan (s); ``angles_rad``: (N,) beam angles in
    the robot frame (rad, from x forward, counter-clockwise); ``ranges_m``: (N,)
    ranges from the sensor (m), ``+inf`` = no return; ``mount_xy_m``: the
    sensor's position in the robot frame (m).
    """

    time_s: float
    angles_rad: np.ndarray
    ranges_m: np.ndarray
    range_min_m: float
    range_max_m: float
    mount_xy_m: tuple[float, float] = (0.0, 0.0)

    def points_world(self, pose: Sequence[float]) -> np.ndarray:
        """(M, 2) world points of the returns for robot pose ``(x_m, y_m, theta_rad)``."""
        return scan_to_world(self.angles_rad, self.ranges_m, pose, self.mount_xy_m)


def beam_angles(angle_step_deg: float = 1.0) -> np.ndarray:
    """(N,) robot-frame beam angles ``k * step`` (rad) for one full turn."""
    if not (math.isfinite(angle_step_deg) and 0 < angle_step_deg <= 180):
        raise ValueError(f"angle_step_deg must be in (0, 180], got {angle_step_deg!r}")
    n = max(1, int(round(360.0 / angle_step_deg)))
    return np.arange(n) * math.radians(angle_step_deg)


@dataclass(frozen=True)
class LidarMount:
    """Scan rate (Hz) and scan-plane height above the floor (m) of the RPLidar A1
    class: the defaults of :class:`apfnav.robot.sim_lidar.SimLidar` and of the
    config's ``robot.lidar`` section (the A1's motor gives 1-10 Hz)."""

    rate_hz: float = 10.0
    height_m: float = 0.2


class LidarModel:
    """Range limits, noise and quantisation of a planar lidar (see the module docstring).

    Parameters
    ----------
    range_min_m, range_max_m: valid range (m), ``0 <= min < max``.
    angle_step_deg: beam spacing (degrees).
    noise: apply range noise and quantisation (limits always apply).
    sigma_min_m, sigma_frac: ``sigma(r) = max(sigma_min_m, sigma_frac r)`` (m).
    quantum_m: range quantisation step (m), 0 = none.
    dropout_prob: probability that a valid return is lost.
    """

    def __init__(self, range_min_m: float = 0.15, range_max_m: float = 12.0,
                 angle_step_deg: float = 1.0, noise: bool = True, sigma_min_m: float = 0.005,
                 sigma_frac: float = 0.005, quantum_m: float = 0.00025,
                 dropout_prob: float = 0.0) -> None:
        if not (0 <= range_min_m < range_max_m and math.isfinite(range_max_m)):
            raise ValueError(f"need 0 <= range_min_m < range_max_m, got {range_min_m!r}, "
                             f"{range_max_m!r}")
        for name, v in (("sigma_min_m", sigma_min_m), ("sigma_frac", sigma_frac),
                        ("quantum_m", quantum_m)):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v!r}")
        if not 0 <= dropout_prob <= 1:
            raise ValueError(f"dropout_prob must be in [0, 1], got {dropout_prob!r}")
        self.range_min_m = float(range_min_m)
        self.range_max_m = float(range_max_m)
        self.angle_step_deg = float(angle_step_deg)
        self.angles_rad = beam_angles(angle_step_deg)
        self.noise = bool(noise)
        self.sigma_min_m = float(sigma_min_m)
        self.sigma_frac = float(sigma_frac)
        self.quantum_m = float(quantum_m)
        self.dropout_prob = float(dropout_prob)

    @property
    def n_beams(self) -> int:
        return len(self.angles_rad)

    def sigma_m(self, range_m: np.ndarray | float) -> np.ndarray:
        """Range noise standard deviation ``max(sigma_min_m, sigma_frac r)`` (m)."""
        return np.maximum(self.sigma_min_m, self.sigma_frac * np.asarray(range_m, float))

    def apply(self, true_range_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy ranges (float64, same shape; ``+inf`` = no return) from true ranges.

        ``true_range_m`` may hold ``inf`` for beams that hit nothing.
        """
        r = np.asarray(true_range_m, dtype=float)
        valid = np.isfinite(r) & (r >= self.range_min_m) & (r <= self.range_max_m)
        out = np.full(r.shape, np.inf)
        if self.noise:
            noisy = r + rng.standard_normal(r.shape) * self.sigma_m(np.where(valid, r, 0.0))
            if self.quantum_m > 0:
                noisy = np.round(noisy / self.quantum_m) * self.quantum_m
        else:
            noisy = r
        if self.dropout_prob > 0:
            valid &= rng.random(r.shape) >= self.dropout_prob
        valid &= (noisy >= self.range_min_m) & (noisy <= self.range_max_m)
        out[valid] = noisy[valid]
        return out


def scan_to_world(angles_rad: np.ndarray, ranges_m: np.ndarray, pose: Sequence[float],
                  mount_xy_m: Sequence[float] = (0.0, 0.0)) -> np.ndarray:
    """World points (M, 2) of the finite returns of a scan.

    Parameters
    ----------
    angles_rad, ranges_m: (N,) robot-frame beam angles (rad) and ranges (m; non-finite
        entries are no returns and are skipped).
    pose: robot pose ``(x_m, y_m, theta_rad)`` in the world.
    mount_xy_m: the sensor's position in the robot frame (m).

    ``p = (x, y) + R(theta) (mount + r (cos a, sin a))``.
    """
    a = np.asarray(angles_rad, float)
    r = np.asarray(ranges_m, float)
    ok = np.isfinite(r)
    a, r = a[ok], r[ok]
    x, y, th = (float(v) for v in pose)
    lx = mount_xy_m[0] + r * np.cos(a)
    ly = mount_xy_m[1] + r * np.sin(a)
    c, s = math.cos(th), math.sin(th)
    return np.column_stack([x + c * lx - s * ly, y + s * lx + c * ly])
