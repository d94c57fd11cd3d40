"""Back-projection known answers: a fronto-parallel wall at 2.0 m."""

import numpy as np
import pytest
from apfnav.robot.camera import OPTICAL_TO_BODY, CameraIntrinsics, depth_to_points, pose_matrix


def test_fov_intrinsics_kinect():
    k = CameraIntrinsics.from_fov(640, 480, 57.0, 43.0)
    assert k.fx == pytest.approx(589.4, abs=1.0)  # Kinect v1 fx ~ 594 px


def test_wall_back_projects_to_plane():
    k = CameraIntrinsics.from_fov(64, 48, 57.0, 43.0)
    depth = np.full((48, 64), 2.0, dtype=np.float32)
    depth[0, 0] = 0.0
    depth[1, 1] = np.nan
    pts = depth_to_points(depth, k)
    assert pts.shape == (64 * 48 - 2, 3)
    np.testing.assert_allclose(pts[:, 2], 2.0)
    # The image's half-width at 2 m is 2 tan(28.5 deg) (pixel centres: minus half a pixel).
    half = 2.0 * np.tan(np.radians(28.5)) * (63 / 64)
    assert pts[:, 0].max() == pytest.approx(half, rel=1e-6)


def test_transform_to_body_frame():
    k = CameraIntrinsics.from_fov(8, 6, 57.0, 43.0)
    depth = np.full((6, 8), 3.0)
    mount = pose_matrix(np.array([0.1, 0.0, 0.3]), OPTICAL_TO_BODY)
    pts = depth_to_points(depth, k, mount)
    np.testing.assert_allclose(pts[:, 0], 3.1)  # forward = optical z + mount x
    assert pts[:, 2].mean() == pytest.approx(0.3)
