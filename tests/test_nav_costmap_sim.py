"""Costmap from a simulated Kinect frame agrees with the ground-truth grid.

Ties the conventions together: the config's world spec builds the PyBullet
world, the simulated Kinect renders it, depth is back-projected with the true
pose, and the costmap's marked and cleared cells must match the config's
rasterised static grid (within one cell of Kinect noise and quantisation).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pybullet")

from apfnav.nav.costmap import Costmap, dilate  # noqa: E402
from apfnav.robot.camera import depth_to_points, planar_pose_matrix  # noqa: E402
from apfnav.robot.sim_kinect import SimKinect  # noqa: E402
from apfnav.robot.sim_world import SimWorld  # noqa: E402

from apfnav.config import load_config  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def test_kinect_frame_marks_the_u_trap_and_clears_the_free_space():
    cfg = load_config(CONFIGS / "u_trap.yaml", ["robot.kinect.width=160",
                                                 "robot.kinect.height=120"])
    truth = cfg.static_grid()
    k = cfg.robot.kinect
    with SimWorld(cfg.world_spec(), rng=cfg.rng()) as world:
        cam = SimKinect(world, k.width, k.height, k.rate_hz, k.hfov_deg, k.vfov_deg)
        frame = cam.read()
        x, y, th = world.robot_pose()
    T = planar_pose_matrix(x, y, th) @ frame.camera_in_base
    pts = depth_to_points(frame.depth_m, frame.intrinsics, T)
    c = cfg.nav.costmap
    pts = pts[(pts[:, 2] >= c.height_min_m) & (pts[:, 2] <= c.height_max_m)]
    cm = Costmap(truth.shape, truth.resolution_m, truth.origin_m,
                 range_max_m=k.range_max_m)
    cm.update(pts[:, :2], (x, y))

    marked = cm.occupied
    assert marked.sum() > 50  # the U's arms and back wall are in view
    # Kinect noise at 3.6 m: sigma_z ~ 2 cm plus a 4 cm disparity step, about a cell
    assert dilate(truth.occupied, 1.5)[marked].mean() >= 0.98
    assert dilate(truth.occupied, 3.0)[marked].all()
    # the U's back wall (x = 4.6 m, 3.6 m ahead) is seen across the view's width
    back = truth.world_to_cell(np.array([[4.6, 2.6], [4.6, 3.4]]))
    band = marked[back[1, 1]:back[0, 1] + 1, back[0, 0] - 2:back[0, 0] + 3]
    assert band.any(axis=1).mean() > 0.9
    cleared = cm.log_odds < 0
    assert cleared.sum() > 500
    # rays are traced to end-cell centres, so a ray grazing a wall face may cut a
    # corner of a wall cell: rare (and a known map is never cleared)
    assert truth.occupied[cleared].mean() < 0.005
