"""The GUI's numeric parts without a window (camera framing, follow camera, keys, the
debug items' replace-in-place policy, the redraw rate), that nothing of the GUI runs
in DIRECT mode, and, where an X display and ``xdotool`` are present, the real window:
keys typed into it toggle follow and reframe, and redraws replace the items in place."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from apfnav.nav.costmap import Costmap
from apfnav.robot.sim_gui import (
    FOLLOW_DISTANCE_M,
    KEY_FOLLOW,
    KEY_REFRAME,
    CameraPose,
    SimGui,
    camera_basis,
    camera_eye,
    current_camera,
    follow_camera,
    frame_bounds,
    frame_points,
    is_gui,
    key_actions,
    pool_slots,
    project_ndc,
    redraw_due,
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


TAP = p.KEY_WAS_TRIGGERED | p.KEY_WAS_RELEASED   # pressed and let go between two readings


DOWN = p.KEY_WAS_TRIGGERED | p.KEY_IS_DOWN   # pressed, still held


@pytest.mark.parametrize("events, follow, want", [
    ({}, False, (False, False)),
    ({KEY_FOLLOW: DOWN}, False, (False, False)),               # acts when let go
    ({KEY_FOLLOW: p.KEY_IS_DOWN}, True, (True, False)),        # held
    ({KEY_FOLLOW: p.KEY_WAS_RELEASED}, False, (True, False)),  # let go
    ({KEY_FOLLOW: TAP}, True, (False, False)),                 # pressed and let go
    ({KEY_REFRAME: p.KEY_WAS_RELEASED}, True, (False, True)),
    ({KEY_REFRAME: TAP}, False, (False, True)),
    ({KEY_FOLLOW: TAP, KEY_REFRAME: TAP}, False, (False, True)),   # reframe wins
    ({ord("x"): TAP}, True, (True, False)),
])
def test_key_actions(events, follow, want):
    assert key_actions(events, follow) == want


def test_one_toggle_per_press_however_the_readings_split_it():
    """A press read over three readings (down, held, up), one within a reading (TAP),
    and a quick tap whose press PyBullet dropped (release only): one toggle each."""
    follow, states = False, []
    for ev in [{}, {KEY_FOLLOW: DOWN}, {KEY_FOLLOW: p.KEY_IS_DOWN},
               {KEY_FOLLOW: p.KEY_WAS_RELEASED}, {KEY_FOLLOW: TAP}, {},
               {KEY_FOLLOW: p.KEY_WAS_RELEASED}]:
        follow, _ = key_actions(ev, follow)
        states.append(follow)
    assert states == [False, False, False, True, False, False, True]


@pytest.mark.parametrize("dist", [1.2, 3.0, 14.0])
def test_follow_camera_centres_the_robot_and_keeps_the_users_angles(dist):
    user = CameraPose(dist, 37.0, -41.0, (4.0, 3.0, 0.0))
    cam = follow_camera(user, (1.5, -0.5))
    assert (cam.yaw_deg, cam.pitch_deg) == (37.0, -41.0)
    assert cam.distance_m == min(dist, FOLLOW_DISTANCE_M)
    ndc, depth = project_ndc(np.array([[1.5, -0.5, 0.0]]), cam)
    assert np.allclose(ndc, 0.0, atol=1e-12) and depth[0] == pytest.approx(cam.distance_m)


def test_pool_slots_replace_in_place_and_never_re_add():
    """Over a run of redraws wanting 3, 5, 2, 0, 4, 5 items: items are added only while
    the pool grows (5 in all, the most ever wanted), every other draw is a replace,
    and the slots beyond what is wanted are hidden, not removed."""
    pooled, added, replaced = 0, 0, 0
    for wanted in (3, 5, 2, 0, 4, 5):
        slots = pool_slots(wanted, pooled)
        assert [i for i, _, _ in slots] == list(range(max(wanted, pooled)))
        assert sum(not hide for _, _, hide in slots) == wanted
        assert all(replace == (i < pooled) for i, replace, _ in slots)
        added += sum(not r for _, r, _ in slots)
        replaced += sum(r for _, r, _ in slots)
        pooled = max(pooled, wanted)
    assert added == 5 and pooled == 5 and replaced == 3 + 5 + 5 + 5 + 5


def test_redraws_come_at_the_rate_in_session_time():
    """At 5 Hz and 30 ticks/s: a redraw at t = 0, 0.2, 0.4, ... (every 6th tick), 10 in 2 s."""
    period, last, drawn = 1 / 5, -math.inf, []
    for k in range(60):
        t = k / 30
        if redraw_due(t, last, period):
            drawn.append(k)
            last = t
    assert drawn == list(range(0, 60, 6))


def _display_missing() -> str | None:
    if not os.environ.get("DISPLAY"):
        return "no X display (try: xvfb-run -a python -m pytest tests/test_recording_gui.py)"
    if shutil.which("xdotool") is None:
        return "xdotool not installed"
    return None


def _type(window: str, key: str) -> None:
    """Type ``key`` into the window (focus and pointer on it: no window manager here)."""
    for cmd in (["windowfocus", "--sync", window], ["mousemove", "--window", window, "200", "200"],
                ["key", key]):
        subprocess.run(["xdotool", *cmd], check=True, timeout=10)


@pytest.mark.skipif(_display_missing() is not None, reason=str(_display_missing()))
def test_the_real_window_frames_follows_on_f_reframes_on_r_and_replaces_items():
    """PyBullet's GUI on the display: framing sets the computed camera; two redraws with
    fewer items the second time keep the same item ids (replaced, none added); ``f``
    typed into the window starts following (the camera looks at the robot from at most
    3 m), ``r`` goes back to the framed world. Waits are bounded, not measured."""
    client = p.connect(p.GUI)
    try:
        gui = SimGui(client)
        robot = (2.0, 1.5)

        def until(pred) -> bool:
            """Tick (reading the keys) until ``pred()``; the GUI thread applies camera
            changes and delivers keys with its next frames."""
            deadline = time.monotonic() + 20.0
            while time.monotonic() < deadline:
                gui.tick(0.0, robot)
                if pred():
                    return True
                time.sleep(0.05)
            return False

        def at(cam: CameraPose) -> bool:   # PyBullet keeps float32
            now = current_camera(client)
            return (np.allclose(now.target_m, cam.target_m, atol=1e-5)
                    and abs(now.distance_m - cam.distance_m) < 1e-5
                    and (now.yaw_deg, now.pitch_deg) == (cam.yaw_deg, cam.pitch_deg))

        home = gui.frame((0.0, 0.0), (8.0, 6.0))
        assert until(lambda: at(home))
        gui.draw(0.0, plan_xy=np.array([[0, 0], [1, 1], [2, 1]]),
                 tracks=[(1, 3.0, 3.0, 0.5, 0.0, 0.25)], collision_xy=(2.0, 2.0))
        lines, texts, count = list(gui.items._lines), list(gui.items._texts), gui.items.count
        assert all(uid >= 0 for uid in lines + texts)
        gui.draw(1.0, plan_xy=np.array([[0, 0], [1, 1]]))
        assert gui.items.count == count
        assert gui.items._lines == lines and gui.items._texts == texts
        window = subprocess.run(["xdotool", "search", "--name", "Bullet"], capture_output=True,
                                text=True, timeout=10).stdout.split()[0]
        assert not gui.follow
        _type(window, "f")
        assert until(lambda: gui.follow)
        followed = CameraPose(min(home.distance_m, FOLLOW_DISTANCE_M), home.yaw_deg,
                              home.pitch_deg, (*robot, 0.0))
        assert until(lambda: at(followed))
        _type(window, "r")
        assert until(lambda: not gui.follow)
        assert until(lambda: at(home))
    finally:
        p.disconnect(physicsClientId=client)
