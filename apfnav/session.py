"""One drive session: the sense -> map -> track -> predict -> plan -> act loop.

Each control tick (``session.control_rate_hz``, a divisor of 240 Hz) runs the
stages of :mod:`apfnav.stages` in this order (:meth:`Session._tick`, then
:meth:`Session._pipeline`, read top to bottom):

1. **step**: the drive base advances one control period (simulated base:
   lockstep physics; serial base: one exchange with the virtual base, or the
   wall clock with real hardware) and returns wheel feedback; odometry
   integrates the ticks; the session clock advances; the experiment's scripted
   world events (doors, a kidnap) apply at that time. While the link is down
   (:mod:`apfnav.link_watch`) the tick ends here: wheels stopped, one log line.
2. **localize**: the pose the pipeline uses: odometry, or the particle filter
   correcting it (``localization.kind``; then poses are in the map frame).
3. **sense**: when a Kinect frame is due, back-project it with that believed
   pose, split floor and obstacle-band points; the lidar scan likewise.
4. **track**: detect clusters not explained by the costmap's static part,
   update the Kalman multi-target tracker (once per frame or scan).
5. **map**: mark and clear the costmap by ray tracing; points that may belong to
   movers are not marked (movers are predicted, not mapped). The frame is also
   observed by **anticipate** (the phantom-walker set -- where an unseen walker
   could be -- from what this frame saw free) and by **safety** (its memory of
   points now inside the Kinect's blind range).
6. **avoid**: the predictor learns from the moving tracks and gives the earliest
   collision on the planned trajectory; speed scaling, a local midpoint replan,
   passing a slower walker, or yielding to a refuge outside a walker's lane.
7. **plan**: the global planner replans on its triggers.
8. **control**: bumper reflex, else the local controller follows the waypoints
   (or avoidance's refuge path) with the avoidance speed scale, capped by the
   anticipation speed limit (stop before any point an unseen walker could reach);
   then a look before crossing may take over (stop, turn to the hazard, hold).
9. **recovery**: when planning fails or progress stalls, Nav2-style behaviours
   (clear the costmap around the robot, move to a safe pose, spin, wait), each
   followed by a replan; past the bounded attempts the session ends ``stuck``.
10. **safety**: the collision monitor on the raw depth points (and the memory of
   those now inside the Kinect's blind range) scales the command down last.

Then the tick is recorded: the truth sample, one ``log.jsonl`` line, the MCAP
recorder. Adding a stage is one field of :class:`Stages`, one line in
:func:`build_stages` and one call in :meth:`Session._pipeline`.

Ground truth (true pose, mover states, contacts) is read only by the
:class:`apfnav.truth.TruthRecorder` for the log, the collision count and the
metrics, never by the robot's own pipeline.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from apfnav import build, recording
from apfnav.link_watch import LinkState
from apfnav.metrics import PhaseTimer
from apfnav.nav.grid import GridMap
from apfnav.nav.recovery import RecoveryManager
from apfnav.nav.safety import CollisionMonitor
from apfnav.outcome import has_ground_truth, session_success
from apfnav.outputs import JsonlLog, write_json
from apfnav.plots import SessionTrace, plot_session
from apfnav.progress import progress_bar
from apfnav.session_report import log_record, summary
from apfnav.stages.anticipate import AnticipateStage, FlowOnGrid
from apfnav.stages.avoid import AvoidStage, PredictionQuery
from apfnav.stages.control import ControlStage
from apfnav.stages.localize import Kidnap, LocalizeStage, make_localize_stage
from apfnav.stages.mapping import MapStage
from apfnav.stages.plan import PlanStage, ReplanPolicy
from apfnav.stages.recovery import RecoveryStage
from apfnav.stages.safety import SafetyStage
from apfnav.stages.sense import LidarSenseStage, SenseStage
from apfnav.stages.step import StepStage
from apfnav.stages.track import TrackStage
from apfnav.stages.types import Command, Tick
from apfnav.tracking.detect import StaticPrior
from apfnav.tracking.map_filter import MapFilterParams
from apfnav.tracking.tracker import is_static
from apfnav.truth import TruthRecorder

if TYPE_CHECKING:
    from apfnav.config import ExperimentConfig

FLOOR_DECIMATION = 4
"""Use every 4th floor point to clear free space (rays to the floor are dense)."""
VISIBILITY_MARGIN_M = 0.3
"""A track counts as visible when a body of this radius there would be in view."""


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
class Stages:
    """The session's pipeline, in tick order (see the module docstring)."""

    step: StepStage
    sense: SenseStage
    lidar: LidarSenseStage
    track: TrackStage
    map: MapStage
    anticipate: AnticipateStage
    avoid: AvoidStage
    plan: PlanStage
    control: ControlStage
    recovery: RecoveryStage
    safety: SafetyStage
    localize: LocalizeStage | None = None
    kidnap: Kidnap | None = None


def build_stages(cfg: ExperimentConfig, parts: build.SessionParts, trace: SessionTrace
                 ) -> Stages:
    """The stages of one session, each from its config section."""
    k, det, pred = cfg.robot.kinect, cfg.tracking.detector, cfg.tracking.prediction
    nav = cfg.nav
    stages = Stages(
        step=StepStage(parts.base, parts.odometry, cfg.session.control_rate_hz,
                       link_timeout_s=cfg.driver.serial.link_timeout_s,
                       reconnect_s=cfg.driver.serial.reconnect_s,
                       lockstep=cfg.driver.kind == "serial" and cfg.driver.serial.lockstep),
        sense=SenseStage(parts.camera, stride=k.effective_stride,
                         height_min_m=det.height_min_m, height_max_m=det.height_max_m),
        lidar=LidarSenseStage(parts.lidar),
        track=TrackStage(parts.tracker, parts.predictor, parts.costmap,
                         cfg.detector_params(), hfov_deg=k.hfov_deg,
                         range_min_m=k.range_min_m, range_max_m=k.range_max_m,
                         visibility_margin_m=VISIBILITY_MARGIN_M,
                         static_prior=(StaticPrior(GridMap(parts.costmap.known,
                                                           parts.costmap.resolution_m,
                                                           parts.costmap.origin_m))
                                       if parts.costmap.known.any() else None),
                         pose_sigma_m=det.pose_sigma_m,
                         pose_sigma_rad=math.radians(det.pose_sigma_deg)),
        map=MapStage(parts.costmap, filter_params=MapFilterParams(),
                     is_static=lambda t: is_static(t, parts.tracker.params),
                     floor_decimation=FLOOR_DECIMATION,
                     pose_sigma_m=nav.costmap.pose_sigma_m,
                     decay_half_life_s=nav.costmap.decay_half_life_s),
        anticipate=AnticipateStage(
            parts.costmap, cfg.anticipation_params(), hfov_deg=k.hfov_deg,
            range_min_m=k.range_min_m, range_max_m=k.range_max_m,
            n_columns=max(k.width // k.effective_stride, 8),
            lookahead_m=cfg.anticipation.lookahead_m, robot_radius_m=cfg.robot.radius_m,
            blind_rays_clear=cfg.anticipation.blind_rays_clear,
            enabled=cfg.anticipation.enabled and parts.camera is not None,
            flow=(FlowOnGrid(parts.predictor, parts.costmap)
                  if cfg.anticipation.lane.enabled else None),
            look=cfg.look_params(), behind_rule=cfg.anticipation.behind_m is not None,
            flank=cfg.flank_params(), follow=cfg.follow_params()),
        avoid=AvoidStage(parts.predictor, parts.planner, cfg.avoidance_params(),
                         PredictionQuery(step_s=pred.step_s, horizon_s=pred.horizon_s,
                                         probability=pred.collision_probability,
                                         robot_radius_m=cfg.robot.radius_m,
                                         cruise_m_s=nav.max_speed_m_s),
                         enabled=cfg.avoidance.enabled),
        plan=PlanStage(parts.planner, parts.costmap,
                       ReplanPolicy(on_blocked=nav.replan.on_blocked,
                                    on_map_change=nav.replan.on_map_change,
                                    rate_hz=nav.replan_rate_hz), trace,
                       blind_range_m=k.range_min_m),
        control=ControlStage(parts.controller, parts.costmap,
                             reach_m=nav.controller.influence_m + cfg.robot.radius_m + 0.1),
        recovery=RecoveryStage(
            RecoveryManager(nav.recovery.params(nav.max_omega_rad_s),
                            RecoveryStage.safe_pose_fn(parts.planner,
                                                       nav.recovery.safe_clearance_m,
                                                       nav.recovery.safe_search_m)),
            nav.recovery.progress_checker(), parts.costmap, parts.planner,
            enabled=nav.recovery.enabled),
        safety=SafetyStage(CollisionMonitor(cfg.safety_params()),
                           cfg.make_recent_points() if cfg.safety.memory.enabled else None,
                           enabled=cfg.safety.enabled),
    )
    lc = cfg.robot.lidar
    stages.track.fov["lidar"] = (2.0 * math.pi, lc.range_min_m, lc.range_max_m)
    kid = cfg.localization.kidnap
    stages.localize = make_localize_stage(cfg, parts, stages.sense,
                                          np.random.default_rng([cfg.session.seed, 9]))
    stages.kidnap = Kidnap(parts.world, kid.at_s, (*kid.xy_m, math.radians(kid.yaw_deg)))
    return stages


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

    def __init__(self, cfg: ExperimentConfig, out_dir: Path | None = None, *,
                 gui: bool = False, progress: bool = True) -> None:
        self.cfg = cfg
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.gui = gui
        self.progress = progress

    def run(self) -> SessionOutcome:
        cfg = self.cfg
        wall0 = time.perf_counter()
        rng = np.random.default_rng(cfg.session.seed)
        parts = build.build_session_parts(cfg, rng, gui=self.gui)
        log = JsonlLog(self.out_dir / "log.jsonl" if self.out_dir and cfg.output.log else None)
        # session.mcap and the live view: observers at the end of the tick
        self._rec: recording.TickObserver = recording.NO_RECORDER
        try:
            self._rec = recording.recorder_for(cfg, self.out_dir, parts)
            outcome = self._loop(parts, log, wall0)
        finally:
            self._rec.close()
            log.close()
            parts.close()
        return outcome

    def _loop(self, parts: build.SessionParts, log: JsonlLog, wall0: float) -> SessionOutcome:
        cfg = self.cfg
        goals = [np.asarray(g, dtype=float) for g in cfg.goals]
        trace = SessionTrace(static_grid=parts.static_grid,
                             start_xy=tuple(cfg.session.start.xy_m),
                             goals_xy=[tuple(g) for g in goals])
        stages = build_stages(cfg, parts, trace)
        # a real or external base has no ground truth: the world is not read
        ground_truth = has_ground_truth(cfg.driver.kind, cfg.driver.serial.virtual_base)
        truth = TruthRecorder(parts.world if ground_truth else None, parts.static_grid,
                              cfg.robot.radius_m, trace)
        link_lost = None
        timer = PhaseTimer()
        bar = progress_bar(cfg.session.timeout_s, enabled=self.progress and cfg.output.progress)
        goal_i, reason, interrupted = 0, "timeout", False
        self._speeds: list[tuple[float, float]] = []
        command = Command()
        t = 0.0
        try:
            while True:
                t, command, dist_goal = self._tick(stages, parts, truth, timer, log, command,
                                                   goals[goal_i], goal_i)
                if command.source == "link_lost":
                    reason = "link_lost"
                    link_lost = stages.step.guard.describe_loss(parts.driver_name)
                    break
                bar.update_to(t, rtf=t / max(time.perf_counter() - wall0, 1e-9),
                              dist_m=dist_goal)
                if dist_goal <= cfg.nav.goal_tolerance_m:
                    goal_i += 1
                    stages.plan.state.invalidate()
                    if goal_i == len(goals):
                        reason = "goal_reached"
                        break
                if t >= cfg.session.timeout_s:
                    reason = "timeout"
                    break
                if cfg.session.stop_on_collision and truth.collisions > 0:
                    reason = "collision"
                    break
                if stages.recovery.stuck:
                    reason = "stuck"
                    break
        except KeyboardInterrupt:
            interrupted, reason = True, "interrupted"
        finally:
            try:
                parts.base.stop()
            except Exception:  # noqa: BLE001 - the link may already be gone
                pass
            bar.close()

        trace.costmap_grid = parts.costmap.as_grid()
        result = summary(cfg, parts, stages, truth, timer, goals=goals, goals_reached=goal_i,
                         t_s=t, wall_s=time.perf_counter() - wall0, reason=reason,
                         interrupted=interrupted, speeds=self._speeds,
                         ground_truth=ground_truth, link_lost=link_lost)
        result.update(stages.localize.summary())
        self._write_outputs(result, trace, parts, log, goals, stages)
        self._rec.on_summary(result)
        return SessionOutcome(summary=result, reached_goal=result["reached_goal"],
                              collisions=result["collisions"], interrupted=interrupted)

    def _tick(self, s: Stages, parts: build.SessionParts, truth: TruthRecorder,
              timer: PhaseTimer, log: JsonlLog, command: Command, goal: np.ndarray,
              goal_i: int) -> tuple[float, Command, float]:
        """One control tick through the stages; returns (t_s, command, distance to goal)."""
        with timer.phase("step"):
            tick = s.step.run(command)
            parts.world_script.apply(tick.t_s)
            s.kidnap.apply(tick.t_s)
        if tick.link is not LinkState.OK:
            # wheels stopped by the guard; the pipeline pauses until the link is back
            timer.end_tick()
            lost = tick.link is LinkState.LOST
            command = Command(0.0, 0.0, "link_lost" if lost else "link_down")
            self._log(log, s, log_record(tick, command, truth.collisions, goal_i))
            return tick.t_s, command, float(np.hypot(*(goal - tick.xy)))
        try:
            return self._pipeline(s, parts, truth, timer, log, command, goal, goal_i, tick)
        except Exception:
            if parts.world is None or parts.base.link_up:
                raise
            # the simulator's physics server died after this tick's step (while sensing):
            # a link that went down; the next step raises BaseUnreachable in the guard
            timer.end_tick()
            return tick.t_s, Command(0.0, 0.0, "link_down"), float(np.hypot(*(goal - tick.xy)))

    def _pipeline(self, s: Stages, parts: build.SessionParts, truth: TruthRecorder,
                  timer: PhaseTimer, log: JsonlLog, command: Command, goal: np.ndarray,
                  goal_i: int, tick: Tick) -> tuple[float, Command, float]:
        """Sense, track, map, predict, plan, control, safety for one tick whose link is ok."""
        world_now = truth.sample()
        perception = None
        with timer.phase("sense"):
            tick = s.localize.run(tick)
            s.localize.errors.add(world_now.pose, s.localize.odom_pose, s.localize.pose)
            if s.localize.relocalized:      # found again after being lost: a new plan
                s.plan.state.invalidate()
                s.plan.state.force = True
            perception = s.sense.run(tick)
            scan = s.lidar.run(tick)
        with timer.phase("track"):
            tracking = s.track.run(tick, perception)
            if scan is not None:
                tracking = s.track.run(tick, scan)
        lost = s.localize.lost          # the pose is wrong: mark nothing with it
        if perception is not None:
            with timer.phase("costmap"):
                if not lost:
                    s.map.run(perception, tracking)
            with timer.phase("anticipate"):
                s.anticipate.observe(tick, perception)
                s.safety.observe(tick, perception)
        if scan is not None and not lost:
            with timer.phase("costmap"):
                s.map.run(scan, tracking)
            s.safety.observe(tick, scan)
        with timer.phase("predict"):
            prediction = s.avoid.run(tick.t_s, tick.xy, s.plan.state, tracking,
                                     learn=perception is not None or scan is not None)
        with timer.phase("plan"):
            plan = s.plan.run(tick.t_s, tick.xy, goal, s.avoid.holding_local_plan(tick.t_s))
        with timer.phase("control"):
            cruise = self.cfg.nav.max_speed_m_s
            moving = [t for t in tracking.tracks if not is_static(t, parts.tracker.params)]
            limit = s.anticipate.run(tick, plan, cruise,
                                     walkers=[t for t in moving if t.confirmed])
            scale = min(s.avoid.speed_scale, limit / cruise)
            command = s.control.run(tick, plan, scale, command, s.avoid.override_path)
            engaged = s.avoid.engaged(tick.t_s)
            command = s.anticipate.look(
                tick, command, busy=engaged or s.anticipate.walker_near(tick, moving),
                busy_flank=engaged or s.anticipate.walker_in_view(tick, moving))
            if lost:    # relocalizing: turn on the spot; no progress is expected meanwhile
                command = s.localize.steer(tick, command)
                s.recovery.progress.reset(tick.t_s, tick.pose3)
            else:
                command = s.recovery.run(tick, plan, goal, command)
        with timer.phase("safety"):
            command = s.safety.run(tick, command)
        timer.end_tick()

        if prediction is not None:
            truth.trace.predicted.append(tuple(prediction.point_m))
        truth.record(world_now, tick.pose3, tracking.tracks)
        if s.localize.amcl is not None:     # the picture's odometry is dead reckoning
            truth.trace.odom_path[-1] = tuple(s.localize.odom_pose[:2])
            truth.trace.loc_path.append(tick.xy)
            if s.localize.relocalized and world_now.pose is not None:
                truth.trace.relocalized.append(tuple(world_now.pose[:2]))
        self._speeds.append((tick.t_s, command.v_m_s))
        self._log(log, s, log_record(tick, command, truth.collisions, goal_i, truth=world_now,
                                     plan=plan, speed_scale=s.avoid.speed_scale,
                                     tracking=tracking, prediction=prediction,
                                     speed_limit_m_s=limit))
        amcl = s.localize.amcl is not None  # with a localizer, tick.pose is in the map frame
        self._rec.on_tick(tick=tick, command=command, truth_sample=world_now, truth=truth,
                          plan=plan, tracking=tracking, prediction=prediction,
                          perceptions=(perception, scan), speed_scale=s.avoid.speed_scale,
                          speed_limit_m_s=limit, goal_xy=goal,
                          odom_pose3=tuple(s.localize.odom_pose) if amcl else None,
                          localized_pose3=tick.pose3 if amcl else None)
        return tick.t_s, command, float(np.hypot(*(goal - tick.xy)))

    @staticmethod
    def _log(log: JsonlLog, s: Stages, record: dict[str, Any]) -> None:
        """Write the tick's ``log.jsonl`` line: ``record``
        (:func:`apfnav.session_report.log_record`) and the poses of the localize stage,
        so that every line, paused ticks included, has the same keys."""
        log.write({**record, **s.localize.log_fields()})

    def _write_outputs(self, result: dict[str, Any], trace: SessionTrace,
                       parts: build.SessionParts, log: JsonlLog, goals: list[np.ndarray],
                       stages: Stages) -> None:
        if self.out_dir is None:
            return
        cfg = self.cfg
        write_json(self.out_dir / "summary.json", result)
        if cfg.output.plot:
            title = (f"{result['end_reason']}: t={result['time_s']:.1f} s, "
                     f"collisions={result['collisions']}, replans={result['replans']}, "
                     f"predicted={result['predicted_collisions']}")
            plot_session(trace, self.out_dir / "session.png", title=title)
        if cfg.output.gif and cfg.output.log and log.lines > 0:
            from apfnav.animation import write_gif
            write_gif(self.out_dir / "log.jsonl", parts.static_grid,
                      self.out_dir / "session.gif", fps=cfg.output.gif_fps,
                      robot_radius_m=cfg.robot.radius_m, goals_xy=[tuple(g) for g in goals])

