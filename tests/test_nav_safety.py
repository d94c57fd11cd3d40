"""Collision monitor (stop / slowdown / approach zones) and the blind-range point memory."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from apfnav.nav.safety import (
    CollisionMonitor,
    RecentPoints,
    SafetyParams,
    rollout_time_to_collision,
    to_robot_frame,
)

DT = 1.0 / 30.0  # control period
A = 1.0  # deceleration limit (m/s^2)
R = 0.177


def box_face(x_face_m: float, half_width_m: float = 0.3, n: int = 25) -> np.ndarray:
    """Robot-frame points of a box face across the path at x = x_face_m."""
    return np.stack([np.full(n, x_face_m), np.linspace(-half_width_m, half_width_m, n)], 1)


def advance(v_m_s: float, v_cmd_m_s: float, accel_m_s2: float, dt_s: float
            ) -> tuple[float, float]:
    """Exact travel and end speed over one tick: speed ramps to the command at the limit."""
    dv = v_cmd_m_s - v_m_s
    t_ramp = abs(dv) / accel_m_s2
    if t_ramp >= dt_s:
        v1 = v_m_s + math.copysign(accel_m_s2 * dt_s, dv)
        return 0.5 * (v_m_s + v1) * dt_s, v1
    return 0.5 * (v_m_s + v_cmd_m_s) * t_ramp + v_cmd_m_s * (dt_s - t_ramp), v_cmd_m_s


def drive_to_box(monitor: CollisionMonitor, v0_m_s: float, gap0_m: float,
                 ticks: int = 600) -> tuple[float, list[str]]:
    """1-D kinematic robot at v0 toward a box face at surface gap ``gap0_m``.

    Each tick the monitor filters the nominal command v0 against the box seen at
    the start of the tick; the result acts from the next tick (one control
    period of reaction); the speed follows it within the deceleration limit.
    Returns the final surface gap and the actions.
    """
    x, v, pending = 0.0, v0_m_s, v0_m_s
    actions = []
    for _ in range(ticks):
        res = monitor.filter(v0_m_s, 0.0, box_face(R + gap0_m - x))
        actions.append(res.action)
        assert 0.0 <= res.v_m_s <= v0_m_s
        dx, v = advance(v, pending, A, DT)
        pending = res.v_m_s
        x += dx
    return gap0_m - x, actions


def params(**kw) -> SafetyParams:
    base = dict(footprint_radius_m=R, stop_margin_m=0.03, slowdown_margin_m=0.15,
                max_decel_m_s2=A, reaction_s=DT, min_points=3)
    base.update(kw)
    return SafetyParams(**base)


@pytest.mark.parametrize("v0", [0.3, 0.5, 0.7])
def test_box_appearing_inside_stop_zone_stops_at_known_distance(v0: float) -> None:
    # The box appears where braking must begin at once: the robot covers one
    # control period at v0, then brakes at A: v0 * DT + v0^2 / (2 A). The tick
    # integration is exact (piecewise constant acceleration), hence 1e-9.
    p = params(time_before_collision_s=0.0, slowdown_enabled=False)
    braking = v0 * DT + v0 * v0 / (2 * A)
    gap0 = braking + 0.02  # inside the stop zone (stop margin 0.03), beyond the braking length
    gap, actions = drive_to_box(CollisionMonitor(p), v0, gap0)
    assert actions[0] == "stop"
    assert gap == pytest.approx(gap0 - braking, abs=1e-9)
    assert gap > 0


@pytest.mark.parametrize("v0", [0.3, 0.5])
def test_box_far_ahead_stops_within_one_tick_of_the_stop_margin(v0: float) -> None:
    # Driving at v0 toward a box 2 m away: the stop fires on the first tick whose
    # gap is <= margin + braking length; the gap there is at most one tick's travel
    # (v0 DT) below that, and the robot then covers exactly the braking length.
    p = params(time_before_collision_s=0.0, slowdown_enabled=False)
    gap, _ = drive_to_box(CollisionMonitor(p), v0, 2.0)
    assert p.stop_margin_m - v0 * DT - 1e-9 <= gap <= p.stop_margin_m + 1e-9


def test_full_monitor_stops_short_of_the_box_and_counts_triggers() -> None:
    # approach slows the robot first; the stop zone is sized by the *commanded*
    # speed (0.5 m/s), so the robot, already crawling, stands still at most one
    # crawling tick inside margin + b(0.5)
    p = params()
    mon = CollisionMonitor(p)
    gap, actions = drive_to_box(mon, 0.5, 2.0)
    assert p.stop_margin_m < gap <= p.stop_margin_m + p.braking_m(0.5)
    assert actions[-1] == "stop"
    assert {"approach", "stop"} <= set(actions)
    # rising edges: each action counted once per entry, not per tick
    prev = ["none"] + actions[:-1]
    edges = sum(1 for a, b in zip(prev, actions, strict=True) if b != a and b != "none")
    assert sum(mon.stats.triggers.values()) == edges
    assert mon.stats.ticks["stop"] == actions.count("stop")


def test_never_increases_or_reverses() -> None:
    rng = np.random.default_rng(3)
    mon = CollisionMonitor(params())
    for _ in range(400):
        v = rng.uniform(-0.6, 0.6)
        w = rng.uniform(-2.0, 2.0)
        pts = rng.uniform(-1.0, 1.0, size=(rng.integers(0, 30), 2))
        res = mon.filter(v, w, pts)
        assert abs(res.v_m_s) <= abs(v) + 1e-12 and res.v_m_s * v >= 0.0
        assert abs(res.omega_rad_s) <= abs(w) + 1e-12 and res.omega_rad_s * w >= 0.0


def test_point_behind_does_not_stop_forward_motion_but_stops_backing_up() -> None:
    mon = CollisionMonitor(params())
    behind = box_face(-(R + 0.01))
    fwd = mon.filter(0.4, 0.0, behind)
    assert fwd.action == "none" and fwd.v_m_s == 0.4
    back = mon.filter(-0.4, 0.0, behind)
    assert back.action == "stop" and back.v_m_s == 0.0


def test_stop_keeps_omega_so_the_robot_can_turn_away() -> None:
    res = CollisionMonitor(params()).filter(0.4, 1.0, box_face(R + 0.02))
    assert res.action == "stop" and res.v_m_s == 0.0 and res.omega_rad_s == 1.0
    rec = json.loads(json.dumps(res.to_dict()))
    assert rec["action"] == "stop" and rec["clearance_m"] == pytest.approx(0.02)


def test_min_points() -> None:
    mon = CollisionMonitor(params(min_points=3))
    two = np.array([[R + 0.02, 0.0], [R + 0.02, 0.01]])
    assert mon.filter(0.4, 0.0, two).action == "none"
    assert mon.filter(0.4, 0.0, np.vstack([two, [[R + 0.02, -0.01]]])).action == "stop"


def test_most_aggressive_zone_wins() -> None:
    p = params(time_before_collision_s=2.0, slowdown_ratio=0.5)
    mon = CollisionMonitor(p)
    v = 0.3
    # slowdown zone only (gap 0.1 + braking), approach: t_c = ceil-step of gap / v
    gap = p.braking_m(v) + 0.1
    res = mon.filter(v, 0.0, box_face(R + gap))
    t_c = rollout_time_to_collision(v, 0.0, box_face(R + gap), R, 2.0, 0.1, 3)
    k = t_c / 2.0
    assert k < 0.5  # approach more aggressive than slowdown here
    assert res.action == "approach" and res.v_m_s == pytest.approx(v * k)
    # far box: approach factor above the slowdown ratio -> slowdown wins
    p2 = params(time_before_collision_s=2.0, slowdown_margin_m=0.9, slowdown_ratio=0.2)
    res2 = CollisionMonitor(p2).filter(v, 0.0, box_face(R + 0.5))
    assert res2.action == "slowdown" and res2.v_m_s == pytest.approx(v * 0.2)
    # inside the stop zone: stop beats both
    res3 = CollisionMonitor(p2).filter(v, 0.0, box_face(R + 0.01))
    assert res3.action == "stop" and res3.v_m_s == 0.0


def test_approach_keeps_time_to_collision_at_the_bound() -> None:
    # straight at 0.5 m/s, face 0.72 m beyond the footprint: contact at 1.44 s,
    # first roll-out step inside is 1.5 s; scaled by 1.5 / 2 -> t_c / k = 2.0 s
    p = params(time_before_collision_s=2.0, slowdown_margin_m=0.03)
    res = CollisionMonitor(p).filter(0.5, 0.0, box_face(R + 0.72))
    assert res.action == "approach"
    assert res.time_to_collision_s == pytest.approx(1.5)
    assert res.scale == pytest.approx(0.75) and res.v_m_s == pytest.approx(0.375)
    assert res.time_to_collision_s / res.scale == pytest.approx(2.0)


def test_rollout_follows_the_arc() -> None:
    # turning left on a circle of radius 1 m: a point on that circle a quarter
    # turn ahead is reached at t = (pi / 2) / omega
    v, w = 0.5, 0.5
    pt = np.array([[1.0, 1.0]])
    t = rollout_time_to_collision(v, w, pt, 0.05, 5.0, 0.01)
    assert t == pytest.approx(math.pi / 2 / w, abs=0.1 / v + 0.01)
    # the same point is never hit turning right
    assert rollout_time_to_collision(v, -w, pt, 0.05, 5.0, 0.01) == math.inf


def test_params_refuse_bad_values() -> None:
    with pytest.raises(ValueError):
        SafetyParams(stop_margin_m=-0.1)
    with pytest.raises(ValueError):
        SafetyParams(stop_margin_m=0.2, slowdown_margin_m=0.1)
    with pytest.raises(ValueError):
        SafetyParams(slowdown_ratio=1.5)


def test_recent_points_memory_and_see_through() -> None:
    mem = RecentPoints(memory_s=1.0, blind_memory_s=4.0, range_min_m=0.8, range_max_m=4.0)
    sensor, yaw = (0.0, 0.0), 0.0
    box = np.array([[1.0, 0.0], [1.0, 0.05]])
    mem.add(0.0, box, sensor, yaw)
    # the robot comes closer: the box is inside the blind range, the frame is empty
    mem.add(0.5, np.zeros((0, 2)), (0.5, 0.0), yaw)
    assert len(mem.points(0.5)) == 2
    assert len(mem.points(3.9)) == 2  # in the blind range: blind_memory_s
    assert len(mem.points(4.1)) == 0
    # turned away: the box is out of view but still within the blind range of the
    # sensor, which cannot tell it is gone: blind_memory_s still applies
    mem.add(0.6, np.zeros((0, 2)), (0.5, 0.0), math.pi)
    assert len(mem.points(3.9)) == 2 and len(mem.points(4.1)) == 0
    # driven away (1.5 m from the box, out of view): memory_s applies again
    mem.add(0.7, np.zeros((0, 2)), (2.5, 0.0), 0.0)
    assert len(mem.points(0.9)) == 2 and len(mem.points(1.1)) == 0
    # a walker seen at 2 m, then the same bearing returns a wall at 3.5 m: seen through
    mem2 = RecentPoints(memory_s=5.0, keep_within_m=None)
    mem2.add(0.0, np.array([[2.0, 0.0]]), sensor, yaw)
    mem2.add(0.1, np.array([[3.5, 0.0]]), sensor, yaw)
    assert mem2.points(0.1).tolist() == [[3.5, 0.0]]
    # ... but a return only 8 cm behind the remembered point (noise) keeps it
    mem2.add(0.2, np.array([[3.58, 0.0]]), sensor, yaw)
    assert len(mem2.points(0.2)) == 2
    # outside the field of view: kept
    mem3 = RecentPoints(memory_s=5.0)
    mem3.add(0.0, np.array([[2.0, 0.0]]), sensor, yaw)
    mem3.add(0.1, np.zeros((0, 2)), sensor, math.pi / 2)
    assert len(mem3.points(0.1)) == 1


def test_to_robot_frame() -> None:
    p = to_robot_frame(np.array([[1.0, 2.0]]), (1.0, 1.0), math.pi / 2)
    assert np.allclose(p, [[1.0, 0.0]])


# --------------------------------------------------------------------------- config

def test_config_safety_section_defaults_and_bad_zones(tmp_path) -> None:
    from testkit import assert_config_error

    from apfnav.config import ExperimentConfig

    cfg = ExperimentConfig.model_validate(
        {"session": {"control_rate_hz": 20}, "nav": {"max_accel_m_s2": 0.8}})
    p = cfg.safety_params()
    assert p.footprint_radius_m == cfg.robot.radius_m
    assert p.max_decel_m_s2 == 0.8 and p.reaction_s == pytest.approx(0.05)
    assert p.slowdown_ratio == 0.5 and p.time_before_collision_s == 2.0
    mem = cfg.make_recent_points()
    assert mem.range_min_m == cfg.robot.kinect.range_min_m and mem.memory_s == 3.0
    for text, line, key in [
        ("safety:\n  stop_margin_m: -0.1\n", 2, "safety.stop_margin_m"),
        ("safety:\n  slowdown_margin_m: 0.01\n", 1, "safety"),
        ("safety:\n  memory:\n    memory_s: -1\n", 3, "safety.memory.memory_s"),
        ("safety:\n  slowdown_ratio: 1.5\n", 2, "safety.slowdown_ratio"),
    ]:
        assert_config_error(tmp_path, text, line, key)


def test_measured_speed_lengthens_the_stop_zone() -> None:
    # command 0.1 m/s but still moving at 0.6 m/s: the zone must cover b(0.6)
    p = params(time_before_collision_s=0.0, slowdown_enabled=False)
    gap = p.braking_m(0.1) + 0.1  # beyond the command's zone, inside the measured one
    assert gap < p.stop_margin_m + p.braking_m(0.6)
    mon = CollisionMonitor(p)
    assert mon.filter(0.1, 0.0, box_face(R + gap)).action == "none"
    assert mon.filter(0.1, 0.0, box_face(R + gap), v_now_m_s=0.6).action == "stop"
    # a measured speed the other way (reversing out) does not stretch the zone ahead
    assert mon.filter(0.1, 0.0, box_face(R + gap), v_now_m_s=-0.6).action == "none"


def test_recent_points_forget_the_far_field() -> None:
    mem = RecentPoints(memory_s=5.0, keep_within_m=2.0)
    mem.add(0.0, np.array([[1.5, 0.0], [3.0, 0.0]]), (0.0, 0.0), 0.0)
    assert mem.points(0.0).tolist() == [[1.5, 0.0]]


def drive_with_kinect(memory: RecentPoints | None, full_view: bool, ticks: int = 240
                      ) -> tuple[float, list[str]]:
    """1-D robot at 0.5 m/s toward a box face at world x = 2.525 m (a face one point
    per 0.05 m memory cell), seen by a Kinect at the robot's centre that returns
    nothing closer than 0.8 m (unless ``full_view``). Returns the final surface gap."""
    face_x = 2.525
    face = np.stack([np.full(12, face_x), 0.025 + 0.05 * np.arange(-6, 6)], 1)
    mon = CollisionMonitor(params())
    x, v, pending, v0 = 0.0, 0.5, 0.5, 0.5
    actions = []
    for k in range(ticks):
        rng = np.hypot(face[:, 0] - x, face[:, 1])
        seen = face if full_view else face[(rng >= 0.8) & (rng <= 4.0)]
        pts = seen
        if memory is not None:
            memory.add(k * DT, seen, (x, 0.0), 0.0)
            pts = memory.points(k * DT)
        res = mon.filter(v0, 0.0, to_robot_frame(pts, (x, 0.0), 0.0))
        actions.append(res.action)
        dx, v = advance(v, pending, A, DT)
        pending = res.v_m_s
        x += dx
    return face_x - R - x, actions


def test_blind_range_memory_stops_the_robot_where_full_view_would() -> None:
    # The Kinect loses the box when the face is 0.8 m from the sensor (tick ~108);
    # the memory replays the same world points, so the monitor acts exactly as with
    # a sensor without blind range, and holds the stop (tick 178 on) for the whole
    # run, 6.4 s after the box was lost (< blind_memory_s, 10 s). Without memory
    # the robot drives into the box; with blind points living only memory_s (3 s)
    # it stops, forgets the box while standing in front of it, and hits it.
    gap_full, act_full = drive_with_kinect(None, full_view=True, ticks=300)
    gap_mem, act_mem = drive_with_kinect(RecentPoints(), full_view=False, ticks=300)
    gap_none, _ = drive_with_kinect(None, full_view=False, ticks=300)
    gap_short, act_short = drive_with_kinect(RecentPoints(memory_s=3.0, blind_memory_s=3.0),
                                             full_view=False, ticks=300)
    assert act_full[-1] == "stop" and gap_full > 0
    assert act_mem == act_full and gap_mem == pytest.approx(gap_full, abs=1e-12)
    assert gap_none < 0
    assert "stop" in act_short and gap_short < 0
