"""Recovery behaviours (nav/recovery.py): known sequences, exact spin, safe-pose search."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.nav.recovery import (
    BEHAVIOURS,
    ProgressChecker,
    RecoveryManager,
    RecoveryParams,
    nearest_safe_pose,
)
from testkit import DT_S as DT
from testkit import unicycle_step


def drive(mgr: RecoveryManager, pose: np.ndarray, t: float, plan_ok: bool,
          max_ticks: int = 10_000):
    """Tick until the manager hands control back (retry) or is stuck; returns the
    behaviours seen, the final pose and time."""
    seen: list[str] = []
    for _ in range(max_ticks):
        cmd = mgr.update(t, pose, plan_ok=plan_ok, progress_ok=True)
        if cmd is None:
            return seen, pose, t
        if not seen or seen[-1] != cmd.behaviour:
            seen.append(cmd.behaviour)
        if cmd.behaviour in ("retry", "stuck"):
            return seen, pose, t + DT
        if cmd.twist is not None:
            pose = unicycle_step(pose, *cmd.twist)
        t += DT
    raise AssertionError("recovery did not finish")


def test_plan_failures_run_the_behaviours_in_round_robin_then_stuck_with_the_goal():
    P = RecoveryParams(max_attempts=6, wait_s=0.5, spin_rate_rad_s=2.0)
    mgr = RecoveryManager(P)
    mgr.set_goal((5.0, 1.0))
    pose, t = np.array([1.0, 1.0, 0.0]), 0.0
    order = []
    for k in range(P.max_attempts):
        seen, pose, t = drive(mgr, pose, t, plan_ok=False)
        assert seen[-1] == "retry"
        order.append(seen[0])
        assert mgr.attempts == k + 1
        assert not mgr.stuck
    assert order == [BEHAVIOURS[k % 4] for k in range(6)]
    assert order[:4] == ["clear_costmap", "move_to_safe", "spin", "wait"]
    cmd = mgr.update(t, pose, plan_ok=False, progress_ok=True)
    assert cmd.behaviour == "stuck" and cmd.action == "stuck"
    assert mgr.stuck and mgr.stuck_goal_xy_m == (5.0, 1.0)
    assert mgr.counts_by_kind == {"clear_costmap": 2, "move_to_safe": 2, "spin": 1, "wait": 1}
    # latched: every later tick stands still
    later = mgr.update(t + 1.0, pose, plan_ok=True, progress_ok=True)
    assert later.behaviour == "stuck" and later.twist == (0.0, 0.0)
    starts = [e for e in mgr.events if e.event == "start"]
    assert [e.attempt for e in starts] == [1, 2, 3, 4, 5, 6]
    assert all(e.reason == "plan_failed" for e in starts)
    assert mgr.events[-1].event == "stuck"
    assert mgr.summary()["stuck_goal_xy_m"] == [5.0, 1.0]
    assert set(mgr.events[0].as_dict()) >= {"t_s", "event", "attempt", "behaviour", "reason"}


def test_clear_costmap_is_a_one_shot_with_the_radius_then_retry():
    mgr = RecoveryManager(RecoveryParams(clear_radius_m=1.2))
    c1 = mgr.update(0.0, (0, 0, 0), plan_ok=False, progress_ok=True)
    assert (c1.behaviour, c1.action, c1.radius_m, c1.twist) == ("clear_costmap",
                                                                "clear_costmap", 1.2, None)
    c2 = mgr.update(DT, (0, 0, 0), plan_ok=False, progress_ok=True)
    assert (c2.behaviour, c2.action) == ("retry", "replan")


def test_a_successful_plan_with_progress_resets_the_attempts():
    P = RecoveryParams(max_attempts=2, reset_after_s=5.0, progress_grace_s=0.0)
    mgr = RecoveryManager(P)
    pose, t = np.array([0.0, 0.0, 0.0]), 0.0
    _, pose, t = drive(mgr, pose, t, plan_ok=False)
    assert mgr.attempts == 1
    # a good plan: no command; after reset_after_s of plan and progress: attempts 0
    for _ in range(int(5.0 / DT) + 2):
        assert mgr.update(t, pose, plan_ok=True, progress_ok=True) is None
        t += DT
    assert mgr.attempts == 0
    # so the full budget is available again: two more attempts before stuck
    for _ in range(2):
        seen, pose, t = drive(mgr, pose, t, plan_ok=False)
        assert seen[-1] == "retry"
    assert mgr.update(t, pose, plan_ok=False, progress_ok=True).behaviour == "stuck"


def test_no_progress_triggers_recovery_and_is_ignored_during_the_grace_period():
    mgr = RecoveryManager(RecoveryParams(progress_grace_s=3.0))
    c = mgr.update(0.0, (0, 0, 0), plan_ok=True, progress_ok=False)
    assert c.behaviour == "clear_costmap"
    assert mgr.events[-1].reason == "no_progress"
    assert mgr.update(DT, (0, 0, 0), True, False).behaviour == "retry"
    assert mgr.update(2 * DT, (0, 0, 0), True, False) is None  # grace
    assert mgr.update(4.0, (0, 0, 0), True, False).behaviour == "move_to_safe"


@pytest.mark.parametrize("rate", [0.5, 1.0, 1.7])
def test_spin_turns_exactly_two_pi_at_the_given_rate_on_an_ideal_unicycle(rate):
    P = RecoveryParams(behaviours=("spin",), spin_rate_rad_s=rate)
    mgr = RecoveryManager(P)
    pose, t = np.array([2.0, 3.0, 0.3]), 0.0
    yaw, omegas = 0.0, []
    while True:
        cmd = mgr.update(t, pose, plan_ok=False, progress_ok=True)
        if cmd.behaviour == "retry":
            break
        v, w = cmd.twist
        assert v == 0.0
        omegas.append(w)
        pose = unicycle_step(pose, v, w)
        yaw += w * DT
        t += DT
    assert yaw == pytest.approx(2.0 * math.pi, abs=1e-9)
    assert pose[2] - 0.3 == pytest.approx(2.0 * math.pi, abs=1e-9)
    assert pose[:2] == pytest.approx([2.0, 3.0])
    assert all(w == rate for w in omegas[:-1]) and 0 < omegas[-1] <= rate
    assert len(omegas) == math.ceil(2.0 * math.pi / (rate * DT) - 1e-9)


def test_nearest_safe_pose_on_an_analytic_map():
    # 5 cm cells, 4 m x 2 m; a wall below y = 0.5. Clearance = y - 0.5 (exact, analytic).
    res, rows, cols = 0.05, 40, 80
    y = (rows - np.arange(rows) - 0.5) * res
    clearance = np.broadcast_to(np.maximum(y - 0.5, 0.0)[:, None], (rows, cols))
    # robot at (2.01, 0.62): 0.12 m from the wall; nearest cell with clearance >= 0.35 m
    # is straight up, the first cell centre at y >= 0.85: y = 0.875, x = 2.025
    got = nearest_safe_pose(clearance, (2.01, 0.62), 0.35, res, (0.0, 0.0), max_search_m=1.0)
    assert got == pytest.approx([2.025, 0.875])
    assert nearest_safe_pose(clearance, (2.01, 0.62), 0.35, res, max_search_m=0.2) is None


def test_move_to_safe_backs_up_to_the_safe_pose_behind_the_robot():
    res, rows, cols = 0.05, 40, 80
    y = (rows - np.arange(rows) - 0.5) * res
    clearance = np.broadcast_to(np.maximum(y - 0.5, 0.0)[:, None], (rows, cols))
    fn = lambda xy: nearest_safe_pose(clearance, xy, 0.35, res)  # noqa: E731
    mgr = RecoveryManager(RecoveryParams(behaviours=("move_to_safe",)), safe_pose_fn=fn)
    pose = np.array([2.01, 0.62, -math.pi / 2])  # facing the wall: the safe pose is behind
    t, vs = 0.0, []
    while True:
        cmd = mgr.update(t, pose, plan_ok=False, progress_ok=True)
        if cmd.behaviour == "retry":
            break
        assert cmd.target_xy_m == pytest.approx((2.025, 0.875))
        vs.append(cmd.twist[0])
        pose = unicycle_step(pose, *cmd.twist)
        t += DT
    assert max(vs) <= 0.0 and min(vs) < 0.0  # backed up, never drove towards the wall
    assert np.hypot(pose[0] - 2.025, pose[1] - 0.875) <= 0.05


def test_progress_checker_displacement_and_along_path():
    pc = ProgressChecker(required_movement_m=0.5, time_allowance_s=10.0)
    assert pc.check(0.0, (0, 0))
    assert pc.check(10.0, (0.4, 0))
    assert not pc.check(10.1, (0.4, 0))
    assert pc.check(10.2, (0.0, 0.6))  # moved 0.6 m from the baseline: progress
    assert pc.check(20.2, (0.0, 0.6)) and not pc.check(20.3, (0.0, 0.6))
    # along the path: weaving that does not shorten the remaining path is no progress
    pc = ProgressChecker(0.5, 5.0)
    pc.check(0.0, (0, 0), remaining_m=10.0)
    for k in range(1, 60):
        ok = pc.check(0.1 * k, (0.6 * (k % 2), 0), remaining_m=10.0 - 0.3 * (k % 2))
    assert not ok
    with pytest.raises(ValueError):
        ProgressChecker(0.0, 1.0)


def test_bad_params_name_the_known_behaviours():
    with pytest.raises(ValueError, match="clear_costmap"):
        RecoveryParams(behaviours=("dance",))


def _blind_wall_map(res: float = 0.05):
    """4 m x 2 m; everything observed free except a band x >= 2.4 m (a wall the
    sensor never saw: it stood inside the 0.8 m blind range)."""
    rows, cols = int(2.0 / res), int(4.0 / res)
    observed = np.ones((rows, cols), bool)
    observed[:, round(2.4 / res):] = False
    return observed, np.zeros((rows, cols), bool)


def test_look_back_distance_brings_the_unobserved_cells_beyond_the_minimum_range():
    from apfnav.nav.recovery import look_back_distance
    observed, occupied = _blind_wall_map()
    # robot at x = 2.0 facing +x: the first unobserved cell ahead starts at 2.4 (d = 0.4
    # on the half-cell sampling); back up 0.8 + 0.1 - 0.4 = 0.5 m
    d = look_back_distance(observed, occupied, (2.0, 1.0, 0.0), 0.05, range_min_m=0.8,
                           margin_m=0.1, min_distance_m=0.3, max_distance_m=1.0)
    assert d == pytest.approx(0.5, abs=0.026)
    # nothing unobserved ahead (facing -x): the plain back-up
    assert look_back_distance(observed, occupied, (2.0, 1.0, math.pi), 0.05, range_min_m=0.8,
                              min_distance_m=0.3) == pytest.approx(0.3)
    # a wall 0.45 m behind the robot centre caps it: 0.45 - 0.18 - 0.1 = 0.17 < 0.3 ->
    # the minimum (blind) back-up
    occupied[:, round(1.55 / 0.05)] = True
    d = look_back_distance(observed, occupied, (2.0, 1.0, 0.0), 0.05, range_min_m=0.8,
                           margin_m=0.1, robot_radius_m=0.18, min_distance_m=0.1)
    assert d == pytest.approx(0.45 - 0.18 - 0.1, abs=0.03)


def test_mark_unobserved_ahead_marks_only_the_blind_sector():
    from apfnav.nav.costmap import Costmap
    observed, _ = _blind_wall_map()
    cm = Costmap(observed.shape, 0.05)
    cm.observed[:] = observed
    cm.mark_unobserved_ahead((2.0, 1.0, 0.0), math.radians(57), 0.8, start_m=0.2)
    learned = cm.learned()
    rr, cc = np.nonzero(learned)
    x = (cc + 0.5) * 0.05
    y = (cm.shape[0] - rr - 0.5) * 0.05
    assert learned.sum() > 0
    assert (x >= 2.4).all() and (np.hypot(x - 2.0, y - 1.0) <= 0.8 + 0.05).all()
    assert (np.abs(np.arctan2(y - 1.0, x - 2.0)) <= math.radians(28.5) + 0.1).all()
    # one look through clears them: the marks are one hit's worth
    assert float(cm.log_odds[learned].max()) == pytest.approx(0.5 + 0.85)
    # facing away from the blind band marks nothing
    cm2 = Costmap(observed.shape, 0.05)
    cm2.observed[:] = observed
    cm2.mark_unobserved_ahead((2.0, 1.0, math.pi), math.radians(57), 0.8)
    assert not cm2.learned().any()
