"""Detection from depth: analytic depth images of cylinders in a room, seen by a pinhole camera."""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.nav.grid import GridMap
from apfnav.robot.camera import OPTICAL_TO_BODY, CameraIntrinsics, planar_pose_matrix, pose_matrix
from apfnav.tracking.detect import DetectorParams, detect, points_from_depth
from apfnav.tracking.noise import (
    kinect_axial_sigma_m,
    kinect_lateral_sigma_m,
    measurement_covariance,
)
from apfnav.tracking.synthetic import render_depth

ROOM = (-1.0, -3.0, 5.0, 3.0)
K = CameraIntrinsics.from_fov(640, 480, 57.0, 43.0)


def camera_pose(x=0.0, y=0.0, yaw=0.0, z=0.5):
    return planar_pose_matrix(x, y, yaw, z) @ pose_matrix(np.zeros(3), OPTICAL_TO_BODY)


def room_map(res=0.05):
    xmin, ymin, xmax, ymax = ROOM
    cols, rows = int(round((xmax - xmin) / res)), int(round((ymax - ymin) / res))
    occ = np.zeros((rows, cols), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return GridMap(occ, res, (xmin, ymin))


def test_cylinder_in_front_of_wall_is_found_at_its_centre():
    T = camera_pose()
    depth = render_depth(K, T, [(2.5, 0.3, 0.2, 1.5)], room_m=ROOM)
    pts = points_from_depth(depth, K, T, stride=2)
    dets = detect(pts, room_map(), np.array([0.0, 0.0]))
    assert len(dets) == 1
    d = dets[0]
    # surface centroid alone would be pi r / 4 = 0.157 m short; the cylinder model corrects it
    assert np.hypot(*(d.centroid_m - [2.5, 0.3])) < 0.03
    assert abs(d.radius_m - 0.2) < 0.03
    assert abs(d.range_m - np.hypot(2.5, 0.3)) < 0.03
    assert d.covariance.shape == (2, 2) and np.all(np.linalg.eigvalsh(d.covariance) > 0)


def test_nan_pixels_and_two_cylinders():
    T = camera_pose(yaw=0.1)
    depth = render_depth(K, T, [(2.0, -0.5, 0.25, 1.2), (3.5, 0.8, 0.15, 1.7)], room_m=ROOM)
    rng = np.random.default_rng(0)
    depth[rng.random(depth.shape) < 0.2] = np.nan
    dets = detect(points_from_depth(depth, K, T, stride=2), room_map(), np.array([0.0, 0.0]))
    assert len(dets) == 2
    found = sorted((tuple(d.centroid_m) for d in dets), key=lambda c: c[0])
    assert np.allclose(found[0], (2.0, -0.5), atol=0.04)
    assert np.allclose(found[1], (3.5, 0.8), atol=0.04)


def test_without_static_map_the_walls_are_rejected_by_extent_only():
    T = camera_pose()
    depth = render_depth(K, T, [(2.5, 0.3, 0.2, 1.5)], room_m=ROOM)
    pts = points_from_depth(depth, K, T, stride=2)
    dets = detect(pts, None, np.array([0.0, 0.0]))
    # the far wall is one cluster wider than max_extent_m; only the cylinder remains
    assert len(dets) == 1 and np.hypot(*(dets[0].centroid_m - [2.5, 0.3])) < 0.03
    wide = detect(pts, None, np.array([0.0, 0.0]), DetectorParams(max_extent_m=20.0))
    # the wall (split by the cylinder's shadow) comes back once the extent limit is lifted
    assert len(wide) >= 2
    assert max(float(d.extent_m.max()) for d in wide) > 1.2


def test_mapped_obstacle_is_not_a_detection():
    T = camera_pose()
    depth = render_depth(K, T, [(2.5, 0.3, 0.2, 1.5)], room_m=ROOM)
    m = room_map()
    r = m.world_to_cell(np.array([[2.5, 0.3]]))[0]
    m.occupied[r[1] - 4:r[1] + 5, r[0] - 4:r[0] + 5] = True  # the cylinder is in the map
    assert detect(points_from_depth(depth, K, T, stride=2), m, np.zeros(2)) == []


def test_empty_inputs():
    assert detect(np.zeros((0, 3)), room_map(), np.zeros(2)) == []
    depth = np.zeros((K.height, K.width), dtype=np.float32)
    assert detect(points_from_depth(depth, K, camera_pose()), None, np.zeros(2)) == []
    nan = np.full((K.height, K.width), np.nan, dtype=np.float32)
    assert points_from_depth(nan, K, camera_pose()).shape == (0, 3)


def test_bad_input_names_the_parameter():
    with pytest.raises(ValueError, match="points_world"):
        detect(np.zeros((5, 2)), None, np.zeros(2))
    with pytest.raises(ValueError, match="sensor_xy_m"):
        detect(np.zeros((5, 3)), None, np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="height_max_m"):
        detect(np.zeros((5, 3)), None, np.zeros(2),
               DetectorParams(height_min_m=1.0, height_max_m=0.5))
    with pytest.raises(ValueError, match="T_world_cam"):
        points_from_depth(np.zeros((K.height, K.width)), K, np.eye(3))


def test_kinect_noise_model_values_and_growth_with_depth():
    # Nguyen et al. 2012: sigma_z = 0.0012 + 0.0019 (z - 0.4)^2, plus quantisation
    z = np.array([0.4, 1.0, 2.0, 4.0])
    base = 0.0012 + 0.0019 * (z - 0.4) ** 2
    q = 0.00307 * z**2 / np.sqrt(12)
    assert np.allclose(kinect_axial_sigma_m(z), np.hypot(base, q))
    assert np.allclose(kinect_lateral_sigma_m(2.0), 0.8 * 2.0 / 594.0)
    R1 = measurement_covariance(np.array([1.0, 0.0]), np.zeros(2))
    R4 = measurement_covariance(np.array([0.0, 4.0]), np.zeros(2))
    assert np.trace(R4) > np.trace(R1)
    # the larger axis is along the viewing ray (here +y)
    w, v = np.linalg.eigh(R4)
    assert abs(abs(v[:, np.argmax(w)] @ [0.0, 1.0]) - 1.0) < 1e-9


def test_end_to_end_depth_to_tracks():
    """Rendered depth frames of two walking cylinders -> detections -> two stable tracks."""
    from apfnav.tracking.tracker import MultiTargetTracker

    K2 = CameraIntrinsics.from_fov(320, 240, 57.0, 43.0)
    T = camera_pose()
    m = room_map()
    trk = MultiTargetTracker()
    errs = []
    for k in range(45):
        t = k / 15
        a = (2.0 + 0.3 * t, -0.8 + 0.4 * t)
        b = (3.5, 1.0 - 0.5 * t)
        depth = render_depth(K2, T, [(*a, 0.22, 1.6), (*b, 0.2, 1.6)], room_m=ROOM)
        trk.update(detect(points_from_depth(depth, K2, T), m, np.zeros(2)), t)
        if k >= 10:
            assert len(trk.confirmed_tracks) == 2
            for tr in trk.confirmed_tracks:
                errs.append(min(np.hypot(*(tr.position - a)), np.hypot(*(tr.position - b))))
    assert {tr.id for tr in trk.tracks} == {1, 2}
    assert np.sqrt(np.mean(np.square(errs))) < 0.04
    v = sorted(tuple(np.round(tr.velocity, 1)) for tr in trk.tracks)
    assert np.allclose(v, sorted([(0.3, 0.4), (0.0, -0.5)]), atol=0.15)


def test_static_margin_matches_the_distance_transform():
    from apfnav.tracking.detect import _near_occupied, static_explained_mask

    rng = np.random.default_rng(2)
    m = GridMap(rng.random((60, 80)) < 0.03, 0.05, (-1.0, -2.0))
    r, c = np.mgrid[0:60, 0:80]
    for margin in (0.0, 0.05, 0.12, 0.2):
        near = _near_occupied(m, r.ravel(), c.ravel(), margin).reshape(60, 80)
        assert np.array_equal(near, static_explained_mask(m, margin))
