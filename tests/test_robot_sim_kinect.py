"""The simulated Kinect: metric depth of known walls, range, timing, frames, renderers."""

import math

import numpy as np
import pytest
from apfnav.robot.camera import OPTICAL_TO_BODY, depth_to_points, planar_pose_matrix
from apfnav.robot.kinect import KinectModel, sigma_z
from apfnav.robot.render_prisms import render_depth
from apfnav.robot.sim_base import SimDriveBase
from apfnav.robot.sim_kinect import SimKinect, buffer_to_depth
from apfnav.robot.sim_world import SimWorld

CAM_X = 0.05            # camera_link in base_link (URDF)
CAM_Z = 0.30


def wall_world(distance_m: float, seed: int = 0, **kw) -> SimWorld:
    """A wall whose face is ``distance_m`` in front of the camera."""
    face = CAM_X + distance_m
    spec = {"walls": [{"start_m": [face + 0.05, -4], "end_m": [face + 0.05, 4],
                       "thickness_m": 0.1, "height_m": 1.5}]}
    return SimWorld(spec, rng=np.random.default_rng(seed), **kw)


def wall_rows(cam: SimKinect, distance_m: float) -> slice:
    """Rows whose rays meet the wall face before the floor (t_v < h_c / d, with margin)."""
    K = cam.intrinsics
    v_max = int(K.cy + K.fy * 0.8 * CAM_Z / distance_m)
    return slice(0, v_max)


def test_wall_at_2m_median_and_noise():
    with wall_world(2.0) as w:
        cam = SimKinect(w, 160, 120)
        frame = cam.read()
        assert frame is not None and frame.depth_m.shape == (120, 160)
        wall = frame.depth_m[wall_rows(cam, 2.0)]
        assert np.all(wall > 0)
        assert abs(np.median(wall) - 2.0) < 0.01
        assert wall.std() == pytest.approx(sigma_z(2.0), rel=0.3)
        # the ideal image is exactly the plane z = 2 (depth along the optical axis)
        true = cam.render_true_depth()[wall_rows(cam, 2.0)]
        np.testing.assert_allclose(true, 2.0, atol=1e-5)


def test_wall_at_5m_reads_zero():
    with wall_world(5.0) as w:
        cam = SimKinect(w, 160, 120)
        depth = cam.read().depth_m
        assert np.all(depth[wall_rows(cam, 5.0)] == 0)
        # only the floor, nearer than 4 m, gives readings, all in range
        valid = depth[depth > 0]
        assert valid.size > 0 and valid.min() >= 0.8 and valid.max() <= 4.0


def test_floor_depth_matches_camera_height():
    with SimWorld({}, rng=np.random.default_rng(0)) as w:
        cam = SimKinect(w, 160, 120)
        K = cam.intrinsics
        true = cam.render_true_depth()
        v = np.arange(K.height)
        t = (v - K.cy) / K.fy
        expected = np.where(t > 0, CAM_Z / np.where(t > 0, t, 1), np.inf)
        expected[expected > cam.far_m] = np.inf
        np.testing.assert_allclose(true[:, 80], expected, rtol=1e-4)


def test_point_cloud_of_the_wall_lands_on_the_wall_in_the_world():
    with wall_world(2.0) as w:
        w.step(60)
        cam = SimKinect(w, 160, 120)
        frame = cam.read()
        x, y, yaw = w.robot_pose()
        T = planar_pose_matrix(x, y, yaw) @ frame.camera_in_base
        pts = depth_to_points(frame.depth_m[wall_rows(cam, 2.0)],
                              type(cam.intrinsics)(160, wall_rows(cam, 2.0).stop,
                                                   cam.intrinsics.fx, cam.intrinsics.fy,
                                                   cam.intrinsics.cx, cam.intrinsics.cy), T)
        assert np.median(pts[:, 0]) == pytest.approx(CAM_X + 2.0, abs=0.01)
        assert pts[:, 2].min() >= -0.01 and pts[:, 2].max() <= 1.5


def test_camera_in_base_and_ground_truth_pose():
    with SimWorld({"robot_start": {"xy_m": [1.0, 2.0], "yaw_rad": 0.7}},
                  rng=np.random.default_rng(0)) as w:
        w.step(60)
        cam = SimKinect(w, 80, 60)
        np.testing.assert_allclose(cam.camera_in_base[:3, 3], [CAM_X, 0.0, CAM_Z])
        np.testing.assert_allclose(cam.camera_in_base[:3, :3], OPTICAL_TO_BODY)
        x, y, yaw = w.robot_pose()
        expected = planar_pose_matrix(x, y, yaw) @ cam.camera_in_base
        np.testing.assert_allclose(cam.ground_truth_camera_pose(), expected, atol=2e-3)


def test_frames_only_when_due():
    with SimWorld({}, rng=np.random.default_rng(0)) as w:
        base = SimDriveBase(w, control_rate_hz=30)
        cam = SimKinect(w, 40, 30, rate_hz=15)
        stamps = []
        assert cam.read() is not None                      # t = 0 is due
        assert cam.read() is None                          # nothing new at the same time
        for _ in range(30):                                # 1 s of 30 Hz ticks
            base.tick()
            frame = cam.read()
            if frame is not None:
                stamps.append(frame.stamp_s)
        np.testing.assert_allclose(stamps, np.arange(1, 16) / 15, atol=1e-9)


def test_same_seed_same_frame_other_seed_differs():
    frames = []
    for seed in (5, 5, 6):
        with wall_world(1.5, seed=seed) as w:
            frames.append(SimKinect(w, 64, 48).read().depth_m)
    assert np.array_equal(frames[0], frames[1])
    assert not np.array_equal(frames[0], frames[2])


def test_robot_does_not_see_itself():
    """The rasteriser draws the robot's own body too: nothing may be nearer than the floor."""
    with SimWorld({}, rng=np.random.default_rng(0)) as w:
        cam = SimKinect(w, 160, 120, renderer="tiny")
        true = cam.render_true_depth()
        K = cam.intrinsics
        nearest_floor = CAM_Z / ((K.height - 1 - K.cy) / K.fy)
        assert np.isfinite(true).any()
        assert true.min() >= nearest_floor * 0.97


def furnished(**kw) -> SimWorld:
    spec = {"walls": [{"start_m": [2.5, -3], "end_m": [2.5, 3]},
                      {"start_m": [-3, 2], "end_m": [3, 2], "height_m": 0.5}],
            "boxes": [{"center_m": [1.5, 0.4], "size_m": [0.3, 0.4, 0.2], "yaw_rad": 0.5},
                      {"center_m": [1.8, -0.6], "size_m": [0.4, 0.4, 1.0]}],
            "cylinders": [{"center_m": [1.2, -0.1], "radius_m": 0.1, "height_m": 0.6}],
            "movers": [{"waypoints_m": [[3.0, 1.0], [3.2, -1.0]], "radius_m": 0.3}],
            "robot_start": {"xy_m": [0.0, 0.1], "yaw_rad": 0.1}}
    return SimWorld(spec, rng=np.random.default_rng(0), **kw)


def test_prism_depth_equals_egl_render():
    """The exact column ray cast against PyBullet's OpenGL depth buffer (EGL)."""
    with furnished(egl=True) as w:
        if not w.egl_loaded:
            pytest.skip("PyBullet eglRenderer plugin does not load here")
        w.step(100)
        prism = SimKinect(w, 160, 120, renderer="prism").render_true_depth()
        egl_cam = SimKinect(w, 160, 120, renderer="egl")
        assert egl_cam.renderer == "egl"
        egl = egl_cam.render_true_depth()
    assert np.mean(np.isfinite(prism) == np.isfinite(egl)) > 0.995
    both = np.isfinite(prism) & np.isfinite(egl)
    diff = np.abs(prism[both] - egl[both])
    assert np.median(diff) < 0.003                          # well within sigma_z (>= 1.2 mm)
    assert np.mean(diff > 0.02) < 0.005                     # only silhouette-edge pixels
    # the scene has content at several depths (not a trivial agreement)
    assert np.ptp(prism[both]) > 1.5


def test_render_depth_box_top_and_cylinder_known_answers():
    from apfnav.robot.camera import CameraIntrinsics

    K = CameraIntrinsics.from_fov(160, 120, 57, 43)
    # a low box (top 0.1 m) 1 m ahead: the rays that pass over its front edge see its top
    box = np.array([[1.5, 0.0, 0.5, 2.0, 0.0, 0.1]])         # front face at x = 1.0
    img = render_depth(K, (0.0, 0.0, 0.3), 0.0, box, np.zeros((0, 4)))
    t = (np.arange(120) - K.cy) / K.fy
    col = img[:, 80]
    side = (t * 1.0 >= 0.2) & (t * 1.0 <= 0.3)                # hits the face at z = 1
    np.testing.assert_allclose(col[side], 1.0, rtol=1e-6)
    top = (t > 0.2 / 2.0) & (t < 0.2)                        # enters above, lands on the top
    np.testing.assert_allclose(col[top], 0.2 / t[top], rtol=1e-5)
    # a cylinder of radius 0.5 at 3 m straight ahead: the centre column hits at z = 2.5
    cyl = np.array([[3.0, 0.0, 0.5, 2.0]])
    img = render_depth(K, (0.0, 0.0, 0.3), 0.0, np.zeros((0, 6)), cyl, floor=False)
    assert img[40, 80] == pytest.approx(2.5, abs=2e-3)   # column 80 is 0.5 px off axis
    # rotate the camera by 90 deg: the cylinder is then at (0, 3)
    img2 = render_depth(K, (0.0, 0.0, 0.3), math.pi / 2, np.zeros((0, 6)),
                        np.array([[0.0, 3.0, 0.5, 2.0]]), floor=False)
    np.testing.assert_array_equal(img, img2)


def test_buffer_to_depth_formula():
    near, far = 0.01, 5.0
    z = np.array([0.5, 1.0, 2.0, 4.0])
    buf = (far - far * near / z) / (far - near)             # the inverse of the formula
    np.testing.assert_allclose(buffer_to_depth(buf, near, far), z, rtol=1e-5)
    assert np.isinf(buffer_to_depth(np.array([1.0]), near, far)[0])


@pytest.mark.parametrize("kwargs, name", [({"rate_hz": 7}, "rate_hz"), ({"rate_hz": 0}, "rate_hz"),
                                          ({"width": 0}, "width"), ({"renderer": "vulkan"},
                                                                    "renderer"),
                                          ({"hfov_deg": 190}, "hfov_deg")])
def test_bad_parameters_named(kwargs, name):
    with SimWorld({}, rng=np.random.default_rng(0)) as w:
        with pytest.raises(ValueError, match=name):
            SimKinect(w, **kwargs)


def test_egl_needs_world_with_plugin():
    with SimWorld({}, rng=np.random.default_rng(0)) as w:
        with pytest.raises(ValueError, match="egl"):
            SimKinect(w, 40, 30, renderer="egl")


def test_custom_range_model():
    with wall_world(2.0) as w:
        cam = SimKinect(w, 80, 60, model=KinectModel(range_min_m=0.5, range_max_m=1.5))
        assert np.all(cam.read().depth_m[wall_rows(cam, 2.0)] == 0)


def grid_world(**kw) -> SimWorld:
    """A 6 x 6 m room from an occupancy grid (0.1 m cells) with a few pillars."""
    cells = np.zeros((60, 60), bool)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = True
    cells[20:24, 40:43] = True                   # pillar ahead-left
    cells[35:38, 30:50] = True                   # a low-row bar ahead-right
    spec = {"occupancy": {"cells": cells, "resolution_m": 0.1, "origin_m": [-3.0, -3.0],
                          "height_m": 1.2},
            "robot_start": {"xy_m": [-1.0, 0.0], "yaw_rad": 0.0}}
    return SimWorld(spec, rng=np.random.default_rng(0), **kw)


def test_grid_walls_prism_depth_equals_egl_render():
    with grid_world(egl=True) as w:
        if not w.egl_loaded:
            pytest.skip("PyBullet eglRenderer plugin does not load here")
        w.step(10)
        prism = SimKinect(w, 160, 120, renderer="prism").render_true_depth()
        egl = SimKinect(w, 160, 120, renderer="egl").render_true_depth()
    both = np.isfinite(prism) & np.isfinite(egl)
    assert np.mean(np.isfinite(prism) == np.isfinite(egl)) > 0.995
    diff = np.abs(prism[both] - egl[both])
    assert np.median(diff) < 0.003 and np.mean(diff > 0.02) < 0.01
    # the far wall (inner face at x = 2.9, camera at x = -0.95) is seen at 3.85 m
    assert np.max(prism[both]) == pytest.approx(3.85, abs=0.15)


def test_grid_wall_depth_known_answer():
    with grid_world() as w:
        cam = SimKinect(w, 160, 120)
        true = cam.render_true_depth()
        # the pillar: cells rows 20-23, cols 40-42 -> x in [1.0, 1.3], y in [0.6, 1.0]
        # its front face at x = 1.0 is 1.95 m ahead of the camera (x = -0.95)
        K = cam.intrinsics
        u = int(round(K.cx - K.fx * 0.8 / 1.95))  # column looking at y = 0.8 at that depth
        assert true[40, u] == pytest.approx(1.95, abs=1e-4)
