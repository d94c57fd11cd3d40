"""The GUI's camera framing (pure math, no window) and that nothing of the GUI runs in
DIRECT mode."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from apfnav.nav.costmap import Costmap
from apfnav.robot.sim_gui import (
    CameraPose,
    SimGui,
    camera_basis,
    camera_eye,
    frame_bounds,
    frame_points,
    is_gui,
    project_ndc,
    world_bounds,
)
from apfnav.robot.sim_world import SimWorld

from apfnav.config import load_config
from apfnav.recording import NO_RECORDER, recorder_for
from apfnav.recording.live_view import occupied_near


@pytest.mark.parametrize("yaw, pitch", [(0, -30), (90, -30), (30, -60), (-120, -85), (200, -10)])
def test_camera_basis_and_eye_match_pybullets_view_matrix(yaw, pitch):
    target, dist = [1.0, 2.0, 0.5], 4.0
    V = np.array(p.computeViewMatrixFromYawPitchRoll(target, dist, yaw, pitch, 0, 2))
    Vi = np.linalg.inv(V.reshape(4, 4).T)   # camera -> world (OpenGL: looks along -z)
    f, r, u = camera_basis(yaw, pitch)
    # (PyBullet's matrices are float32)
    assert np.allclose(-Vi[:3, 2], f, atol=1e-6) and np.allclose(Vi[:3, 0], r, atol=1e-6)
    assert np.allclose(Vi[:3, 1], u, atol=1e-6)
    assert np.allclose(Vi[:3, 3], camera_eye(CameraPose(dist, yaw, pitch, tuple(target))),
                       atol=1e-5)


def test_projection_matches_an_opengl_projection_with_90_degrees_vertical():
    cam = CameraPose(5.0, 30.0, -60.0, (1.0, 2.0, 0.0))
    aspect = 1024 / 768
    pts = np.array([[1.0, 2.0, 0.0], [3.0, 1.0, 0.5], [0.0, 4.0, 1.0]])
    ndc, z = project_ndc(pts, cam, aspect=aspect)
    V = np.array(p.computeViewMatrixFromYawPitchRoll(list(cam.target_m), 5.0, 30.0, -60.0, 0, 2))
    P = np.array(p.computeProjectionMatrixFOV(90.0, aspect, 0.01, 1000.0))
    clip = np.c_[pts, np.ones(3)] @ V.reshape(4, 4) @ P.reshape(4, 4)   # row vectors
    assert np.allclose(ndc, clip[:, :2] / clip[:, 3:4], atol=1e-5)
    assert ndc[0] == pytest.approx([0.0, 0.0], abs=1e-12) and z[0] == pytest.approx(5.0)


@pytest.mark.parametrize("size, aspect, yaw", [((8.0, 6.0), 4 / 3, 0.0), ((3.0, 12.0), 4 / 3, 90.0),
                                               ((20.0, 20.0), 16 / 9, 0.0),
                                               ((5.0, 2.0), 0.75, 90.0)])
def test_framing_keeps_the_world_inside_and_touches_the_margin(size, aspect, yaw):
    lo, hi = (-1.0, 0.5), (size[0] - 1.0, size[1] + 0.5)
    cam = frame_bounds(lo, hi, height_m=1.0, aspect=aspect, margin=0.05)
    corners = np.array([(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (0.0, 1.0)])
    ndc, depth = project_ndc(corners, cam, aspect=aspect)
    assert (depth > 0).all()
    assert np.abs(ndc).max() == pytest.approx(0.95)       # tight: one corner on the margin
    assert cam.target_m == pytest.approx((0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.0))
    # the longer side of the floor along the longer side of the window
    assert cam.yaw_deg == yaw
    # a closer camera would cut a corner off
    closer = CameraPose(cam.distance_m * 0.97, cam.yaw_deg, cam.pitch_deg, cam.target_m)
    assert np.abs(project_ndc(corners, closer, aspect=aspect)[0]).max() > 0.95


def test_frame_points_of_one_point_is_the_minimum_distance():
    cam = frame_points(np.array([[2.0, 3.0, 0.0]]), (2.0, 3.0, 0.0), 10.0, -45.0)
    assert cam.distance_m == 0.5
    with pytest.raises(ValueError, match="margin"):
        frame_points(np.zeros((1, 3)), (0, 0, 0), 0, -45, margin=1.0)


def test_world_bounds_of_rotated_boxes_cylinders_and_points():
    boxes = np.array([[2.0, 1.0, 1.0, 0.5, math.pi / 2, 1.0]])   # 2 x 1 turned: 1 x 2
    cyl = np.array([[5.0, 5.0, 0.5, 1.0]])
    lo, hi = world_bounds(boxes, cyl, [(-1.0, 0.0)])
    assert np.allclose(lo, [-1.0, 0.0]) and np.allclose(hi, [5.5, 5.5])
    lo, hi = world_bounds(boxes, np.zeros((0, 4)))
    assert np.allclose(lo, [1.5, 0.0]) and np.allclose(hi, [2.5, 2.0])


def test_nothing_of_the_gui_runs_in_direct_mode():
    cfg = load_config(Path(__file__).parents[1] / "configs" / "demo.yaml")
    with SimWorld(cfg.world_spec(), rng=np.random.default_rng(0)) as w:
        assert w.view is None and not is_gui(w.client)
        with pytest.raises(ValueError, match="no GUI"):
            SimGui(w.client)

        class Parts:   # what recorder_for reads of a session's parts
            world, camera, costmap = w, None, None

        assert recorder_for(cfg, None, Parts()) is NO_RECORDER


def test_occupied_near_is_the_nearest_cells_within_the_radius():
    c = Costmap((20, 20), 0.1, (0.0, 0.0))
    c.known[:] = False
    c.known[10, 3] = c.known[10, 15] = c.known[0, 0] = True   # rows from the top
    c.reset()
    xy = occupied_near(c, np.array([0.5, 0.95]), radius_m=1.0, max_cells=5)
    # cell (col 3, row 10) is at (0.35, 0.95); (15, 10) at (1.55, 0.95) and (0, 0) at
    # (0.05, 1.95) are farther than 1 m
    assert np.allclose(xy, [[0.35, 0.95]])
    near2 = occupied_near(c, np.array([0.5, 0.95]), radius_m=5.0, max_cells=2)
    assert np.allclose(near2, [[0.35, 0.95], [1.55, 0.95]])    # the nearest first
