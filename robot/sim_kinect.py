"""The simulated Kinect v1: depth frames of a :class:`SimWorld` behind :class:`DepthCamera`.

Renderers (``renderer=``):

* ``"prism"`` -- exact column-wise ray casting of the world's prisms
  (:mod:`apfnav.robot.render_prisms`); the world is 2.5-D (vertical prisms on a floor)
  and the camera level, so this gives the same metric depth as rasterising at a
  fraction of the cost. The camera's height and heading come from the true
  ``camera_link`` pose; its small pitch and roll (the base rocking when it
  accelerates) are ignored.
* ``"egl"`` -- PyBullet's OpenGL renderer through the EGL plugin, which the
  world must load before it creates bodies (``SimWorld(..., egl=True)``);
* ``"tiny"`` -- PyBullet's CPU TinyRenderer (when the world loaded the EGL
  plugin, the plugin serves every image of that client, so this reports ``"egl"``);
* ``"raster"`` -- ``"egl"`` where the world loaded the plugin, ``"tiny"`` otherwise;
* ``"auto"`` (default) -- ``"prism"``: every body of a :class:`SimWorld` is a prism.

The chosen one is in :attr:`SimKinect.renderer`. For ``egl``/``tiny`` the
metric depth along the optical axis is recovered from the OpenGL depth buffer
``b`` as ``z = far near / (far - (far - near) b)``; the projection matrix is
built from the intrinsics (both fields of view honoured). The robot does not see
itself: the camera sits on the front face of the Kinect, and neither the body
nor the plate enter the field of view (the prism renderer holds only
obstacles anyway).

Frames are due at ``k / rate_hz`` of simulated time; :meth:`SimKinect.read`
renders only when one is due and returns ``None`` otherwise. The noise model
(:class:`apfnav.robot.kinect.KinectModel`) is applied to each frame with the camera's
own generator.

With the prism renderer a frame is lazy (:class:`apfnav.robot.camera.DepthFrame`
with a ``block_fn``): :meth:`SimKinect.read` takes the scene and draws the frame's
random codes, and a pixel is rendered and made noisy only when a consumer reads
it, e.g. the sense stage's stride grid (``frame.points(T, stride)``) costs about
1/16 of the full 640x480 image at stride 4. The values are those of the full image
bit for bit, and ``frame.depth_m`` is the full image, computed on first use.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet as p
from apfnav.robot.camera import (
    OPTICAL_TO_BODY,
    CameraIntrinsics,
    DepthCamera,
    DepthFrame,
    pose_matrix,
)
from apfnav.robot.drive import check_control_rate
from apfnav.robot.kinect import KinectModel, KinectParams
from apfnav.robot.render_prisms import render_depth, render_depth_at
from apfnav.robot.sim_world import CAMERA_LINK, SimWorld

RENDERERS = ("auto", "prism", "egl", "tiny", "raster")
_NEAR_M = 0.01


def _rpy_matrix(r: float, pch: float, y: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: ``R = Rz(y) Ry(p) Rx(r)``."""
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(pch), math.sin(pch),
                              math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def link_in_base(urdf_path: str | Path, link: str = CAMERA_LINK) -> np.ndarray:
    """4x4 transform of a URDF link's frame in the root link's frame (fixed joints' origins)."""
    root = ET.parse(str(urdf_path)).getroot()
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    if link not in by_child:
        raise ValueError(f"link {link!r} not found as a joint child in {str(urdf_path)!r}")
    T = np.eye(4)
    name = link
    while name in by_child:
        joint = by_child[name]
        origin = joint.find("origin")
        xyz = [float(v) for v in (origin.get("xyz", "0 0 0").split() if origin is not None
                                  else (0, 0, 0))]
        rpy = [float(v) for v in (origin.get("rpy", "0 0 0").split() if origin is not None
                                  else (0, 0, 0))]
        T = pose_matrix(np.array(xyz), _rpy_matrix(*rpy)) @ T
        name = joint.find("parent").get("link")
    return T


def opengl_projection(K: CameraIntrinsics, near_m: float, far_m: float) -> list[float]:
    """Column-major OpenGL projection matrix of pinhole intrinsics (centred principal point)."""
    P = np.array([
        [2.0 * K.fx / K.width, 0.0, 0.0, 0.0],
        [0.0, 2.0 * K.fy / K.height, 0.0, 0.0],
        [0.0, 0.0, -(far_m + near_m) / (far_m - near_m), -2.0 * far_m * near_m / (far_m - near_m)],
        [0.0, 0.0, -1.0, 0.0]])
    return P.T.ravel().tolist()


def buffer_to_depth(buf: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """OpenGL depth buffer (0..1) -> depth along the optical axis (m); ``b >= 1`` -> inf."""
    b = np.asarray(buf, dtype=np.float64)
    z = far_m * near_m / (far_m - (far_m - near_m) * b)
    return np.where(b >= 1.0 - 1e-7, np.inf, z).astype(np.float32)


class SimKinect(DepthCamera):
    """Simulated Kinect v1 on the robot's ``camera_link``.

    Parameters
    ----------
    world: the world (and its robot) to look at.
    width, height: image size (px).
    rate_hz: frame rate (a divisor of 240 Hz).
    hfov_deg, vfov_deg: fields of view (degrees).
    model: noise and range model (its ``range_max_m`` also sets the render far plane).
    rng: generator for the noise (default: a child of the world's).
    renderer: one of ``auto``, ``prism``, ``egl``, ``tiny``, ``raster`` (see the module docs).
    """

    def __init__(self, world: SimWorld, width: int = KinectParams.width,
                 height: int = KinectParams.height, rate_hz: float = KinectParams.rate_hz,
                 hfov_deg: float = KinectParams.hfov_deg, vfov_deg: float = KinectParams.vfov_deg,
                 model: KinectModel | None = None, rng: np.random.Generator | None = None,
                 renderer: str = "auto") -> None:
        for name, v in (("width", width), ("height", height)):
            if not (isinstance(v, (int, np.integer)) and v > 0):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        check_control_rate(rate_hz, "rate_hz")
        if renderer not in RENDERERS:
            raise ValueError(f"renderer must be one of {RENDERERS}, got {renderer!r}")
        self.world = world
        self.rate_hz = float(rate_hz)
        self.intrinsics = CameraIntrinsics.from_fov(int(width), int(height), hfov_deg, vfov_deg)
        self.model = model if model is not None else KinectModel()
        self.rng = rng if rng is not None else world.spawn_rng()
        self.far_m = self.model.range_max_m + 1.0
        self._link_in_base = link_in_base(world.urdf_path, CAMERA_LINK)
        self.camera_in_base = self._link_in_base.copy()
        self.camera_in_base[:3, :3] = self._link_in_base[:3, :3] @ OPTICAL_TO_BODY
        if renderer in ("auto", "prism"):
            self.renderer = "prism"
        elif world.egl_loaded:
            # once loaded, the plugin serves every getCameraImage of the client
            self.renderer = "egl"
        elif renderer == "egl":
            raise ValueError("renderer='egl' needs a world built with SimWorld(..., egl=True) "
                             "where the eglRenderer plugin loads; this world has none")
        else:
            self.renderer = "tiny"
        self._proj = opengl_projection(self.intrinsics, _NEAR_M, self.far_m)
        self._next_frame = 0                      # index k of the next due frame (t = k / rate)
        self.frames = 0

    # ----------------------------------------------------------------- frames
    def frame_due(self) -> bool:
        return self.world.time_s + 1e-9 >= self._next_frame / self.rate_hz

    def read(self) -> DepthFrame | None:
        """A noisy depth frame if one is due at the current simulated time, else ``None``."""
        t = self.world.time_s
        if not self.frame_due():
            return None
        self._next_frame = int(math.floor(t * self.rate_hz + 1e-6)) + 1
        self.frames += 1
        K = self.intrinsics
        if self.renderer != "prism":
            depth = self.model.apply(self.render_true_depth(), self.rng)
            return DepthFrame(stamp_s=t, depth_m=depth, intrinsics=K,
                              camera_in_base=self.camera_in_base.copy())
        # Lazy: the scene and the frame's random codes are taken now (the generator
        # is consumed exactly as by an eager frame); the depth of a pixel is rendered
        # and made noisy only when a consumer reads it (same values either way).
        view = self._prism_view()
        codes = self.model.draw((K.height, K.width), self.rng)

        def block(rows: slice, cols: slice) -> np.ndarray:
            if rows == slice(None) and cols == slice(None):
                return self.model.apply_codes(render_depth(K, *view, far_m=self.far_m), codes)
            v, u, normal_codes = self.model.block_sources((K.height, K.width), codes, rows,
                                                          cols)
            z = render_depth_at(K, *view, v, u, far_m=self.far_m)
            return self.model.axial_range(z.ravel(), normal_codes).reshape(v.shape)

        return DepthFrame(stamp_s=t, intrinsics=K, camera_in_base=self.camera_in_base.copy(),
                          block_fn=block)

    def ground_truth_camera_pose(self) -> np.ndarray:
        """4x4 true pose of the optical frame in the world (x right, y down, z forward)."""
        pos, orn = self.world.link_pose(CAMERA_LINK)
        R = np.array(p.getMatrixFromQuaternion(orn, physicsClientId=self.world.client)
                     ).reshape(3, 3)
        return pose_matrix(np.array(pos), R @ OPTICAL_TO_BODY)

    def render_true_depth(self) -> np.ndarray:
        """Ideal (noise-free) (H, W) float32 depth now (m); inf = no surface within far."""
        if self.renderer == "prism":
            return render_depth(self.intrinsics, *self._prism_view(), far_m=self.far_m)
        pos, orn = self.world.link_pose(CAMERA_LINK)
        return self._raster_depth(pos, orn)

    def _prism_view(self) -> tuple[tuple[float, ...], float, np.ndarray, np.ndarray]:
        """``(cam_xyz, cam_yaw_rad, boxes, cylinders)`` of the prism renderer now (copies)."""
        pos, orn = self.world.link_pose(CAMERA_LINK)
        R = np.array(p.getMatrixFromQuaternion(orn, physicsClientId=self.world.client)
                     ).reshape(3, 3)
        yaw = math.atan2(R[1, 0], R[0, 0])
        boxes, cylinders = self.world.prisms()
        return tuple(pos), yaw, boxes, cylinders

    def _raster_depth(self, pos, orn) -> np.ndarray:
        c = self.world.client
        R = np.array(p.getMatrixFromQuaternion(orn, physicsClientId=c)).reshape(3, 3)
        eye = np.array(pos)
        view = p.computeViewMatrix(eye.tolist(), (eye + R[:, 0]).tolist(), R[:, 2].tolist(),
                                   physicsClientId=c)
        K = self.intrinsics
        engine = p.ER_BULLET_HARDWARE_OPENGL if self.renderer == "egl" else p.ER_TINY_RENDERER
        _, _, _, buf, _ = p.getCameraImage(
            K.width, K.height, view, self._proj, renderer=engine, shadow=0,
            flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=c)
        buf = np.asarray(buf, dtype=np.float32).reshape(K.height, K.width)
        return buffer_to_depth(buf, _NEAR_M, self.far_m)
