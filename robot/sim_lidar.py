"""The simulated planar lidar: PyBullet ray casting behind :class:`apfnav.robot.lidar.LidarModel`.

``SimLidar(world)`` casts one horizontal ray per beam with ``p.rayTestBatch``
(at most 16384 rays per call) from the sensor, mounted at ``mount_xy_m`` on the
robot and ``height_m`` above the floor, out to the model's ``range_max_m``
(+ 1 m). The rays hit every body of the world at that height: walls, boxes,
cylinders, grid walls and the walkers' bodies. The robot's own body is not
seen: a ray whose first hit is a robot link is cast again from just beyond that
hit (up to three times). The pose is the robot's true planar pose (its small
pitch and roll are ignored, as for the prism depth renderer).

Scans are due at ``k / rate_hz`` of simulated time; :meth:`SimLidar.read`
returns a :class:`apfnav.robot.lidar.LidarScan` when one is due and ``None``
otherwise, like :meth:`apfnav.robot.sim_kinect.SimKinect.read`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pybullet as p
from apfnav.robot.lidar import LidarModel, LidarMount, LidarScan
from apfnav.robot.sim_world import SimWorld

MAX_RAYS_PER_CALL = 16384
"""PyBullet's limit for one ``rayTestBatch`` call."""
_SELF_RECASTS = 3
_EPS_M = 1e-4


class SimLidar:
    """A planar 360-degree lidar on the simulated robot.

    Parameters
    ----------
    world: the world (and its robot) to scan.
    rate_hz: scan rate (Hz), > 0 (RPLidar A1: 1-10 Hz, default 10).
    height_m: height of the scan plane above the floor (m).
    model: beams, limits and noise (default: :class:`LidarModel`'s RPLidar A1 values).
    rng: generator for the noise (default: a child of the world's).
    mount_xy_m: sensor position in the robot frame (m).
    """

    def __init__(self, world: SimWorld, rate_hz: float = LidarMount.rate_hz,
                 height_m: float = LidarMount.height_m,
                 model: LidarModel | None = None, rng: np.random.Generator | None = None,
                 mount_xy_m: Sequence[float] = (0.0, 0.0)) -> None:
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        if not (isinstance(height_m, (int, float)) and math.isfinite(height_m) and height_m > 0):
            raise ValueError(f"height_m must be > 0, got {height_m!r}")
        self.world = world
        self.rate_hz = float(rate_hz)
        self.height_m = float(height_m)
        self.model = model if model is not None else LidarModel()
        self.rng = rng if rng is not None else world.spawn_rng()
        self.mount_xy_m = (float(mount_xy_m[0]), float(mount_xy_m[1]))
        self._cos = np.cos(self.model.angles_rad)
        self._sin = np.sin(self.model.angles_rad)
        self.far_m = self.model.range_max_m + 1.0
        self._next_scan = 0
        self.scans = 0

    def scan_due(self) -> bool:
        return self.world.time_s + 1e-9 >= self._next_scan / self.rate_hz

    def read(self) -> LidarScan | None:
        """A noisy scan if one is due at the current simulated time, else ``None``."""
        t = self.world.time_s
        if not self.scan_due():
            return None
        self._next_scan = int(math.floor(t * self.rate_hz + 1e-6)) + 1
        ranges = self.model.apply(self.true_ranges(), self.rng)
        self.scans += 1
        return LidarScan(time_s=t, angles_rad=self.model.angles_rad.copy(), ranges_m=ranges,
                         range_min_m=self.model.range_min_m,
                         range_max_m=self.model.range_max_m, mount_xy_m=self.mount_xy_m)

    def origin_and_directions(self) -> tuple[np.ndarray, np.ndarray]:
        """Sensor origin (3,) in the world and the (N, 3) unit beam directions now."""
        x, y, yaw = self.world.robot_pose()
        c, s = math.cos(yaw), math.sin(yaw)
        mx, my = self.mount_xy_m
        origin = np.array([x + c * mx - s * my, y + s * mx + c * my, self.height_m])
        dirs = np.column_stack([c * self._cos - s * self._sin, s * self._cos + c * self._sin,
                                np.zeros_like(self._cos)])
        return origin, dirs

    def true_ranges(self) -> np.ndarray:
        """(N,) noise-free ranges from the sensor now (m); ``inf`` = nothing within far."""
        origin, dirs = self.origin_and_directions()
        n = len(dirs)
        ranges = np.full(n, np.inf)
        start = np.zeros(n)                      # distance along the ray where it starts
        todo = np.arange(n)
        robot = self.world.robot_id
        for _ in range(_SELF_RECASTS + 1):
            if len(todo) == 0:
                break
            again = []
            for lo in range(0, len(todo), MAX_RAYS_PER_CALL):
                idx = todo[lo:lo + MAX_RAYS_PER_CALL]
                frm = origin + dirs[idx] * start[idx, None]
                to = origin + dirs[idx] * self.far_m
                hits = p.rayTestBatch(frm.tolist(), to.tolist(), numThreads=1,
                                      physicsClientId=self.world.client)
                for k, h in zip(idx, hits, strict=True):
                    if h[0] < 0:
                        continue
                    d = start[k] + h[2] * (self.far_m - start[k])
                    if h[0] == robot:
                        start[k] = d + _EPS_M
                        again.append(k)
                    else:
                        ranges[k] = d
            todo = np.asarray(again, dtype=int)
        return ranges
