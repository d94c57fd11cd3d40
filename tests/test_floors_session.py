"""Floor-plan navigation in real short sessions (issue 14).

Each test runs the whole loop -- PyBullet world, simulated base, Kinect (reduced to
160x120), costmap, tracker, midpoint planner, pure-pursuit controller, recovery --
on a small world built for the question asked, with a short timeout. Ground truth
decides:

* a robot started inside the inflation margin of a wall plans out and reaches
  its goal;
* a phantom wall (learned costmap cells with no body behind them) across a
  corridor behind the robot: the plan fails, the recovery round robin runs, its
  spin looks at the phantom, the rays through it clear it, and the robot drives
  through; a *real* wall across the corridor ends the session with ``stuck``
  after the bounded attempts, with the goal named and the outputs written;
* corridor following in a 1.1 m corridor: the true heading stays within a band;
* a static room seen from a pose 0.2 m off creates no confirmed track.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from apfnav.robot.odometry import Odometry, wrap_angle

from apfnav import build
from apfnav.config import ExperimentConfig
from apfnav.session import Session

REDUCED = {"width": 160, "height": 120}
CORRIDOR_Y = (1.0, 2.2)
"""Corridor wall centre lines (0.1 m thick): faces at 1.05 and 2.15, 1.1 m clear."""


def config(world: dict, start: tuple[float, float, float], goal: tuple[float, float],
           timeout_s: float, **extra) -> ExperimentConfig:
    d = {"name": "floors_test", "world": world,
         "robot": {"kinect": dict(REDUCED)},
         "session": {"start": {"xy_m": list(start[:2]), "yaw_rad": start[2]},
                     "goal_xy_m": list(goal), "timeout_s": timeout_s, "seed": 3},
         "output": {"plot": False, "progress": False}}
    for key, value in extra.items():
        d.setdefault(key, {}).update(value)
    return ExperimentConfig.model_validate(d)


def corridor_world(length_m: float, cross_wall_x: float | None = None) -> dict:
    lo, hi = CORRIDOR_Y
    walls = [{"start_m": [0.0, lo], "end_m": [length_m, lo]},
             {"start_m": [0.0, hi], "end_m": [length_m, hi]}]
    if cross_wall_x is not None:
        walls.append({"start_m": [cross_wall_x, lo], "end_m": [cross_wall_x, hi]})
    return {"size_m": [length_m, 3.2], "walls": walls}


def run(cfg: ExperimentConfig, out=None):
    return Session(cfg, out, progress=False).run().summary


def log_rows(out) -> list[dict]:
    return [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]


@pytest.mark.slow
def test_start_inside_the_inflation_of_a_wall_plans_out_and_reaches_the_goal(tmp_path):
    # a wall 0.1 m thick along y = 2.0 (faces at 1.95 and 2.05); the robot (radius
    # 0.18 m) starts 0.2 m from its face, facing it: 0.02 m from the wall, well inside
    # the 0.23 m inflation (robot radius + one cell)
    world = {"size_m": [4.0, 3.0], "walls": [{"start_m": [1.0, 2.0], "end_m": [3.0, 2.0]}]}
    cfg = config(world, (2.0, 1.75, math.pi / 2), (3.4, 0.7), timeout_s=40)
    assert 1.95 - 1.75 < cfg.inflation_m
    s = run(cfg, tmp_path)
    assert s["end_reason"] == "goal_reached", s["end_reason"]
    assert s["reached_goal"] and s["collisions"] == 0
    assert s["goal_error_m"] <= 0.3
    assert s["plan_failures"] == 0      # planned from the nearest free cell at once


def _phantom_parts(monkeypatch, x_m: float):
    """Build the session parts, then write a phantom wall (learned cells, nothing in the
    world) across the corridor at ``x_m``, two cells thick, through the public update."""
    real = build.build_session_parts

    def with_phantom(cfg, rng, **kw):
        parts = real(cfg, rng, **kw)
        lo, hi = CORRIDOR_Y
        ys = np.arange(lo + 0.05, hi - 0.04, 0.025)
        pts = np.array([(x, y) for x in (x_m + 0.025, x_m + 0.075) for y in ys])
        for _ in range(5):  # 5 hits: the log-odds clamp (3.5)
            parts.costmap.update(pts, (x_m, lo + 0.05))
        assert parts.costmap.learned().sum() >= 40
        return parts

    monkeypatch.setattr(build, "build_session_parts", with_phantom)


@pytest.mark.slow
def test_a_phantom_wall_across_the_corridor_is_cleared_by_looking_and_passed(
        monkeypatch, tmp_path):
    # the robot faces west, the phantom is 2.5 m behind it (beyond the 1.5 m clear
    # radius): only looking at it -- the recovery's spin -- can clear it
    _phantom_parts(monkeypatch, 3.5)
    cfg = config(corridor_world(8.0), (1.0, 1.6, math.pi), (7.0, 1.6), timeout_s=90)
    s = run(cfg, tmp_path)
    assert s["end_reason"] == "goal_reached", (s["end_reason"], s["recoveries"])
    assert s["reached_goal"] and s["collisions"] == 0
    assert s["plan_failures"] >= 1
    assert s["recoveries"]["by_kind"]["spin"] >= 1
    assert not s["recoveries"]["stuck"]
    xs = [r["pose_true"][0] for r in log_rows(tmp_path)]
    assert max(xs) > 6.5                 # it went through where the phantom was


@pytest.mark.slow
def test_a_real_wall_across_the_corridor_ends_stuck_after_the_bounded_attempts(tmp_path):
    cfg = config(corridor_world(8.0, cross_wall_x=3.5), (1.0, 1.6, math.pi), (7.0, 1.6),
                 timeout_s=120, nav={"recovery": {"max_attempts": 4}})
    s = run(cfg, tmp_path)
    assert s["end_reason"] == "stuck"
    assert s["goals_reached"] == 0 and s["collisions"] == 0
    rec = s["recoveries"]
    assert rec["stuck"] and rec["attempts"] == 4
    assert rec["by_kind"] == {"clear_costmap": 1, "move_to_safe": 1, "spin": 1, "wait": 1}
    assert s["stuck_goal_xy_m"] == pytest.approx([7.0, 1.6])
    assert s["time_s"] < 120             # ended by the recovery, not the timeout
    for f in ("summary.json", "log.jsonl"):
        assert (tmp_path / f).stat().st_size > 0
    assert json.loads((tmp_path / "summary.json").read_text())["end_reason"] == "stuck"
    assert log_rows(tmp_path)[-1]["cmd_source"] in ("stuck", "recovery_stuck")


HEADING_BAND_RAD = 0.10
"""Corridor following: the true heading stays within +-0.10 rad (5.7 deg) of the
corridor axis once the robot is in it (1 m after the start to 1 m before the goal)."""


@pytest.mark.slow
def test_corridor_following_in_a_1p1_m_corridor_stays_in_the_heading_band(tmp_path):
    # the band is the controller's: a look before crossing turns the robot on the spot
    # on purpose (towards unseen space beside the corridor), and back; that is not weaving
    cfg = config(corridor_world(9.0), (0.7, 1.6, 0.0), (8.3, 1.6), timeout_s=40,
                 anticipation={"look": {"enabled": False}})
    s = run(cfg, tmp_path)
    assert s["reached_goal"] and s["collisions"] == 0
    rows = [r for r in log_rows(tmp_path) if 1.7 <= r["pose_true"][0] <= 7.3]
    assert len(rows) > 100
    yaw = np.array([r["pose_true"][2] for r in rows])
    assert float(np.max(np.abs(wrap_angle(yaw)))) <= HEADING_BAND_RAD
    lateral = np.array([r["pose_true"][1] for r in rows])
    assert float(np.ptp(lateral)) <= 0.15  # no wall-to-wall weaving


def test_a_static_room_seen_from_a_pose_0p2_m_off_creates_no_confirmed_track(
        monkeypatch, tmp_path):
    """Odometry starts 0.2 m off the true pose (and stays off): every wall, box and
    pillar is seen 0.2 m from where the prior map has it. No track is confirmed
    (``ghost_tracks`` counts confirmed tracks with no mover within 0.5 m; there is
    no mover), and the Markov chain learns nothing."""
    real = build.build_session_parts

    def drifted(cfg, rng, **kw):
        parts = real(cfg, rng, **kw)
        st = cfg.session.start
        parts.odometry = Odometry(cfg.robot.wheel.params(), alphas=cfg.robot.odometry.alphas,
                                  x0=(st.xy_m[0] + 0.14, st.xy_m[1] + 0.14, st.yaw_rad))
        return parts

    monkeypatch.setattr(build, "build_session_parts", drifted)
    world = {"size_m": [6.0, 5.0],
             "boxes": [{"center_m": [4.6, 3.9], "size_m": [0.6, 0.4, 0.8]},
                       {"center_m": [5.3, 2.2], "size_m": [0.4, 0.4, 1.2]}],
             "cylinders": [{"center_m": [3.2, 1.0], "radius_m": 0.15, "height_m": 1.0}]}
    cfg = config(world, (1.0, 1.5, 0.3), (4.2, 2.6), timeout_s=15)
    s = run(cfg, tmp_path)
    assert s["odometry_error_m"] >= 0.15     # the pose really was off all along
    assert s["ghost_tracks"] == 0
    assert s["tracking"]["markov_transitions_learned"] == 0
