"""The PyBullet world: movers, collisions, grid walls, ground truth, bad input."""

import math

import numpy as np
import pybullet as p
import pytest
from apfnav.robot.sim_movers import WaypointPath
from apfnav.robot.sim_occupancy import grid_rectangles, rectangles_to_boxes
from apfnav.robot.sim_world import SimWorld


def world(spec=None, seed=0, **kw):
    return SimWorld(spec or {}, rng=np.random.default_rng(seed), **kw)


# ----------------------------------------------------------------- movers
def test_waypoint_loop_position_and_speed():
    path = WaypointPath([[0, 0], [2, 0], [2, 1]], speed_m_s=0.5, mode="loop")
    # loop: 2 + 1 + sqrt(5) m
    assert path.length_m == pytest.approx(3 + math.sqrt(5))
    assert path.state(2.0)[:2] == pytest.approx((1.0, 0.0))          # 1 m along leg 1
    assert path.state(5.0)[:2] == pytest.approx((2.0, 0.5))          # 2.5 m: on leg 2
    x, y, vx, vy = path.state(7.0)                                   # 3.5 m: closing leg
    assert math.hypot(vx, vy) == pytest.approx(0.5)
    assert (x, y) == pytest.approx((2 - 0.5 * 2 / math.sqrt(5), 1 - 0.5 / math.sqrt(5)))
    assert path.state(path.period_s + 2.0)[:2] == pytest.approx((1.0, 0.0))


def test_waypoint_pingpong_and_once_and_start_time():
    pp = WaypointPath([[0, 0], [1, 0]], 0.5, mode="pingpong")
    assert pp.state(3.0)[:3] == pytest.approx((0.5, 0.0, -0.5))       # on the way back
    once = WaypointPath([[0, 0], [1, 0]], 0.5, mode="once", start_time_s=1.0)
    assert once.state(0.5) == (0.0, 0.0, 0.0, 0.0)
    assert once.state(2.0)[:2] == pytest.approx((0.5, 0.0))
    assert once.state(10.0) == (1.0, 0.0, 0.0, 0.0)


def test_mover_in_world_follows_its_loop_at_its_speed():
    spec = {"movers": [{"waypoints_m": [[2, 0], [4, 0], [4, 2], [2, 2]], "speed_m_s": 0.8,
                        "radius_m": 0.2}]}
    with world(spec) as w:
        path = WaypointPath([[2, 0], [4, 0], [4, 2], [2, 2]], 0.8, "loop")
        positions = []
        for _ in range(12):                       # 12 x 1 s covers a full 10 s loop
            w.step(240)
            body, x, y, vx, vy, r = w.mover_states()[0]
            ex, ey, evx, evy = path.state(w.time_s)
            assert (x, y) == pytest.approx((ex, ey), abs=1e-9)
            assert math.hypot(vx, vy) == pytest.approx(0.8)
            # the physics body is where the ground truth says
            pos, _ = p.getBasePositionAndOrientation(body, physicsClientId=w.client)
            assert pos[:2] == pytest.approx((x, y), abs=1e-6)
            positions.append((x, y))
        assert w.time_s == pytest.approx(12.0)
        # 12 s at 0.8 m/s on an 8 m loop = 1.2 loops: 9.6 m -> 1.6 m along the first leg
        assert positions[-1] == pytest.approx((3.6, 0.0), abs=1e-9)


# ------------------------------------------------------------- collisions
def test_driving_into_a_wall_counts_one_collision():
    from apfnav.robot.drive import StatusFlags
    from apfnav.robot.sim_base import SimDriveBase

    spec = {"walls": [{"start_m": [0.8, -1], "end_m": [0.8, 1]}]}   # face at 0.75 m
    with world(spec) as w:
        base = SimDriveBase(w)
        base.set_twist(0.3, 0.0)
        flags = StatusFlags.NONE
        for _ in range(150):                      # 5 s: reaches the wall and pushes on
            flags |= base.tick().flags
        assert w.collisions == 1                  # one event, not one per step
        assert w.in_contact()
        assert flags & StatusFlags.BUMPER
        x = w.robot_pose()[0]
        assert x == pytest.approx(0.75 - 0.178, abs=0.02)     # body front on the wall face
        base.set_twist(-0.3, 0.0)                 # back off, then hit it again
        for _ in range(30):
            base.tick()
        assert not w.in_contact()
        base.set_twist(0.3, 0.0)
        for _ in range(60):
            base.tick()
        assert w.collisions == 2


def test_free_drive_has_no_collision():
    from apfnav.robot.sim_base import SimDriveBase

    with world({"walls": [{"start_m": [3, -1], "end_m": [3, 1]}]}) as w:
        base = SimDriveBase(w)
        base.set_twist(0.3, 0.2)
        for _ in range(90):
            base.tick()
        assert w.collisions == 0 and not w.in_contact()


# ----------------------------------------------------------- grid walls
def test_grid_rectangles_cover_exactly():
    rng = np.random.default_rng(0)
    grid = rng.random((40, 50)) < 0.3
    rects = grid_rectangles(grid)
    cover = np.zeros(grid.shape, int)
    for r0, c0, r1, c1 in rects:
        cover[r0:r1, c0:c1] += 1
    assert np.array_equal(cover, grid.astype(int))            # exact and disjoint


def test_room_border_merges_to_four_boxes():
    grid = np.zeros((100, 120), bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    assert len(grid_rectangles(grid)) == 4


def test_grid_convention_row0_top_origin_lower_left():
    cells = np.zeros((3, 4), bool)
    cells[0, 1] = True                             # top row, second column
    (cx, cy, sx, sy), = rectangles_to_boxes(grid_rectangles(cells), 3, 0.5, (10.0, 20.0))
    assert (cx, cy, sx, sy) == pytest.approx((10.75, 21.25, 0.5, 0.5))
    with world({"occupancy": {"cells": cells, "resolution_m": 0.5, "origin_m": [10, 20],
                              "height_m": 0.7}}) as w:
        boxes, cyl = w.prisms()
        np.testing.assert_allclose(boxes, [[10.75, 21.25, 0.25, 0.25, 0.0, 0.7]])
        assert len(cyl) == 0


def test_add_and_remove_box():
    with world() as w:
        body = w.add_box((1.0, 2.0), (0.5, 0.4, 1.0), 0.3)
        boxes, _ = w.prisms()
        np.testing.assert_allclose(boxes, [[1.0, 2.0, 0.25, 0.2, 0.3, 1.0]])
        w.remove_body(body)
        assert len(w.prisms()[0]) == 0
        with pytest.raises(ValueError, match="body_id"):
            w.remove_body(body)


def test_robot_start_pose_ground_truth():
    with world({"robot_start": {"xy_m": [1.5, -0.5], "yaw_rad": 1.0}}) as w:
        w.step(120)
        x, y, yaw = w.robot_pose()
        assert (x, y, yaw) == pytest.approx((1.5, -0.5, 1.0), abs=1e-3)
        v, vl, om = w.robot_velocity()
        assert abs(v) < 1e-3 and abs(om) < 1e-3


# -------------------------------------------------------------- bad input
@pytest.mark.parametrize("spec, match", [
    ({"boxes": [{"center_m": [0, 0], "size_m": [1, 0, 1]}]}, r"boxes\[0\].size_m\[1\]"),
    ({"walls": [{"start_m": [0, 0], "end_m": [1, 0], "height_m": -1}]}, r"walls\[0\].height_m"),
    ({"cylinders": [{"center_m": [0, 0], "radius_m": 0}]}, r"cylinders\[0\].radius_m"),
    ({"movers": [{"waypoints_m": [[0, 0]]}]}, r"movers\[0\].waypoints_m"),
    ({"movers": [{"waypoints_m": [[0, 0], [1, 0]], "speed_m_s": 0}]}, r"movers\[0\].speed_m_s"),
    ({"movers": [{"waypoints_m": [[0, 0], [1, 0]], "mode": "circle"}]}, r"movers\[0\].mode"),
    ({"occupancy": {"cells": np.ones((2, 2), bool), "resolution_m": 0}},
     "occupancy.resolution_m"),
    ({"bxoes": []}, "bxoes"),
    ({"boxes": [{"center_m": [0, 0], "size_m": [1, 1, 1], "colour": 1}]}, "colour"),
])
def test_bad_spec_names_key_and_value(spec, match):
    with pytest.raises(ValueError, match=match):
        world(spec)


def test_unknown_urdf_path():
    with pytest.raises(ValueError, match="urdf_path.*nope.urdf"):
        world(urdf_path="/nonexistent/nope.urdf")


def test_bad_step_count():
    with world() as w, pytest.raises(ValueError, match="n_steps"):
        w.step(-1)


def test_grid_walls_are_solid_and_removable():
    from apfnav.robot.sim_base import SimDriveBase

    cells = np.zeros((20, 20), bool)
    cells[:, 12] = True                            # a wall at x in [1.2, 1.3]
    spec = {"occupancy": {"cells": cells, "resolution_m": 0.1, "origin_m": [0.0, -1.0]},
            "robot_start": {"xy_m": [0.5, 0.0], "yaw_rad": 0.0}}
    with world(spec) as w:
        base = SimDriveBase(w)
        base.set_twist(0.3, 0.0)
        for _ in range(120):
            base.tick()
        assert w.collisions == 1
        assert w.robot_pose()[0] == pytest.approx(1.2 - 0.178, abs=0.02)
        (body,) = w.contact_bodies()
        w.remove_body(body)                         # the grid wall opens
        assert len(w.prisms()[0]) == 0
        for _ in range(60):
            base.tick()
        assert w.robot_pose()[0] > 1.3
