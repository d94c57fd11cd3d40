"""One drive session: the sense -> map -> track -> predict -> plan -> act loop.

Each control tick (``session.control_rate_hz``, a divisor of 240 Hz):

1. **step**: the drive base advances one control period (simulated base:
   lockstep physics; serial base: one exchange with the virtual base, or the
   wall clock with real hardware) and returns wheel feedback;
   odometry integrates the ticks.
2. **sense**: when a Kinect frame is due, back-project it with the *odometry*
   pose (what the robot believes), keep the points in the obstacle height band.
3. **costmap**: mark and clear by ray tracing; points on confirmed moving
   tracks are not marked (movers are predicted, not mapped).
4. **track**: detect clusters not explained by the costmap's static part,
   update the Kalman multi-target tracker.
5. **predict**: the Markov predictor learns from confirmed tracks and, for the
   robot's planned trajectory, gives the earliest predicted collision.
6. **plan**: the midpoint planner replans on the inflated costmap when the path
   is blocked, when the map changed, at the replan rate, and after avoidance
   asks for a local replan around a predicted collision.
7. **control**: the APF local controller follows the waypoints; avoidance
   scales its speed within the configured bounds.

Ground truth (true pose, mover states, contacts) is read only for the log, the
collision count and the clearance metric, never by the robot's own pipeline.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from apfnav import build
from apfnav.avoid import AvoidanceState, avoidance_step
from apfnav.link_watch import BaseGuard, LinkState, LinkWatch, SessionClock
from apfnav.metrics import ClearanceProbe, PhaseTimer
from apfnav.nav.planner import polyline_length
from apfnav.outcome import goal_reached, has_ground_truth, session_success
from apfnav.outputs import JsonlLog, write_json
from apfnav.plots import SessionTrace, plot_session
from apfnav.robot.camera import depth_to_points, planar_pose_matrix
from apfnav.robot.drive import StatusFlags
from apfnav.trajectory import remaining_path

MIN_REPLAN_S = 0.2
"""Shortest interval between two global plans (s)."""
HYSTERESIS = 0.9
"""A periodic replan must be this much shorter than the rest of the current path."""
FLOOR_DECIMATION = 4
"""Use every 4th floor point to clear free space (rays to the floor are dense)."""
BACKOFF_S = 0.6
BACKOFF_SPEED_M_S = 0.1
"""Bumper reflex: reverse at this speed for this long."""


@dataclass
class SessionOutcome:
    """What a finished session returns; ``summary`` is what ``summary.json`` holds."""

    summary: dict[str, Any]
    reached_goal: bool
    collisions: int | None
    interrupted: bool

    @property
    def success(self) -> bool:
        return session_success(self.reached_goal, self.collisions, self.interrupted,
                               self.summary.get("end_reason", "goal_reached"))


@dataclass
class _PlanState:
    waypoints_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    index: int = 1                      # next waypoint to reach
    found: bool = False
    last_plan_t: float = -math.inf
    costmap_version: int = -1
    plans: int = 0
    failures: int = 0
    plan_ms: list[float] = field(default_factory=list)
    midpoints: int = 0
    threshold_searches: int = 0
    force: bool = False
    provisional: int = 0


class Session:
    """A configured drive session. Build it, then :meth:`run` it once.

    Parameters
    ----------
    cfg: the validated :class:`apfnav.config.ExperimentConfig`.
    out_dir: where ``summary.json``, ``log.jsonl`` and ``session.png`` go
        (``None``: no files, the summary is only returned).
    gui: open the PyBullet GUI instead of DIRECT mode.
    progress: show a progress bar on stderr.
    """

    def __init__(self, cfg: Any, out_dir: Path | None = None, *, gui: bool = False,
                 progress: bool = True) -> None:
        self.cfg = cfg
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.gui = gui
        self.progress = progress

    # ------------------------------------------------------------------ run
    def run(self) -> SessionOutcome:
        cfg = self.cfg
        wall0 = time.perf_counter()
        rng = np.random.default_rng(cfg.session.seed)
        parts = build.build_session_parts(cfg, rng, gui=self.gui)
        log = JsonlLog(self.out_dir / "log.jsonl" if self.out_dir and cfg.output.log else None)
        try:
            outcome = self._loop(parts, log, wall0)
        finally:
            log.close()
            parts.close()
        return outcome

    def _loop(self, parts: build.SessionParts, log: JsonlLog, wall0: float) -> SessionOutcome:
        cfg = self.cfg
        base, world, camera = parts.base, parts.world, parts.camera
        dt = 1.0 / cfg.session.control_rate_hz
        goals = [np.asarray(g, dtype=float) for g in cfg.goals]
        goal_i = 0
        timer = PhaseTimer()
        plan = _PlanState()
        probe = ClearanceProbe(parts.static_grid, cfg.robot.radius_m)
        trace = SessionTrace(static_grid=parts.static_grid,
                             start_xy=tuple(cfg.session.start.xy_m),
                             goals_xy=[tuple(g) for g in goals])
        inflation_m = cfg.inflation_m
        avoid = AvoidanceState()
        backoff_until_t = -math.inf
        frame_t = None
        was_bumped = False
        bumps = 0
        min_clear_static = math.inf
        min_clear_mover = math.inf
        collisions_seen = 0
        interrupted = False
        reason = "timeout"
        v_cmd = omega_cmd = 0.0
        tracks: list = []
        bar = build.progress_bar(cfg.session.timeout_s,
                                 enabled=self.progress and cfg.output.progress)
        t = 0.0
        # --- faults hook (issue 10; the lead ports it into the step stage) ---------
        # Session time starts at the session's start (SessionClock); the guard stops
        # the wheels when the link is judged down and the loop pauses until it is
        # back or the reconnect window is over (end_reason link_lost). A real or
        # external base has no ground truth: truth is not read (apfnav.outcome).
        ser = cfg.driver.serial
        ground_truth = has_ground_truth(cfg.driver.kind, ser.virtual_base)
        truth = world if ground_truth else None
        guard = BaseGuard(base, LinkWatch(ser.link_timeout_s, ser.reconnect_s),
                          SessionClock(dt))
        link_lost = None
        # --- end faults hook -------------------------------------------------------
        try:
            while True:
                # 1. step -------------------------------------------------
                with timer.phase("step"):
                    step = guard.tick(v_cmd, omega_cmd)  # faults hook: was set_twist + tick
                    if step.state is not LinkState.OK:
                        v_cmd = omega_cmd = 0.0
                        if step.state is LinkState.LOST:
                            reason = "link_lost"
                            link_lost = guard.describe_loss(parts.driver_name)
                            break
                        continue
                    fb = step.feedback
                    pose = parts.odometry.update(fb) if fb is not None else parts.odometry.pose
                    t = step.t_s
                    parts.apply_scheduled_changes(t)
                xy = np.array([pose.x_m, pose.y_m])
                true_pose = truth.robot_pose() if truth is not None else None
                movers = truth.mover_states() if truth is not None else []

                # 2-4. sense, costmap, track -----------------------------
                frame = None
                if camera is not None:
                    with timer.phase("sense"):
                        frame = camera.read()
                        if frame is not None:
                            T_wb = planar_pose_matrix(pose.x_m, pose.y_m, pose.theta_rad)
                            pts = depth_to_points(frame.depth_m, frame.intrinsics,
                                                  T_wb @ frame.camera_in_base,
                                                  stride=parts.depth_stride)
                            det = cfg.tracking.detector
                            floor_xy = pts[pts[:, 2] < det.height_min_m, :2]
                            band = ((pts[:, 2] >= det.height_min_m)
                                    & (pts[:, 2] <= det.height_max_m))
                            pts = pts[band]
                    if frame is not None:
                        with timer.phase("track"):
                            detections = parts.detect(pts, xy)
                            tracks = parts.tracker.update(detections, t,
                                                          parts.observable(pose))
                            parts.track_cleanup()
                        with timer.phase("costmap"):
                            static_pts = parts.exclude_movers(pts[:, :2], detections, tracks)
                            parts.costmap.update(static_pts, xy)
                            # floor seen = the space between camera and floor is free
                            parts.costmap.clear_rays(floor_xy[::FLOOR_DECIMATION], xy)
                            if frame_t is not None:
                                parts.costmap.decay(t - frame_t,
                                                    cfg.nav.costmap.decay_half_life_s)
                            frame_t = t

                # 5. predict + avoid ------------------------------------
                with timer.phase("predict"):
                    moving = parts.moving_tracks(tracks)
                    if frame is not None:
                        parts.predictor.learn(moving)
                    prediction = avoidance_step(avoid, parts, plan, t, xy, moving)
                    if prediction is not None:
                        trace.predicted.append(tuple(prediction.point_m))

                # 6. plan -------------------------------------------------
                with timer.phase("plan"):
                    if plan.found and not np.allclose(plan.waypoints_m[-1], goals[goal_i]):
                        plan.found = False  # a path that does not end at the goal is no plan
                    if self._needs_replan(plan, parts, t, xy, inflation_m, avoid):
                        self._replan(plan, parts, xy, goals[goal_i], t, inflation_m, trace)

                # 7. control ----------------------------------------------
                with timer.phase("control"):
                    bumped = fb is not None and bool(fb.flags & StatusFlags.BUMPER)
                    if bumped and not was_bumped and v_cmd > 0.0:
                        # a new contact while driving forwards (the Kobuki's bumpers
                        # are at the front): back off once, then replan
                        # bumper reflex, as on a Kobuki: back off, then replan
                        backoff_until_t = t + BACKOFF_S
                        bumps += 1
                        plan.last_plan_t = -math.inf
                    was_bumped = bumped
                    if t < backoff_until_t:
                        v_cmd, omega_cmd = -BACKOFF_SPEED_M_S, 0.0
                        parts.controller.reset(v_cmd, 0.0)
                    elif plan.found:
                        pose3 = (pose.x_m, pose.y_m, pose.theta_rad)
                        plan.index = parts.controller.advance_index(pose3, plan.waypoints_m,
                                                                    plan.index)
                        v_cmd, omega_cmd = parts.controller.command(
                            pose3, plan.waypoints_m[plan.index - 1:],
                            parts.obstacle_points_near(xy), dt, speed_scale=avoid.speed_scale)
                    else:
                        v_cmd, omega_cmd = 0.0, 0.0

                timer.end_tick()

                # ground truth bookkeeping ---------------------------------
                if true_pose is not None:
                    txy = np.array(true_pose[:2])
                    trace.true_path.append(tuple(txy))
                    min_clear_static = min(min_clear_static, probe.static_clearance_m(txy))
                    min_clear_mover = min(min_clear_mover, probe.mover_clearance_m(txy, movers))
                    for m in movers:
                        trace.mover_truth.setdefault(int(m[0]), []).append((m[1], m[2]))
                    if truth.collisions > collisions_seen:
                        collisions_seen = truth.collisions
                        trace.collisions.append(tuple(txy))
                trace.odom_path.append((pose.x_m, pose.y_m))
                for tr in tracks:
                    if tr.confirmed:
                        trace.tracks.setdefault(tr.id, []).append(tuple(tr.position))

                dist_goal = float(np.hypot(*(goals[goal_i] - xy)))
                log.write({
                    "t": t,
                    "pose_true": list(true_pose) if true_pose is not None else None,
                    "pose_odom": [pose.x_m, pose.y_m, pose.theta_rad],
                    "cmd": [v_cmd, omega_cmd],
                    "speed_scale": avoid.speed_scale,
                    "waypoint": (plan.waypoints_m[min(plan.index, len(plan.waypoints_m) - 1)]
                                 if plan.found else None),
                    "goal_index": goal_i,
                    "tracks": [[tr.id, *tr.position, *tr.velocity] for tr in tracks
                               if tr.confirmed],
                    "predicted_collision": (None if prediction is None else
                                            {"time_s": prediction.time_s,
                                             "point_m": prediction.point_m,
                                             "track_id": prediction.track_id,
                                             "probability": prediction.probability}),
                    "collisions": collisions_seen,
                    "movers_true": [[int(m[0]), m[1], m[2], m[5]] for m in movers],
                })
                bar.update_to(t, rtf=t / max(time.perf_counter() - wall0, 1e-9),
                              dist_m=dist_goal)

                # termination -----------------------------------------------
                if dist_goal <= cfg.nav.goal_tolerance_m:
                    goal_i += 1
                    plan.found = False
                    plan.last_plan_t = -math.inf
                    if goal_i == len(goals):
                        reason = "goal_reached"
                        break
                if t >= cfg.session.timeout_s:
                    reason = "timeout"
                    break
                if getattr(cfg.session, "stop_on_collision", False) and collisions_seen > 0:
                    reason = "collision"
                    break
        except KeyboardInterrupt:
            interrupted = True
            reason = "interrupted"
        finally:
            try:
                base.stop()
            except Exception:  # noqa: BLE001 - the link may already be gone
                pass
            bar.close()

        wall_s = time.perf_counter() - wall0
        # The robot stops when it *believes* it is at the goal (odometry); the
        # evaluation asks the ground truth: within twice the goal tolerance.
        goal_error = (None if not trace.true_path else
                      float(np.hypot(*(np.asarray(trace.true_path[-1]) - goals[-1]))))
        believed = goal_i == len(goals)
        reached = goal_reached(believed, goal_error, ground_truth=ground_truth,
                               tolerance_m=cfg.nav.goal_tolerance_m)
        trace.costmap_grid = parts.costmap.as_grid()
        summary = {
            "reached_goal": reached,
            "goal_believed_reached": believed,
            "goal_error_m": goal_error,
            "goals_reached": goal_i,
            "goals_total": len(goals),
            "collisions": collisions_seen if truth is not None else None,
            "time_s": t,
            "path_length_m": polyline_length(np.asarray(trace.true_path or trace.odom_path)),
            "min_clearance_m": (None if truth is None else
                                min(min_clear_static, min_clear_mover)),
            "min_clearance_static_m": None if truth is None else min_clear_static,
            "min_clearance_movers_m": None if truth is None else min_clear_mover,
            "replans": plan.plans,
            "plan_failures": plan.failures,
            "predicted_collisions": avoid.episodes,
            "speed_scale_events": avoid.scale_events,
            "local_replans": avoid.local_replans,
            "waits": avoid.waits,
            "avoidance_actions": dict(avoid.actions),
            "bumper_backoffs": bumps,
            "driver": parts.driver_name,
            "renderer": getattr(camera, "renderer", None),
            "seed": cfg.session.seed,
            "wall_s": wall_s,
            "rtf": t / wall_s if wall_s > 0 else None,
            "interrupted": interrupted,
            "end_reason": reason,
            "ground_truth": ground_truth,  # faults hook
            "link_lost": link_lost,  # faults hook: the message naming the port, or None
            "link": {**(base.link_stats() or {}), "watch": guard.watch.summary()},
            "odometry_error_m": (None if not trace.true_path else
                                 float(np.hypot(*(np.asarray(trace.true_path[-1])
                                                  - np.asarray(trace.odom_path[-1]))))),
            "timing_ms": timer.table(),
            "planner": {"name": cfg.nav.planner, "plans": plan.plans,
                        "failures": plan.failures,
                        "provisional_plans": plan.provisional,
                        "mean_ms": float(np.mean(plan.plan_ms)) if plan.plan_ms else 0.0,
                        "max_ms": float(np.max(plan.plan_ms)) if plan.plan_ms else 0.0,
                        "midpoints": plan.midpoints,
                        "threshold_searches": plan.threshold_searches},
            "tracking": parts.tracking_stats(),
            "ticks": len(timer.totals_ms),
        }
        if self.out_dir is not None:
            write_json(self.out_dir / "summary.json", summary)
            if cfg.output.plot:
                title = (f"{reason}: t={t:.1f} s, collisions={summary['collisions']}, "
                         f"replans={plan.plans}, predicted={avoid.episodes}")
                plot_session(trace, self.out_dir / "session.png", title=title)
            if cfg.output.gif and cfg.output.log and log.lines > 0:
                from apfnav.animation import write_gif
                write_gif(self.out_dir / "log.jsonl", parts.static_grid,
                          self.out_dir / "session.gif", fps=cfg.output.gif_fps,
                          robot_radius_m=cfg.robot.radius_m,
                          goals_xy=[tuple(g) for g in goals])
        return SessionOutcome(summary=summary, reached_goal=reached,
                              collisions=summary["collisions"], interrupted=interrupted)

    # ------------------------------------------------------------ planning
    def _needs_replan(self, plan: _PlanState, parts: build.SessionParts, t: float,
                      xy: np.ndarray, inflation_m: float, avoid: AvoidanceState) -> bool:
        nav = self.cfg.nav
        period = 1.0 / nav.replan_rate_hz if nav.replan_rate_hz > 0 else math.inf
        if not plan.found:
            # retry a failed plan at most every MIN_REPLAN_S, not every tick
            return plan.plans == 0 or t - plan.last_plan_t >= MIN_REPLAN_S
        blocked_trigger = (nav.replan.on_blocked or nav.replan.on_map_change)
        if (blocked_trigger and parts.costmap.version != plan.costmap_version
                and t - plan.last_plan_t >= MIN_REPLAN_S):
            plan.costmap_version = parts.costmap.version
            if parts.path_blocked(plan.waypoints_m, plan.index, xy, inflation_m):
                plan.force = True
                return True
        if avoid.holding_local_plan(t):
            return False
        return t - plan.last_plan_t >= period

    def _replan(self, plan: _PlanState, parts: build.SessionParts, xy: np.ndarray,
                goal: np.ndarray, t: float, inflation_m: float, trace: SessionTrace) -> None:
        """Global plan. A periodic replan replaces a still-free path only when it is
        shorter by ``HYSTERESIS`` (no flip-flopping between equal homotopies)."""
        t0 = time.perf_counter()
        result = parts.plan(xy, goal, inflation_m)
        plan.plan_ms.append((time.perf_counter() - t0) * 1e3)
        plan.plans += 1
        plan.last_plan_t = t
        plan.costmap_version = parts.costmap.version
        forced, plan.force = plan.force or not plan.found, False
        if result.found:
            new = np.asarray(result.waypoints_m, dtype=float)
            if not result.complete:
                # an anytime partial plan: follow its first leg, finish next tick
                plan.provisional += 1
                plan.force = True
                plan.last_plan_t = -math.inf
            elif not forced:
                current = polyline_length(remaining_path(xy, plan.waypoints_m, plan.index))
                if polyline_length(new) > HYSTERESIS * current:
                    return
            plan.found = True
            plan.waypoints_m = new
            plan.index = 1
            plan.midpoints += len(result.midpoints)
            plan.threshold_searches += result.n_threshold_searches
            trace.plans.append(plan.waypoints_m.copy())
            grid = parts.costmap.as_grid()
            trace.midpoints.extend(tuple(p) for p in grid.cell_to_world(
                np.asarray(result.midpoints, dtype=float).reshape(-1, 2)))
        else:
            plan.failures += 1
            plan.found = False
