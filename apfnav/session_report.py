"""What a session writes: one ``log.jsonl`` record per tick and ``summary.json``.

The summary's keys follow docs/config.md; the figures for moving obstacles use
the CrowdNav / Arena-Rosnav conventions: ``success`` (goal reached, no
collision, no timeout), ``time_to_goal_s`` (``None`` unless reached),
``min_separation_m`` (robot surface to walker surface), ``discomfort_fraction``
(share of time closer than 0.2 m), ``goal_error_m`` (true distance to the final
goal at the end).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np

from apfnav.link_watch import LinkState
from apfnav.metrics import PhaseTimer
from apfnav.nav.looking import LookStats
from apfnav.nav.planner import polyline_length
from apfnav.outcome import goal_reached, session_success
from apfnav.stages.plan import PlanState
from apfnav.stages.types import Command, Tick, TrackingOut
from apfnav.tracking.collision import CollisionPrediction
from apfnav.truth import TruthRecorder, TruthSample

if TYPE_CHECKING:
    from apfnav.build import SessionParts
    from apfnav.config import ExperimentConfig
    from apfnav.session import Stages


def log_record(tick: Tick, command: Command, collisions: int, goal_index: int, *,
               truth: TruthSample | None = None, plan: PlanState | None = None,
               speed_scale: float = 1.0, tracking: TrackingOut | None = None,
               prediction: CollisionPrediction | None = None,
               speed_limit_m_s: float = float("inf")) -> dict[str, Any]:
    """One ``log.jsonl`` line (session time, poses, command, plan, tracks, truth).

    Every tick has one, with the same keys. A tick whose link was down (the pipeline
    paused) passes only ``tick``, ``command``, ``collisions`` and ``goal_index``: nothing
    sensed, planned or tracked (``None`` / empty), and the extra key ``link`` (the link
    state, :class:`apfnav.link_watch.LinkState`).
    """
    found = plan is not None and plan.found
    record = {
        "t": tick.t_s,
        "pose_true": list(truth.pose) if truth is not None and truth.pose is not None
        else None,
        "pose_odom": [tick.pose.x_m, tick.pose.y_m, tick.pose.theta_rad],
        "cmd": [command.v_m_s, command.omega_rad_s],
        "cmd_source": command.source,
        "speed_scale": speed_scale,
        "speed_limit_m_s": speed_limit_m_s if speed_limit_m_s < 1e9 else None,
        "waypoint": (plan.waypoints_m[min(plan.index, len(plan.waypoints_m) - 1)]
                     if found else None),
        "goal_index": goal_index,
        "tracks": [[tr.id, *tr.position, *tr.velocity]
                   for tr in (tracking.tracks if tracking is not None else []) if tr.confirmed],
        "predicted_collision": (None if prediction is None else
                                {"time_s": prediction.time_s,
                                 "point_m": prediction.point_m,
                                 "track_id": prediction.track_id,
                                 "probability": prediction.probability}),
        "collisions": collisions,
        "movers_true": [[int(m.id), m.x_m, m.y_m, m.radius_m]
                        for m in (truth.movers if truth is not None else [])],
    }
    if tick.link is not LinkState.OK:
        record["link"] = tick.link.value
    return record


def _jerk(speeds: list[tuple[float, float]]) -> float:
    from apfnav.nav.metrics import jerk_rms_m_s3
    if len(speeds) < 3:
        return 0.0
    a = np.asarray(speeds, float)
    keep = np.concatenate([[True], np.diff(a[:, 0]) > 0])
    return jerk_rms_m_s3(a[keep, 0], a[keep, 1])


def _tracking_stats(parts: SessionParts) -> dict[str, Any]:
    counts = parts.predictor.counts()
    return {"tracks_created": parts.tracker.tracks_created,
            "tracks_confirmed_at_end": len(parts.tracker.confirmed_tracks),
            "markov_transitions_learned": float(counts.sum()),
            "markov_cells_visited": int(np.count_nonzero(counts.sum(axis=2))),
            "kinect_frames": parts.camera.frames if parts.camera is not None else None}


def summary(cfg: ExperimentConfig, parts: SessionParts, stages: Stages, truth: TruthRecorder,
            timer: PhaseTimer, *, goals: list[np.ndarray], goals_reached: int, t_s: float,
            wall_s: float, reason: str, interrupted: bool,
            speeds: list[tuple[float, float]] | None = None, ground_truth: bool = True,
            link_lost: str | None = None) -> dict[str, Any]:
    """The ``summary.json`` mapping of a finished session.

    The robot stops when it *believes* it is at the goal (odometry); with ground
    truth the evaluation asks the truth: within twice the goal tolerance.
    """
    trace = truth.trace
    plan = stages.plan.state
    avoid = stages.avoid.stats
    goal_error = (None if not trace.true_path else
                  float(np.hypot(*(np.asarray(trace.true_path[-1]) - goals[-1]))))
    believed = goals_reached == len(goals)
    reached = goal_reached(believed, goal_error, ground_truth=ground_truth,
                           tolerance_m=cfg.nav.goal_tolerance_m)
    m = truth.metrics()
    collisions = m["collisions"]
    success = session_success(reached, collisions, interrupted, reason)
    return {
        "success": success,
        "reached_goal": reached,
        "goal_believed_reached": believed,
        "goal_error_m": goal_error,
        "goals_reached": goals_reached,
        "goals_total": len(goals),
        "collisions": collisions,
        "time_s": t_s,
        "time_to_goal_s": t_s if reached else None,
        "path_length_m": polyline_length(np.asarray(trace.true_path or trace.odom_path)),
        "min_clearance_m": m["min_clearance_m"],
        "min_clearance_static_m": m["min_clearance_static_m"],
        "min_clearance_movers_m": m["min_clearance_movers_m"],
        "min_separation_m": m["min_separation_m"],
        "discomfort_fraction": m["discomfort_fraction"],
        "ghost_tracks": m["ghost_tracks"],
        "angle_over_length_rad_m": truth.smoothness(),
        "plan_angle_over_length_rad_m": plan.planned_angle_over_length(),
        "jerk_rms_m_s3": _jerk(speeds or []),
        "recoveries": stages.recovery.manager.summary(),
        "stuck_goal_xy_m": (list(stages.recovery.manager.stuck_goal_xy_m)
                            if stages.recovery.manager.stuck_goal_xy_m is not None else None),
        "replans": plan.plans,
        "replan_triggers": dict(plan.triggers),
        "plan_failures": plan.failures,
        "predicted_collisions": avoid.episodes,
        "speed_scale_events": avoid.scale_events,
        "local_replans": avoid.local_replans,
        "waits": avoid.waits,
        "yields": avoid.yields,
        "avoidance_actions": dict(avoid.actions),
        "episodes_resolved_by": dict(avoid.resolved_by),
        "bumper_backoffs": stages.control.bumps,
        "passes": avoid.passes,
        "safety_stops": stages.safety.monitor.stats.triggers["stop"],
        "safety": stages.safety.monitor.stats.as_dict(),
        "anticipation_limited_ticks": stages.anticipate.limits,
        "following_limited_ticks": stages.anticipate.follow_limits,
        "looks": dataclasses.asdict(stages.anticipate.looker.stats
                                    if stages.anticipate.looker is not None else LookStats()),
        "driver": parts.driver_name,
        "ground_truth": ground_truth,
        "link_lost": link_lost,
        "link": {**(parts.base.link_stats() or {}),
                 "watch": stages.step.guard.watch.summary()},
        "renderer": parts.camera.renderer if parts.camera is not None else None,
        "seed": cfg.session.seed,
        "wall_s": wall_s,
        "rtf": t_s / wall_s if wall_s > 0 else None,
        "interrupted": interrupted,
        "end_reason": reason,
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
        "tracking": _tracking_stats(parts),
        "ticks": len(timer.totals_ms),
    }
