"""Localize stage: the pose the rest of the pipeline uses (odometry or AMCL).

``localization.kind``:

* ``odometry``: the tick's pose is the dead-reckoned one (pass-through);
* ``amcl``: the Kinect's frame (read here, then relayed to the sense stage so it is
  rendered once) becomes a scan (:func:`apfnav.localization.depth_to_scan`); beams
  ending on tracked movers are masked; :class:`apfnav.localization.Amcl` updates
  on its motion gate and, once converged, gives the ``map -> odom`` correction
  ``T`` (kept while the filter is not converged); every tick's
  pose is ``T * odom`` (the localized pose), which the costmap, tracker, planner
  and controller then use.

When the filter declares itself lost the stage's :class:`Relocalizer`
(:mod:`apfnav.stages.relocalize`) takes over: :attr:`LocalizeStage.lost` is True, the
session turns the robot on the spot with :meth:`LocalizeStage.steer` and stops
marking the costmap; when the filter has converged again the correction is taken,
the costmap's sensed evidence cleared and :attr:`LocalizeStage.relocalized` asks the
session for a replan.

The stage never reads ground truth. :class:`LocalizationErrors` (fed by the
session with the true pose, for the summary only) and :class:`Kidnap` (which
teleports the simulated robot, the way a test moves a real one) sit beside it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from apfnav.errors import InputError
from apfnav.localization import Amcl, LikelihoodField, depth_to_scan
from apfnav.localization.amcl import compose, relative
from apfnav.localization.scan import beams_on_movers
from apfnav.robot.camera import DepthCamera, DepthFrame
from apfnav.robot.odometry import Pose2D, wrap_angle
from apfnav.stages.relocalize import RelocalizeParams, Relocalizer
from apfnav.stages.types import Command, Tick

if TYPE_CHECKING:
    from apfnav.build import SessionParts
    from apfnav.config import ExperimentConfig
    from apfnav.nav.costmap import Costmap
    from apfnav.robot.sim_world import SimWorld
    from apfnav.stages.sense import SenseStage
    from apfnav.tracking.tracker import MultiTargetTracker


class FrameRelay(DepthCamera):
    """A camera that hands on the frame the localize stage read this tick (once)."""

    def __init__(self, camera: DepthCamera) -> None:
        self.camera = camera
        self.intrinsics = camera.intrinsics
        self.rate_hz = camera.rate_hz
        self.camera_in_base = camera.camera_in_base
        self._held: DepthFrame | None = None

    def hold(self, frame: DepthFrame | None) -> None:
        self._held = frame

    def read(self) -> DepthFrame | None:
        frame, self._held = self._held, None
        return frame

    def close(self) -> None:
        self.camera.close()


def sensor_in_base(camera_in_base: np.ndarray) -> tuple[float, float, float]:
    """``(x, y, yaw)`` of an optical frame in the base frame (yaw of its z axis)."""
    T = np.asarray(camera_in_base, dtype=float)
    return float(T[0, 3]), float(T[1, 3]), math.atan2(T[1, 2], T[0, 2])


class LocalizeStage:
    """``run(tick) -> Tick`` with the localized pose (see the module docstring).

    Parameters
    ----------
    camera : the depth camera (read here when ``amcl`` is given).
    relay : the :class:`FrameRelay` the sense stage reads instead of ``camera``.
    amcl : the started filter, or ``None`` for odometry only.
    tracker : the tracker whose confirmed tracks' beams are masked.
    scan_height, scan_range_min_m, range_max_m : the scan from depth.
    mover_margin_m : added to a track's radius for the mask (m).
    relocalizer : the lost behaviour (default: enabled with its defaults).
    costmap : the costmap whose sensed evidence is cleared after a relocalization.
    """

    def __init__(self, camera: DepthCamera | None, relay: FrameRelay | None,
                 amcl: Amcl | None, tracker: MultiTargetTracker | None = None, *,
                 scan_height: int = 10, scan_range_min_m: float = 0.45,
                 range_max_m: float = 4.0, mover_margin_m: float = 0.15,
                 relocalizer: Relocalizer | None = None,
                 costmap: Costmap | None = None) -> None:
        self.camera = camera
        self.relay = relay
        self.amcl = amcl
        self.tracker = tracker
        self.scan_height = int(scan_height)
        self.scan_range_min_m = float(scan_range_min_m)
        self.range_max_m = float(range_max_m)
        self.mover_margin_m = float(mover_margin_m)
        self.map_to_odom = np.zeros(3)
        """The current ``map -> odom`` correction ``(x_m, y_m, theta_rad)``."""
        self.odom_pose = np.zeros(3)
        """The odometry pose of the latest tick."""
        self.pose = np.zeros(3)
        """The localized pose of the latest tick."""
        self.masked_beams = 0
        self.errors = LocalizationErrors()
        self.relocalizer = relocalizer if relocalizer is not None else Relocalizer()
        self.costmap = costmap
        self.relocalized = False
        """True on the tick the robot resumed after being lost (the session replans)."""
        self._lost_seen = 0
        self._updated = False

    @property
    def kind(self) -> str:
        return "odometry" if self.amcl is None else "amcl"

    @property
    def lost(self) -> bool:
        """True while the lost behaviour runs (turning on the spot)."""
        return self.relocalizer.lost

    def steer(self, tick: Tick, command: Command) -> Command:
        """The command while lost (turn on the spot), else ``command`` unchanged."""
        return self.relocalizer.command() if self.lost else command

    def run(self, tick: Tick) -> Tick:
        odom = np.array(tick.pose3)
        self.odom_pose = odom
        self.relocalized = False
        self._updated = False
        if self.amcl is not None and self.camera is not None:
            frame = self.camera.read()
            if self.relay is not None:
                self.relay.hold(frame)
            if frame is not None:
                self._update(odom, frame)
        if self.amcl is not None:
            self._lost_behaviour(tick.t_s, odom)
        self.pose = compose(self.map_to_odom, odom)
        if self.amcl is None:
            return tick
        return dataclasses.replace(tick, pose=Pose2D(*(float(v) for v in self.pose)))

    def _update(self, odom: np.ndarray, frame: DepthFrame) -> None:
        k = frame.intrinsics
        scan = depth_to_scan(frame.depth_m, k.fx, k.cx, k.cy, scan_height=self.scan_height,
                             range_min_m=self.scan_range_min_m, range_max_m=self.range_max_m,
                             sensor_in_base=sensor_in_base(frame.camera_in_base))
        exclude = None
        if self.tracker is not None:
            movers = [t for t in self.tracker.tracks if t.confirmed]
            if movers:
                xy = np.array([t.position for t in movers])
                radii = np.array([t.radius_m + self.mover_margin_m for t in movers])
                exclude = beams_on_movers(scan, compose(self.map_to_odom, odom), xy, radii)
                self.masked_beams += int(exclude.sum())
        # a filter that is not converged (a global search after a kidnap, a wide initial
        # cloud) keeps the last correction: its estimate would jump between hypotheses
        # and write them into the costmap
        self._updated = self.amcl.update(odom, scan, exclude)
        if self._updated and self.amcl.converged and not self.lost \
                and self.amcl.lost_events == self._lost_seen:
            self.map_to_odom = self.amcl.map_to_odom(odom)

    def _lost_behaviour(self, t_s: float, odom: np.ndarray) -> None:
        amcl, rel = self.amcl, self.relocalizer
        if amcl.lost_events > self._lost_seen:
            self._lost_seen = amcl.lost_events
            if not rel.lost:
                rel.start(t_s, float(odom[2]), amcl.lost_reason)
        sure = (self._updated and rel.lost and amcl.converged
                and amcl.estimate.weight >= rel.params.min_cluster_weight)
        if rel.step(t_s, float(odom[2]), self._updated, sure):
            # the estimate of the filter's last update, carried to this tick's odometry
            ref = amcl.odom_reference
            T = amcl.map_to_odom(ref if ref is not None else odom)
            self.map_to_odom = T
            if self.costmap is not None:
                self.costmap.reset()   # evidence marked with the wrong pose; prior stays
            self.relocalized = True

    def log_fields(self) -> dict[str, Any]:
        """Extra ``log.jsonl`` fields: the odometry and the localized pose."""
        out: dict[str, Any] = {"pose_odom": [float(v) for v in self.odom_pose],
                               "pose_loc": [float(v) for v in self.pose]}
        if self.amcl is not None:
            out["loc_lost"] = self.lost
            est = self.amcl.estimate
            out["loc_cluster_weight"] = round(est.weight, 4)
            out["loc_clusters"] = est.clusters
            out["loc_particles"] = self.amcl.n_particles
            if self.lost:   # the filter's own estimate (not yet used by the robot)
                out["loc_estimate"] = [round(float(v), 4) for v in est.mean]
            if self.relocalized:
                out["loc_relocalized"] = self.relocalizer.events[-1]
        return out

    def summary(self) -> dict[str, Any]:
        """``summary.json`` fields: the error statistics and the filter's counters."""
        out: dict[str, Any] = {"localization": self.kind, **self.errors.summary()}
        if self.amcl is not None:
            out["localization_updates"] = self.amcl.updates
            out["localization_lost_events"] = self.amcl.lost_events
            out["localization_particles"] = self.amcl.n_particles
            out["localization_masked_beams"] = self.masked_beams
            out.update(self.relocalizer.summary())
        return out


def _stats(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    v = np.asarray(values)
    return {"mean": float(v.mean()), "p95": float(np.percentile(v, 95)),
            "max": float(v.max())}


class LocalizationErrors:
    """Per-tick pose errors against ground truth (for the summary; never fed back)."""

    def __init__(self) -> None:
        self.loc_m: list[float] = []
        self.loc_deg: list[float] = []
        self.odom_m: list[float] = []
        self.odom_deg: list[float] = []

    def add(self, true_pose: tuple[float, float, float] | None, odom: np.ndarray,
            loc: np.ndarray) -> None:
        if true_pose is None:
            return
        t = np.asarray(true_pose, dtype=float)
        for pose, dm, dd in ((loc, self.loc_m, self.loc_deg),
                             (odom, self.odom_m, self.odom_deg)):
            dm.append(float(math.hypot(pose[0] - t[0], pose[1] - t[1])))
            dd.append(abs(math.degrees(float(wrap_angle(pose[2] - t[2])))))

    def summary(self) -> dict[str, Any]:
        return {"localization_error_m": _stats(self.loc_m),
                "localization_error_deg": _stats(self.loc_deg),
                "odom_error_m": _stats(self.odom_m),
                "odom_error_deg": _stats(self.odom_deg)}


class Kidnap:
    """Teleport the simulated robot once at ``at_s`` to ``(x, y, yaw)`` (wheels still)."""

    def __init__(self, world: SimWorld | None, at_s: float | None,
                 pose_xyt: tuple[float, float, float]) -> None:
        self.world = world
        self.at_s = at_s
        self.pose_xyt = pose_xyt
        self.done = False

    def apply(self, t_s: float) -> bool:
        """Teleport if due; True on the tick it happened."""
        if self.done or self.at_s is None or self.world is None or t_s < self.at_s:
            return False
        import pybullet as p
        w = self.world
        pos, _ = p.getBasePositionAndOrientation(w.robot_id, physicsClientId=w.client)
        x, y, yaw = self.pose_xyt
        p.resetBasePositionAndOrientation(
            w.robot_id, [x, y, pos[2]], p.getQuaternionFromEuler([0.0, 0.0, yaw]),
            physicsClientId=w.client)
        p.resetBaseVelocity(w.robot_id, [0, 0, 0], [0, 0, 0], physicsClientId=w.client)
        self.done = True
        return True


def make_localize_stage(cfg: ExperimentConfig, parts: SessionParts, sense: SenseStage,
                        rng: np.random.Generator) -> LocalizeStage:
    """The stage of ``cfg.localization``; with ``amcl`` the sense stage is given the
    frame relay. Raises :class:`InputError` when amcl has no prior map or no camera."""
    lc = cfg.localization
    kind = lc.kind
    if lc.kidnap.at_s is not None:
        w, h = cfg.size_m
        x, y = lc.kidnap.xy_m
        if not (0.0 < x < w and 0.0 < y < h):
            raise InputError(f"localization.kidnap.xy_m: {list(lc.kidnap.xy_m)} is outside "
                             f"the map [0, {w}] x [0, {h}] m")
        col, row = parts.static_grid.world_to_cell(np.array([x, y]))
        if parts.static_grid.occupied[int(row), int(col)]:
            raise InputError(f"localization.kidnap.xy_m: {list(lc.kidnap.xy_m)} is inside "
                             f"an obstacle")
    known = parts.costmap.known
    if kind == "auto":
        kind = "amcl" if known.any() and parts.camera is not None else "odometry"
    if kind == "odometry":
        return LocalizeStage(parts.camera, None, None)
    if parts.camera is None:
        raise InputError("localization.kind: amcl needs the Kinect (robot.kinect.enabled)")
    if not known.any():
        raise InputError("localization.kind: amcl needs a prior map (world.knowledge) "
                         "with walls in it; SLAM is out of scope")
    a = lc.amcl
    if known.shape[0] * known.shape[1] < 4 or min(known.shape) * parts.costmap.resolution_m \
            < cfg.robot.kinect.range_min_m:
        raise InputError("localization.amcl: the map is too small for the scan")
    params = a.params()
    rmax = params.laser_max_range if params.laser_max_range > 0 else cfg.robot.kinect.range_max_m
    field = LikelihoodField(known, parts.costmap.resolution_m, parts.costmap.origin_m,
                            z_hit=params.z_hit, z_rand=params.z_rand,
                            sigma_hit=params.sigma_hit,
                            laser_likelihood_max_dist=params.laser_likelihood_max_dist,
                            range_max_m=rmax)
    amcl = Amcl(field, params, rng)
    start = cfg.session.start
    if a.global_localization:
        amcl.global_localization()
    else:
        x0 = np.array([start.xy_m[0] + a.initial_error_xy_m[0],
                       start.xy_m[1] + a.initial_error_xy_m[1],
                       start.yaw_rad + math.radians(a.initial_error_deg)])
        amcl.set_initial_pose(x0, [a.initial_cov_xx, a.initial_cov_yy, a.initial_cov_aa])
    relay = FrameRelay(parts.camera)
    sense.camera = relay
    r = lc.relocalize
    relocalizer = Relocalizer(RelocalizeParams(
        enabled=r.enabled, omega_rad_s=min(r.omega_rad_s, cfg.nav.max_omega_rad_s),
        min_turn_rad=r.min_turn_rad, converged_updates=r.converged_updates,
        min_cluster_weight=r.min_cluster_weight, timeout_s=r.timeout_s))
    stage = LocalizeStage(parts.camera, relay, amcl, parts.tracker,
                          scan_height=a.scan_height, scan_range_min_m=a.scan_range_min_m,
                          range_max_m=cfg.robot.kinect.range_max_m,
                          mover_margin_m=a.mover_margin_m, relocalizer=relocalizer,
                          costmap=parts.costmap)
    # until the first update the estimate is the initial pose: T = x0 * odom0^-1
    odom0 = np.array([start.xy_m[0], start.xy_m[1], start.yaw_rad])
    stage.map_to_odom = relative(amcl.pose if not a.global_localization else odom0, odom0)
    return stage
