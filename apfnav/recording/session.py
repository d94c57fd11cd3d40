"""The session's recorder: an observer at the end of each tick that writes ``session.mcap``.

Channels (Foxglove schemas; frames ``map``, ``odom``, ``base_link``, ``camera``):

================ ========================== ==============================================
topic            schema                     written
================ ========================== ==============================================
/map             foxglove.Grid              once, at the first tick (the world's static map)
/costmap         foxglove.Grid              first tick, then on change, at most
                                            ``costmap_rate_hz``
/tf              foxglove.FrameTransforms   every tick: map->odom->base_link(->camera)
/pose/true       foxglove.PoseInFrame       every tick with ground truth (frame ``map``)
/pose/odom       foxglove.PoseInFrame       every tick (frame ``odom``)
/pose/localized  foxglove.PoseInFrame      every tick a localized pose is given
/movers/true     foxglove.SceneUpdate       every tick with movers: where they truly are
/camera/points   foxglove.PointCloud        Kinect frames, at most ``points_rate_hz``,
                                            at most ``points_max`` points (decimated)
/lidar/points    foxglove.PointCloud        the same for the lidar
/plan            foxglove.SceneUpdate       first tick and whenever the plan or its next
                                            waypoint changes
/midpoints       foxglove.SceneUpdate       with each new global plan
/tracks          foxglove.SceneUpdate       every tick that processed a sensor frame
/predictions     foxglove.SceneUpdate       with /tracks, at most
                                            ``predictions_rate_hz``: the session predictor's
                                            forecast of the moving tracks (Markov
                                            occupancy cells + mean path, or the
                                            Gaussian's mean + ellipses;
                                            :mod:`apfnav.recording.forecast`) + the
                                            predicted collision
/log             foxglove.Log               events: a new plan (INFO), a predicted collision
                                            appearing (WARNING), a contact (ERROR), the end
/cmd             JSON                       every tick: the twist and its source, speed
                                            scale and limit
/summary         JSON                       every tick: running figures to plot; the
                                            last message (``final: true``) holds
                                            summary.json
================ ========================== ==============================================

The session's belief (costmap, plan, tracks, points) lives in the ``odom`` frame:
the robot back-projects with its odometry pose. Ground truth lives in ``map``.
Without a localizer ``map -> odom`` is the identity (odometry starts at the true
start pose). All time stamps are simulated session time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from apfnav.localization.amcl import relative
from apfnav.recording import messages as fm
from apfnav.recording.forecast import forecasts
from apfnav.recording.writer import McapRecording, signals_deferred

if TYPE_CHECKING:
    from apfnav.nav.costmap import Costmap
    from apfnav.nav.costmap_planner import CostmapPlanner
    from apfnav.nav.grid import GridMap
    from apfnav.stages.plan import PlanState
    from apfnav.stages.types import Command, Perception, Tick, TrackingOut
    from apfnav.tracking.collision import CollisionPrediction
    from apfnav.tracking.predictors import Predictor
    from apfnav.truth import TruthRecorder, TruthSample

TOPICS = ("/map", "/costmap", "/tf", "/pose/true", "/pose/odom", "/camera/points", "/plan",
          "/midpoints", "/tracks", "/predictions", "/movers/true", "/log", "/cmd", "/summary")
"""The channels every simulated session's recording has (see the module docstring)."""
BELIEF_FRAME = "odom"
"""Frame of the robot's belief without a localizer (with one: ``map``)."""
ODOM_FRAME = "odom"
TRUTH_FRAME = "map"
POINT_TOPICS = {"kinect": "/camera/points", "lidar": "/lidar/points"}


FINAL_AFTER_S = 1e-6
"""The final ``/summary`` and ``/log`` messages are stamped this long (s) after the last
tick's messages, so ordering by time puts them last."""


@dataclass(frozen=True)
class RecordingOptions:
    """What goes into the recording and how often (``output.mcap_*`` keys).

    points_rate_hz : at most this many point clouds per second per sensor (0: none).
    points_max : at most this many points per cloud (evenly decimated).
    costmap_rate_hz : at most this many ``/costmap`` grids per second.
    predictions_rate_hz : at most this many ``/predictions`` per second (on frames).
    prediction_step_s, prediction_horizon_s : time step and horizon of the drawn
        forecasts (s): the horizon is the avoidance's (``tracking.prediction.horizon_s``);
        the step is the chain's own, ``prediction_step_s`` is used only for the
        constant-velocity paths of a recording converted from a log.
    keep : ``all``, or ``failed``: delete the file when the session succeeded.
    """

    points_rate_hz: float = 5.0
    points_max: int = 2000
    costmap_rate_hz: float = 1.0
    predictions_rate_hz: float = 10.0
    prediction_step_s: float = 0.5
    prediction_horizon_s: float = 4.0
    keep: str = "all"


def map_values(grid: GridMap) -> np.ndarray:
    """(rows, cols) uint8 ``/map`` values: 100 occupied, 0 free."""
    return np.where(grid.occupied, fm.MAP_OCCUPIED, fm.MAP_FREE).astype(np.uint8)


def costmap_values(costmap: Costmap, inflated: np.ndarray | None = None) -> np.ndarray:
    """(rows, cols) uint8 ``/costmap`` values: 100 occupied, 50 inflated (blocked for
    the robot's centre), 0 free and observed or known, 255 never observed."""
    occ = costmap.occupied
    v = np.full(occ.shape, fm.MAP_UNKNOWN, np.uint8)
    v[costmap.observed | costmap.known] = fm.MAP_FREE
    if inflated is not None:
        v[inflated & ~occ] = fm.MAP_INFLATED
    v[occ] = fm.MAP_OCCUPIED
    return v


def track_rows(tracking: TrackingOut) -> list[tuple]:
    """``(id, x_m, y_m, vx_m_s, vy_m_s, radius_m, confirmed)`` of every current track."""
    return [(tr.id, *map(float, tr.position), *map(float, tr.velocity), float(tr.radius_m),
             bool(tr.confirmed)) for tr in tracking.tracks]


def map_to_odom(localized3: tuple[float, float, float], odom3: tuple[float, float, float]
                ) -> tuple[float, float, float]:
    """The ``map -> odom`` correction ``T_map_odom = T_map_base T_odom_base^-1`` (2-D)."""
    x, y, th = (float(v) for v in relative(np.asarray(localized3), np.asarray(odom3)))
    return (x, y, th)


class SessionRecorder:
    """Writes one session's ``session.mcap``: call :meth:`on_tick` at the end of each
    tick, :meth:`on_summary` with the summary, and :meth:`close` on every exit path.

    Parameters
    ----------
    path : the ``.mcap`` file.
    options : :class:`RecordingOptions`.
    static_grid : the world's static occupancy (``/map``).
    costmap : the robot's costmap (``/costmap``).
    planner : its planner (for the inflated cells on ``/costmap``), optional.
    camera_in_base : 4x4 optical frame of the depth camera in ``base_link`` (``None``:
        no camera frame on ``/tf``).
    predictor : the session's motion predictor (``parts.predictor``): ``/predictions``
        draws what it forecasts for the moving tracks (``None``: no forecasts).
    metadata : MCAP metadata records ``{name: {key: value}}``.
    """

    def __init__(self, path: str | Path, options: RecordingOptions, *, static_grid: GridMap,
                 costmap: Costmap, planner: CostmapPlanner | None = None,
                 camera_in_base: np.ndarray | None = None,
                 metadata: dict[str, dict[str, str]] | None = None,
                 predictor: Predictor | None = None) -> None:
        self.options = options
        self.static_grid = static_grid
        self.costmap = costmap
        self.planner = planner
        self.camera_in_base = camera_in_base
        self.predictor = predictor
        self.out = McapRecording(path, metadata=metadata)
        self.path = self.out.path
        self.ticks = 0
        self.frames = 0
        """Ticks that processed at least one sensor frame (= ``/tracks`` messages)."""
        self._costmap_t = -math.inf
        self._predictions_t = -math.inf
        self.predictions = 0
        """``/predictions`` messages written."""
        self._costmap_version: int | None = None
        self._points_t: dict[str, float] = {}
        self._plan_key: tuple | None = None
        self._plans_seen = 0
        self._midpoints_seen = 0
        self._last_t = 0.0
        self._predicting = False
        self._collisions = 0
        self.belief_frame = BELIEF_FRAME
        self.kept: bool | None = None
        """After :meth:`on_summary`: whether the file was kept (``keep: failed``)."""

    # ------------------------------------------------------------------ per tick
    def on_tick(self, *, tick: Tick, command: Command, truth_sample: TruthSample,
                truth: TruthRecorder, plan: PlanState, tracking: TrackingOut,
                prediction: CollisionPrediction | None,
                perceptions: tuple[Perception | None, ...] = (),
                speed_scale: float = 1.0, speed_limit_m_s: float = math.inf,
                goal_xy: np.ndarray | None = None,
                odom_pose3: tuple[float, float, float] | None = None,
                localized_pose3: tuple[float, float, float] | None = None) -> None:
        """Write one tick's messages (see the module docstring for what and when).

        With a localizer, ``tick.pose`` is the localized pose: pass the odometry pose as
        ``odom_pose3`` and the localized one as ``localized_pose3``; the robot's belief
        (costmap, plan, tracks, points) is then drawn in the ``map`` frame.
        """
        if self.out.closed:
            return
        t = tick.t_s
        odom3 = tuple(odom_pose3) if odom_pose3 is not None else tick.pose3
        self.belief_frame = TRUTH_FRAME if localized_pose3 is not None else BELIEF_FRAME
        with signals_deferred():
            self._write_tick(t, odom3, command, truth_sample, truth, plan, tracking, prediction,
                             [p for p in perceptions if p is not None], speed_scale,
                             speed_limit_m_s, goal_xy, localized_pose3)
        self.ticks += 1
        self._last_t = t

    def _write_tick(self, t: float, odom3: tuple[float, float, float], command: Command,
                    truth_sample: TruthSample, truth: TruthRecorder, plan: PlanState,
                    tracking: TrackingOut, prediction: CollisionPrediction | None,
                    perceptions: list[Perception], speed_scale: float,
                    speed_limit_m_s: float, goal_xy: np.ndarray | None,
                    localized3: tuple[float, float, float] | None) -> None:
        out, opt = self.out, self.options
        if self.ticks == 0:
            out.write_proto("/map", fm.grid_message(
                map_values(self.static_grid), self.static_grid.resolution_m,
                self.static_grid.origin_m, TRUTH_FRAME, t), t)
        self._costmap(t)
        correction = map_to_odom(localized3, odom3) if localized3 is not None else (0, 0, 0)
        out.write_proto("/tf", fm.tf_tree(t, odom3, map_to_odom3=correction,
                                          camera_in_base=self.camera_in_base), t)
        if truth_sample.pose is not None:
            out.write_proto("/pose/true", fm.pose_in_frame(truth_sample.pose, TRUTH_FRAME, t), t)
        out.write_proto("/pose/odom", fm.pose_in_frame(odom3, ODOM_FRAME, t), t)
        if truth_sample.movers:
            out.write_proto("/movers/true", fm.movers_scene(
                [(m.id, m.x_m, m.y_m, m.radius_m) for m in truth_sample.movers], TRUTH_FRAME, t), t)
        if localized3 is not None:
            out.write_proto("/pose/localized", fm.pose_in_frame(localized3, TRUTH_FRAME, t), t)
        for p in perceptions:
            self._points(p, t)
        self._plan(plan, truth, t)
        rows = track_rows(tracking)
        collision = None if prediction is None else {
            "time_s": prediction.time_s, "point_m": prediction.point_m,
            "track_id": prediction.track_id, "probability": prediction.probability}
        if perceptions:
            self.frames += 1
            moving = {tr.id for tr in tracking.moving}
            out.write_proto("/tracks", fm.tracks_scene(rows, self.belief_frame, t, moving), t)
            if t - self._predictions_t >= 1.0 / opt.predictions_rate_hz - 1e-9:
                fc = forecasts(self.predictor, tracking.moving, opt.prediction_horizon_s)
                out.write_proto("/predictions",
                                fm.predictions_scene(fc, collision, self.belief_frame, t), t)
                self._predictions_t = t
                self.predictions += 1
        out.write_json("/cmd", {"t_s": t, "v_m_s": command.v_m_s,
                                "omega_rad_s": command.omega_rad_s, "source": command.source,
                                "speed_scale": speed_scale,
                                "speed_limit_m_s": (speed_limit_m_s if speed_limit_m_s < 1e9
                                                    else None)}, t)
        out.write_json("/summary", self._figures(t, odom3, truth_sample, truth, plan, rows,
                                                 collision, speed_scale, goal_xy), t)
        self._events(t, plan, truth, collision)

    def _events(self, t: float, plan: PlanState, truth: TruthRecorder,
                collision: dict | None) -> None:
        """``/log`` lines on the rising edges of what a viewer wants to find on the timeline."""
        if (collision is not None) != self._predicting:
            self._predicting = collision is not None
            if collision is not None:
                self.out.write_proto("/log", fm.log_message(
                    t, "WARNING", f"collision predicted with track #{collision['track_id']} "
                    f"in {float(collision['time_s']):.1f} s at ({collision['point_m'][0]:.2f}, "
                    f"{collision['point_m'][1]:.2f}), p={float(collision['probability']):.2f}"), t)
        if truth.collisions > self._collisions:
            self._collisions = truth.collisions
            self.out.write_proto("/log", fm.log_message(
                t, "ERROR", f"contact: collision {truth.collisions}"), t)

    def _figures(self, t: float, odom3: tuple, truth_sample: TruthSample,
                 truth: TruthRecorder, plan: PlanState, rows: list[tuple],
                 collision: dict | None, speed_scale: float, goal_xy: np.ndarray | None
                 ) -> dict[str, Any]:
        """Running figures of the tick, for plots (m, s)."""
        clear_static = separation = None
        if truth_sample.pose is not None:
            xy = np.asarray(truth_sample.pose[:2], dtype=float)
            clear_static = truth.probe.static_clearance_m(xy)
            separation = truth.probe.mover_clearance_m(xy, truth_sample.movers)
        return {
            "t_s": t, "final": False,
            "dist_goal_m": (None if goal_xy is None else
                            float(np.hypot(goal_xy[0] - odom3[0], goal_xy[1] - odom3[1]))),
            "clearance_static_m": clear_static,
            "separation_m": separation,
            "collisions": truth.collisions,
            "speed_scale": speed_scale,
            "replans": plan.plans,
            "tracks_confirmed": sum(1 for r in rows if r[6]),
            "predicted_collision_in_s": None if collision is None else collision["time_s"],
        }

    def _costmap(self, t: float) -> None:
        cm = self.costmap
        rate = self.options.costmap_rate_hz
        if self._costmap_version is not None and (
                cm.version == self._costmap_version
                or t - self._costmap_t < 1.0 / rate - 1e-9):
            return
        inflated = self.planner.field().blocked if self.planner is not None else None
        self.out.write_proto("/costmap", fm.grid_message(
            costmap_values(cm, inflated), cm.resolution_m, cm.origin_m, self.belief_frame, t,
            fm.COSTMAP_PALETTE), t)
        self._costmap_t, self._costmap_version = t, cm.version

    def _points(self, p: Perception, t: float) -> None:
        rate = self.options.points_rate_hz
        topic = POINT_TOPICS.get(p.sensor, f"/{p.sensor}/points")
        if rate <= 0 or t - self._points_t.get(topic, -math.inf) < 1.0 / rate - 1e-9:
            return
        pts = fm.decimate(np.asarray(p.obstacle_points_m).reshape(-1, 3),
                          self.options.points_max)
        self.out.write_proto(topic, fm.point_cloud(pts, self.belief_frame, t), t)
        self._points_t[topic] = t

    def _plan(self, plan: PlanState, truth: TruthRecorder, t: float) -> None:
        wp = plan.waypoints_m if plan.found else np.zeros((0, 2))
        key = (plan.found, plan.index, wp.shape, wp.tobytes())
        if key != self._plan_key:
            self.out.write_proto("/plan", fm.plan_scene(wp, plan.index, self.belief_frame, t), t)
            if self._plan_key is None or key[2:] != self._plan_key[2:]:
                self.out.write_proto("/log", fm.log_message(
                    t, "INFO", f"plan {plan.plans}: {len(wp)} waypoints" if plan.found
                    else f"no plan ({plan.failures} failures)"), t)
            self._plan_key = key
        trace = truth.trace
        if len(trace.plans) != self._plans_seen or self.ticks == 0:
            mids = np.asarray(trace.midpoints[self._midpoints_seen:], dtype=float)
            self.out.write_proto("/midpoints", fm.midpoints_scene(mids, self.belief_frame, t), t)
            self._plans_seen, self._midpoints_seen = len(trace.plans), len(trace.midpoints)

    # ------------------------------------------------------------------ the end
    def on_summary(self, summary: dict[str, Any]) -> None:
        """Write the summary as the last ``/summary`` message, close the file and, with
        ``keep: failed``, delete it when the session succeeded."""
        if self.out.closed:
            return
        t = float(summary.get("time_s", self._last_t) or self._last_t)
        # one microsecond after the last tick: readers that order by time (Foxglove,
        # mcap's log-time order) then show the final summary last, never tied with
        # the last tick's running figures
        t_end = max(t, self._last_t) + FINAL_AFTER_S
        with signals_deferred():
            self.out.write_json("/summary", {"t_s": t, "final": True, "summary": summary},
                                t_end)
            self.out.write_proto("/log", fm.log_message(
                t_end, "INFO" if summary.get("success") else "WARNING",
                f"end: {summary.get('end_reason')}, reached_goal={summary.get('reached_goal')}, "
                f"collisions={summary.get('collisions')}, time_s={t:.2f}"), t_end)
            self.close()
        self.kept = not (self.options.keep == "failed" and bool(summary.get("success")))
        if not self.kept:
            self.path.unlink(missing_ok=True)

    def close(self) -> None:
        """Finish the file (index and statistics); idempotent, safe on every exit path."""
        self.out.close()

