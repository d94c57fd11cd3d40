"""Sense stage: a due depth frame back-projected with the *believed* pose.

The points are split by height: below ``height_min_m`` is the floor (its rays
clear free space in the costmap), ``[height_min_m, height_max_m]`` is the obstacle
band (mapped and tracked), above is ignored.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from apfnav.robot.camera import DepthCamera, planar_pose_matrix
from apfnav.stages.types import Perception, Tick

if TYPE_CHECKING:
    from apfnav.robot.sim_lidar import SimLidar


class SenseStage:
    """``run(tick) -> Perception | None`` (``None`` when no frame is due)."""

    def __init__(self, camera: DepthCamera | None, *, stride: int, height_min_m: float,
                 height_max_m: float) -> None:
        self.camera = camera
        self.stride = int(stride)
        self.height_min_m = float(height_min_m)
        self.height_max_m = float(height_max_m)

    def run(self, tick: Tick) -> Perception | None:
        if self.camera is None:
            return None
        frame = self.camera.read()
        if frame is None:
            return None
        pose = tick.pose
        T_wb = planar_pose_matrix(pose.x_m, pose.y_m, pose.theta_rad)
        # only the strided pixels are read (a lazy frame computes no others)
        pts = frame.points(T_wb @ frame.camera_in_base, stride=self.stride)
        z = pts[:, 2]
        floor_xy = pts[z < self.height_min_m, :2]
        band = (z >= self.height_min_m) & (z <= self.height_max_m)
        return Perception(t_s=tick.t_s, sensor_xy_m=tick.xy, obstacle_points_m=pts[band],
                          floor_xy_m=floor_xy)


class LidarSenseStage:
    """``run(tick) -> Perception | None``: a due planar lidar scan as world points at
    the scan height (no floor points; its free rays are the rays to its returns)."""

    def __init__(self, lidar: SimLidar | None) -> None:
        self.lidar = lidar

    def run(self, tick: Tick) -> Perception | None:
        if self.lidar is None:
            return None
        scan = self.lidar.read()
        if scan is None:
            return None
        xy = scan.points_world(tick.pose3)
        pts = np.column_stack([xy, np.full(len(xy), self.lidar.height_m)])
        return Perception(t_s=tick.t_s, sensor_xy_m=tick.xy, obstacle_points_m=pts,
                          floor_xy_m=np.zeros((0, 2)), sensor="lidar")
