"""Depth-camera interface, frames and the depth -> point-cloud helper.

Pure NumPy: the simulated Kinect (:mod:`apfnav.robot.sim_kinect`) implements
:class:`DepthCamera`, and so could a real driver (e.g. libfreenect's Python
binding), so sensing swaps like driving does.

Frames
------
* camera (optical) frame: x right, y down, z forward (m);
* robot (base) frame: x forward, y left, z up, origin on the floor between the
  wheels (m);
* world frame: x, y on the floor, z up (m).

Back-projection of pixel (u, v) with depth z (pinhole, Hartley & Zisserman
eq. 6.1 inverted): ``X = (u - cx) z / fx``, ``Y = (v - cy) z / fy``, ``Z = z``.
"""

from __future__ import annotations

import abc
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from apfnav.robot.odometry import wrap_angle

# Rotation taking optical-frame vectors to a forward-looking body frame
# (x forward, y left, z up): x_b = z_c, y_b = -x_c, z_b = -y_c.
OPTICAL_TO_BODY = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels for a ``width x height`` image."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size must be > 0, got {self.width}x{self.height}")
        if not (self.fx > 0 and self.fy > 0):
            raise ValueError(f"focal lengths must be > 0, got fx={self.fx}, fy={self.fy}")

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float, vfov_deg: float
                 ) -> CameraIntrinsics:
        """Intrinsics from horizontal and vertical fields of view (degrees).

        ``fx = (W / 2) / tan(hfov / 2)``; principal point at the image centre.
        """
        for name, fov in (("hfov_deg", hfov_deg), ("vfov_deg", vfov_deg)):
            if not (0.0 < fov < 180.0):
                raise ValueError(f"{name} must be in (0, 180), got {fov!r}")
        fx = 0.5 * width / math.tan(math.radians(hfov_deg) / 2.0)
        fy = 0.5 * height / math.tan(math.radians(vfov_deg) / 2.0)
        return cls(width, height, fx, fy, (width - 1) / 2.0, (height - 1) / 2.0)


def pose_matrix(xyz: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transform from a translation (3,) and a rotation (3, 3)."""
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = xyz
    return T


def planar_pose_matrix(x_m: float, y_m: float, yaw_rad: float, z_m: float = 0.0) -> np.ndarray:
    """4x4 transform of a planar pose (x, y, yaw) lifted to 3-D at height ``z_m``."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return pose_matrix(np.array([x_m, y_m, z_m]),
                       np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))


class DepthFrame:
    """One depth image.

    Attributes
    ----------
    stamp_s: capture time (s; simulated time for the simulator).
    depth_m: (height, width) float32 metric depth along the optical axis; 0 = no reading.
    intrinsics: :class:`CameraIntrinsics`.
    camera_in_base: 4x4 transform of the optical frame in the robot base frame
        (the mount; fixed). Compose with the base pose (odometry or ground
        truth) to get the camera in the world: ``T_world_cam = T_world_base @ camera_in_base``.

    A camera may hand over the image lazily: ``block_fn(rows, cols)`` returns
    ``depth_m[rows, cols]`` (two slices) computing only that block, and
    :attr:`depth_m` is then ``block_fn(slice(None), slice(None))``, computed on
    first use and kept. :meth:`block` and :meth:`points` use ``block_fn`` while the
    full image has not been computed: the simulated Kinect renders and adds noise
    only to the pixels a strided consumer reads, with the same values.
    """

    __slots__ = ("stamp_s", "intrinsics", "camera_in_base", "_depth", "_block_fn")

    def __init__(self, stamp_s: float, depth_m: np.ndarray | None = None,
                 intrinsics: CameraIntrinsics | None = None,
                 camera_in_base: np.ndarray | None = None, *,
                 block_fn: Callable[[slice, slice], np.ndarray] | None = None) -> None:
        if depth_m is None and block_fn is None:
            raise ValueError("DepthFrame needs depth_m or block_fn")
        if intrinsics is None or camera_in_base is None:
            raise ValueError("DepthFrame needs intrinsics and camera_in_base")
        self.stamp_s = stamp_s
        self.intrinsics = intrinsics
        self.camera_in_base = camera_in_base
        self._depth = depth_m
        self._block_fn = block_fn

    @property
    def depth_m(self) -> np.ndarray:
        if self._depth is None:
            self._depth = self._block_fn(slice(None), slice(None))
        return self._depth

    def block(self, rows: slice, cols: slice) -> np.ndarray:
        """``depth_m[rows, cols]`` (m), without computing the rest of a lazy image."""
        if self._depth is not None or self._block_fn is None:
            return self.depth_m[rows, cols]
        return self._block_fn(rows, cols)

    def points(self, transform: np.ndarray | None = None, stride: int = 1) -> np.ndarray:
        """:func:`depth_to_points` of this frame (the same points), reading only the
        strided pixels."""
        if stride < 1:
            raise ValueError(f"stride must be >= 1, got {stride}")
        s = slice(None, None, stride)
        return _back_project(self.block(s, s), self.intrinsics, transform, stride)

    def __repr__(self) -> str:
        K = self.intrinsics
        return f"DepthFrame(stamp_s={self.stamp_s!r}, {K.width}x{K.height})"


def depth_to_points(depth_m: np.ndarray, intrinsics: CameraIntrinsics,
                    transform: np.ndarray | None = None, stride: int = 1) -> np.ndarray:
    """Back-project a depth image to an (N, 3) point cloud.

    Parameters
    ----------
    depth_m: (H, W) depth along the optical axis (m). Zero, negative and NaN
        pixels are no reading and are dropped.
    intrinsics: pinhole intrinsics of the image.
    transform: optional 4x4 transform applied to the optical-frame points, e.g.
        ``camera_in_base`` for robot-frame points or ``T_world_base @ camera_in_base``
        for world-frame points.
    stride: use every ``stride``-th pixel in both directions (cheap decimation).

    Returns
    -------
    (N, 3) float64 points in the optical frame, or in the frame ``transform`` maps to.
    """
    depth = np.asarray(depth_m)
    if depth.shape != (intrinsics.height, intrinsics.width):
        raise ValueError(f"depth_m has shape {depth.shape}, intrinsics say "
                         f"{(intrinsics.height, intrinsics.width)}")
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    return _back_project(depth[::stride, ::stride], intrinsics, transform, stride)


@functools.lru_cache(maxsize=8)
def _pixel_grid(height: int, width: int, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.mgrid[0:height:stride, 0:width:stride]`` (read-only, cached per size)."""
    v, u = np.mgrid[0:height:stride, 0:width:stride]
    v.flags.writeable = False
    u.flags.writeable = False
    return v, u


def _back_project(d: np.ndarray, intrinsics: CameraIntrinsics, transform: np.ndarray | None,
                  stride: int) -> np.ndarray:
    """Points of the strided depth block ``d = depth[::stride, ::stride]`` (see
    :func:`depth_to_points`)."""
    v, u = _pixel_grid(intrinsics.height, intrinsics.width, stride)
    valid = np.isfinite(d) & (d > 0)
    z = d[valid].astype(np.float64)
    x = (u[valid] - intrinsics.cx) * z / intrinsics.fx
    y = (v[valid] - intrinsics.cy) * z / intrinsics.fy
    pts = np.stack([x, y, z], axis=1)
    if transform is not None:
        T = np.asarray(transform, dtype=float)
        pts = pts @ T[:3, :3].T + T[:3, 3]
    return pts


class DepthCamera(abc.ABC):
    """A depth camera: the simulated Kinect, or a driver for a real one."""

    intrinsics: CameraIntrinsics
    rate_hz: float
    camera_in_base: np.ndarray
    frames: int = 0
    """Frames returned by :meth:`read` so far."""
    renderer: str | None = None
    """How frames are made (the simulator's renderer), ``None`` for a real device."""

    @abc.abstractmethod
    def read(self) -> DepthFrame | None:
        """The newest frame if one is due since the last read, else ``None``."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the device."""


def in_view_predicate(pose_xyt: tuple[float, float, float], hfov_rad: float,
                      range_min_m: float, range_max_m: float, margin_m: float = 0.3
                      ) -> Callable[[np.ndarray], bool]:
    """Predicate on a world point (2,) in m: could a camera at ``pose_xyt`` see a body
    of radius ``margin_m`` centred there?

    True when the point lies inside the horizontal field of view by the body's
    angular half-width ``atan2(margin_m, d)`` and inside the valid range by
    ``margin_m`` on both ends: ``range_min_m + margin <= d <= range_max_m - margin``
    (the Kinect reads 0 closer than ``range_min_m``: a body right next to the robot
    is invisible, not gone).
    """
    half = hfov_rad / 2.0
    x, y, th = (float(v) for v in pose_xyt)

    def visible(xy: np.ndarray) -> bool:
        dx, dy = float(xy[0]) - x, float(xy[1]) - y
        d = math.hypot(dx, dy)
        if not (range_min_m + margin_m <= d <= range_max_m - margin_m):
            return False
        bearing = wrap_angle(math.atan2(dy, dx) - th)
        return abs(bearing) <= half - math.atan2(margin_m, d)

    return visible
