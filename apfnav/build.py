"""Wiring: build a session's parts from a validated config.

This is the only place where the simulator (``robot``), the serial bridge
(``bridge``), navigation (``nav``) and tracking (``tracking``) meet. Each
method of :class:`SessionParts` is a thin adapter the session loop calls; the
algorithms live in their packages.
"""

from __future__ import annotations

import copy
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from apfnav.avoid import splice_path
from apfnav.errors import InputError
from apfnav.nav.avoidance import PredictedCollision, decide
from apfnav.nav.controller import APFController
from apfnav.nav.costmap import Costmap
from apfnav.nav.grid import GridMap
from apfnav.nav.lines import line_free
from apfnav.nav.planner import PlanResult
from apfnav.nav.potential import inflate
from apfnav.robot.drive import DriveBase
from apfnav.robot.odometry import Odometry
from apfnav.tracking.collision import CollisionPrediction, predict_collision
from apfnav.tracking.detect import DetectorParams, detect
from apfnav.tracking.markov import MarkovPredictor
from apfnav.tracking.tracker import MultiTargetTracker, Track

MOVING_SPEED_M_S = 0.15
"""Confirmed tracks faster than this are movers: predicted, not mapped."""


@dataclass
class SessionParts:
    """Everything a session runs on. Call :meth:`close` when done."""

    cfg: Any
    world: Any | None
    base: DriveBase
    camera: Any | None
    odometry: Odometry
    costmap: Costmap
    tracker: MultiTargetTracker
    predictor: MarkovPredictor
    controller: APFController
    planner: Any
    static_grid: GridMap
    driver_name: str
    detector_params: DetectorParams
    changes: list[dict[str, Any]] = field(default_factory=list)
    removable: dict[tuple[str, int], int] = field(default_factory=dict)
    closers: list[Callable[[], None]] = field(default_factory=list)
    _field_cache: tuple[int, float, Any] | None = None

    # ------------------------------------------------------------ lifecycle
    def close(self) -> None:
        for fn in reversed(self.closers):
            try:
                fn()
            except Exception:  # noqa: BLE001 - best effort on shutdown
                pass
        self.closers.clear()

    def apply_scheduled_changes(self, t_s: float) -> None:
        """Apply world changes whose time has come (ground truth only; the robot
        learns of them through its Kinect)."""
        while self.changes and self.changes[0]["at_s"] <= t_s + 1e-9:
            ch = self.changes.pop(0)
            if self.world is None:
                continue
            if ch["action"] == "add":
                _add_object(self.world, ch["kind"], ch["spec"])
            else:
                body = self.removable.get((ch["kind"], ch["index"]))
                if body is not None:
                    self.world.remove_body(body)

    # ------------------------------------------------------------ sensing
    def detect(self, points_world: np.ndarray, sensor_xy: np.ndarray) -> list:
        """Clusters not explained by the costmap's current static cells."""
        return detect(points_world, self.costmap.as_grid(), sensor_xy, self.detector_params)

    def moving_tracks(self, tracks: list[Track]) -> list[Track]:
        return [t for t in tracks if t.confirmed
                and float(np.hypot(*t.velocity)) > MOVING_SPEED_M_S]

    def exclude_movers(self, points_xy: np.ndarray, detections: list, tracks: list[Track]
                       ) -> np.ndarray:
        """The points to map: drop those that may belong to movers.

        Movers are predicted, not mapped: marking one leaves a trail of phantom
        obstacles, and -- since detection discounts what the costmap explains -- a
        marked mover would stop being detected at all. So the points of every
        detected cluster and of every track stay out of the map, except for tracks
        confirmed slow (static objects, mapped after ``confirm_hits`` frames) and
        for points on cells already mapped occupied (a false track on a wall must
        not erase the wall).
        """
        if len(points_xy) == 0:
            return points_xy
        cells = self.costmap.world_to_cell(points_xy)
        rows, cols = self.costmap.shape
        inside = ((cells[:, 0] >= 0) & (cells[:, 0] < cols) & (cells[:, 1] >= 0)
                  & (cells[:, 1] < rows))
        mapped = np.zeros(len(points_xy), dtype=bool)
        mapped[inside] = self.costmap.occupied[cells[inside, 1], cells[inside, 0]]
        static = [t for t in tracks
                  if t.confirmed and float(np.hypot(*t.velocity)) <= MOVING_SPEED_M_S]
        discs = [(t.position, max(t.radius_m, 0.2) + 0.15) for t in tracks if t not in static]
        for d in detections:
            c = np.asarray(d.centroid_m)
            if any(float(np.hypot(*(c - t.position))) < 0.3 for t in static):
                continue
            discs.append((c, 0.5 * float(np.hypot(*d.extent_m)) + 0.15))
        keep = np.ones(len(points_xy), dtype=bool)
        for centre, r in discs:
            keep &= (np.hypot(*(points_xy - centre).T) > r) | mapped
        return points_xy[keep]

    @property
    def depth_stride(self) -> int:
        """Pixel decimation of the point cloud (``robot.kinect.stride``)."""
        return self.cfg.robot.kinect.effective_stride

    def obstacle_points_near(self, xy: np.ndarray) -> np.ndarray:
        """(M, 2) occupied costmap cells within the controller's reach (m): the
        repulsive points of the local APF."""
        reach = self.cfg.nav.controller.influence_m + self.cfg.robot.radius_m + 0.1
        return self.costmap.obstacle_points_near(xy, reach)

    def observable(self, pose: Any):
        """Predicate on a world point (2,): could the Kinect see a mover there now?

        Inside the horizontal field of view by a body radius and inside the valid
        range with a margin (the Kinect reads 0 closer than ``range_min_m``: a mover
        right next to the robot is invisible, not gone).
        """
        k = self.cfg.robot.kinect
        half = math.radians(k.hfov_deg) / 2.0
        x, y, th = pose.x_m, pose.y_m, pose.theta_rad

        def visible(xy: np.ndarray) -> bool:
            dx, dy = float(xy[0]) - x, float(xy[1]) - y
            d = math.hypot(dx, dy)
            if not (k.range_min_m + 0.3 <= d <= k.range_max_m - 0.3):
                return False
            bearing = math.atan2(dy, dx) - th
            bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
            return abs(bearing) <= half - math.atan2(0.3, d)

        return visible

    def track_cleanup(self) -> None:
        """Forget the Markov counts of deleted tracks (the global model keeps them)."""
        for t in self.tracker.deleted:
            self.predictor.forget(t.id)

    # ------------------------------------------------------------ prediction
    def predict_collision(self, times_s: np.ndarray, traj_xy: np.ndarray,
                          tracks: list[Track]) -> CollisionPrediction | None:
        p = self.cfg.tracking.prediction
        return predict_collision(times_s, traj_xy, self.cfg.robot.radius_m, tracks,
                                 self.predictor, threshold=p.collision_probability,
                                 horizon_s=p.horizon_s)

    def avoid(self, prediction: CollisionPrediction, path_ahead: np.ndarray, cruise_m_s: float,
              tracks: list[Track]):
        """:func:`apfnav.nav.avoidance.decide` for a prediction.

        Returns (decision, conflict radius R in m)."""
        track = next((t for t in tracks if t.id == prediction.track_id), None)
        pc = PredictedCollision(
            time_s=float(prediction.time_s), point_m=tuple(map(float, prediction.point_m)),
            mover_radius_m=float(track.radius_m) if track is not None else 0.25,
            mover_velocity_m_s=(tuple(map(float, track.velocity)) if track is not None
                                else (0.0, 0.0)),
            probability=float(prediction.probability))
        params = self.cfg.avoidance_params()
        d = decide(pc, path_ahead, max(cruise_m_s, 1e-3), params, self.costmap.as_grid())
        R = params.robot_radius_m + pc.mover_radius_m + params.clearance_m
        return d, R

    def local_replan(self, window: Any, path_ahead: np.ndarray) -> np.ndarray | None:
        """Midpoints on the sub-map ``window`` between the path's entry and exit points,
        with the mover's corridor blocked; the new path (robot first) or ``None``."""
        if window is None or window.entry_m is None or window.exit_m is None:
            return None
        shape = self.costmap.shape
        corridor = np.zeros(shape, dtype=bool)
        cells = np.asarray(window.blocked_cells, dtype=int).reshape(-1, 2)
        if len(cells):
            corridor[cells[:, 1], cells[:, 0]] = True
        f = self._field(self.cfg.inflation_m, corridor)
        allowed = window.mask(shape)
        a = _nearest_free(f.blocked, tuple(self.costmap.world_to_cell(np.array(window.entry_m))),
                          max_r=6)
        b = _nearest_free(f.blocked, tuple(self.costmap.world_to_cell(np.array(window.exit_m))),
                          max_r=6)
        if a is None or b is None or not (allowed[a[1], a[0]] and allowed[b[1], b[0]]):
            return None
        res = self.planner.plan(self.costmap.as_grid(), a, b, field=f, allowed=allowed)
        if not res.found:
            return None
        return splice_path(path_ahead, window, res.waypoints_m)

    # ------------------------------------------------------------ planning
    def _field(self, inflation_m: float, blocked: np.ndarray | None = None):
        """Inflated costmap (cached per costmap version while nothing extra is blocked)."""
        radius_cells = inflation_m / self.costmap.resolution_m
        key_ok = blocked is None or not blocked.any()
        if (key_ok and self._field_cache is not None
                and self._field_cache[0] == self.costmap.version
                and self._field_cache[1] == radius_cells):
            return self._field_cache[2]
        occ = self.costmap.occupied if key_ok else (self.costmap.occupied | blocked)
        f = inflate(occ, radius_cells)
        if key_ok:
            self._field_cache = (self.costmap.version, radius_cells, f)
        return f

    def path_blocked(self, waypoints_m: np.ndarray, index: int, xy: np.ndarray,
                     inflation_m: float) -> bool:
        """Does the rest of the path, from the robot on, cross a blocked cell of the
        current inflated costmap? The robot's own cell counts from the nearest free
        cell (it may stand within the inflation margin beside a wall)."""
        f = self._field(inflation_m)
        here = _nearest_free(f.blocked, tuple(self.costmap.world_to_cell(xy)))
        if here is None:
            return True
        cells = self.costmap.world_to_cell(np.asarray(waypoints_m[max(index, 1):]))
        rows, cols = self.costmap.shape
        cells[:, 0] = np.clip(cells[:, 0], 0, cols - 1)
        cells[:, 1] = np.clip(cells[:, 1], 0, rows - 1)
        chain = [here, *map(tuple, cells)]
        return any(not line_free(f.blocked, a, b) for a, b in zip(chain[:-1], chain[1:],
                                                                   strict=False))

    def plan(self, xy: np.ndarray, goal_xy: np.ndarray, inflation_m: float) -> PlanResult:
        """Global plan on the inflated costmap from the robot to the goal.

        When the robot (or the goal) stands in an inflated cell -- close to a wall,
        within the inflation margin -- the plan starts from the nearest free cell
        and the robot's own position is prepended.
        """
        f = self._field(inflation_m)
        grid = self.costmap.as_grid()
        start = _nearest_free(f.blocked, tuple(self.costmap.world_to_cell(xy)))
        goal = _nearest_free(f.blocked, tuple(self.costmap.world_to_cell(goal_xy)))
        if start is None or goal is None:
            return PlanResult(False, np.zeros((0, 2)), None, math.inf, 0.0, 0.0,
                              planner=self.planner.name, reason="start or goal enclosed")
        res = self._anytime_plan(grid, start, goal, f)
        if res.found:
            wp = np.asarray(res.waypoints_m, dtype=float)
            wp[0] = xy
            wp[-1] = goal_xy
            res.waypoints_m = wp
        return res

    def _anytime_plan(self, grid: GridMap, start: tuple[int, int], goal: tuple[int, int],
                      f: Any) -> PlanResult:
        """Plan within ``nav.plan_budget_ms`` of wall time.

        With an anytime planner (``iter_plan``), once the budget is spent the latest
        partial refinement is returned (``complete=False``) if its first leg is
        collision-free -- a direction to start moving in; the caller finishes the
        plan on its next tick. Otherwise the planner runs to completion.
        """
        if not hasattr(self.planner, "iter_plan"):
            return self.planner.plan(grid, start, goal, field=f)
        budget_s = self.cfg.nav.plan_budget_ms * 1e-3
        t0 = time.perf_counter()
        result = None
        for result in self.planner.iter_plan(grid, start, goal, field=f):
            if result.complete:
                return result
            wp = np.asarray(result.waypoints)
            if (time.perf_counter() - t0 > budget_s and len(wp) >= 2
                    and line_free(f.blocked, tuple(map(int, wp[0])), tuple(map(int, wp[1])))):
                result.found = True
                return result
        return result

    # ------------------------------------------------------------ stats
    def tracking_stats(self) -> dict[str, Any]:
        """Tracker and predictor counters for ``summary.json``."""
        counts = self.predictor.counts()
        return {"tracks_created": self.tracker.tracks_created,
                "tracks_confirmed_at_end": len(self.tracker.confirmed_tracks),
                "markov_transitions_learned": float(counts.sum()),
                "markov_cells_visited": int(np.count_nonzero(counts.sum(axis=2))),
                "kinect_frames": getattr(self.camera, "frames", None)}


# ---------------------------------------------------------------- helpers

def _nearest_free(blocked: np.ndarray, cell: tuple[int, int], max_r: int = 12
                  ) -> tuple[int, int] | None:
    rows, cols = blocked.shape
    c, r = int(np.clip(cell[0], 0, cols - 1)), int(np.clip(cell[1], 0, rows - 1))
    if not blocked[r, c]:
        return (c, r)
    r0, r1 = max(r - max_r, 0), min(r + max_r + 1, rows)
    c0, c1 = max(c - max_r, 0), min(c + max_r + 1, cols)
    rr, cc = np.nonzero(~blocked[r0:r1, c0:c1])
    if len(rr) == 0:
        return None
    d2 = (rr + r0 - r) ** 2 + (cc + c0 - c) ** 2
    k = int(np.argmin(d2))
    return (int(cc[k] + c0), int(rr[k] + r0))


def _add_object(world: Any, kind: str, spec: dict[str, Any]) -> int:
    """Add a world_spec item (wall, box or cylinder) to a running world; its body id."""
    if kind == "wall":
        a, b = np.asarray(spec["start_m"], float), np.asarray(spec["end_m"], float)
        t = float(spec.get("thickness_m", 0.1))
        length = float(np.hypot(*(b - a)))
        yaw = math.atan2(b[1] - a[1], b[0] - a[0])
        return world.add_box(0.5 * (a + b), (length + t, t, float(spec.get("height_m", 1.0))),
                             yaw)
    if kind == "box":
        return world.add_box(spec["center_m"], spec["size_m"], spec.get("yaw_rad", 0.0))
    if kind == "cylinder":
        return world.add_cylinder(spec["center_m"], spec["radius_m"], spec.get("height_m", 1.0))
    raise ValueError(f"unknown object kind {kind!r}")


_KIND_KEY = {"wall": "walls", "box": "boxes", "cylinder": "cylinders"}


def progress_bar(total_s: float, enabled: bool = True):
    """A tqdm bar over simulated seconds with rtf and distance to goal."""
    from tqdm import tqdm

    class _Bar:
        def __init__(self) -> None:
            self.bar = tqdm(total=round(total_s, 1), unit="sim s", file=sys.stderr,
                            disable=not enabled, dynamic_ncols=True,
                            bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} sim s {postfix}")
            self._last = 0.0

        def update_to(self, t: float, rtf: float, dist_m: float) -> None:
            if t - self._last >= 0.5 or t >= total_s:
                self.bar.update(round(min(t, total_s) - self.bar.n, 1))
                self.bar.set_postfix_str(f"rtf {rtf:.2f}, goal {dist_m:.2f} m", refresh=False)
                self._last = t

        def close(self) -> None:
            self.bar.close()

    return _Bar()


def build_session_parts(cfg: Any, rng: np.random.Generator, *, gui: bool = False
                        ) -> SessionParts:
    """Build the world, drive base, camera and the nav / tracking pipeline."""
    from apfnav.robot.kinect import KinectModel
    from apfnav.robot.sim_base import SimDriveBase
    from apfnav.robot.sim_kinect import SimKinect
    from apfnav.robot.sim_world import SimWorld

    closers: list[Callable[[], None]] = []
    changes = cfg.scheduled_changes()
    spec = copy.deepcopy(cfg.world_spec())
    # Objects that a scheduled change removes are added after the world is built,
    # so that their body ids are known.
    to_remove = sorted({(c["kind"], c["index"]) for c in changes if c["action"] == "remove"})
    later: list[tuple[str, int, dict]] = []
    for kind, index in sorted(to_remove, key=lambda k: -k[1]):
        item = spec[_KIND_KEY[kind]].pop(index)
        later.append((kind, index, item))
    urdf = str(cfg.resolve_path(cfg.robot.urdf)) if cfg.robot.urdf else None
    # PyBullet's EGL plugin only sees bodies created after it loads
    egl = cfg.robot.kinect.enabled and cfg.robot.kinect.renderer in ("egl", "raster")
    world = SimWorld(spec, rng=rng, gui=gui or cfg.driver.sim.gui, urdf_path=urdf, egl=egl)
    closers.append(world.close)
    removable = {(kind, index): _add_object(world, kind, item) for kind, index, item in later}
    try:
        wheel = cfg.robot.wheel.params()
        rate = cfg.session.control_rate_hz
        sim_base = SimDriveBase(world, wheel, control_rate_hz=rate,
                                slip_noise_std=cfg.robot.wheel.slip_noise)
        base: DriveBase = sim_base
        driver_name = "sim"
        if cfg.driver.kind == "serial":
            base, driver_name = _serial_base(cfg, sim_base, closers)
        camera = None
        k = cfg.robot.kinect
        if k.enabled:
            model = KinectModel(range_min_m=k.range_min_m, range_max_m=k.range_max_m,
                                lateral_px=0.8 if k.noise else 0.0, axial_noise=k.noise)
            camera = SimKinect(world, k.width, k.height, k.rate_hz, k.hfov_deg, k.vfov_deg,
                               model=model, renderer=k.renderer)
        start = cfg.session.start
        odom = Odometry(wheel, alphas=cfg.robot.odometry.alphas,
                        x0=(start.xy_m[0], start.xy_m[1], start.yaw_rad))
        static = cfg.static_grid()
        costmap = cfg.make_costmap(cfg.known_grid(rng))
        tracker = MultiTargetTracker(cfg.tracker_params())
        predictor = MarkovPredictor(**cfg.predictor_kwargs())
        detector_params = cfg.detector_params()
        controller = APFController(cfg.controller_params())
        planner = _planner(cfg)
    except BaseException:
        # a part that fails to build (bad port, bad parameter) releases the ones built
        for fn in reversed(closers):
            fn()
        raise
    return SessionParts(cfg=cfg, world=world, base=base, camera=camera, odometry=odom,
                        costmap=costmap, tracker=tracker, predictor=predictor,
                        controller=controller, planner=planner, static_grid=static,
                        driver_name=driver_name, detector_params=detector_params,
                        changes=changes, removable=removable, closers=closers)


def _planner(cfg: Any):
    name = cfg.nav.planner
    if name == "midpoint":
        from apfnav.nav.midpoint import MidpointPlanner
        return MidpointPlanner(g=cfg.nav.g, gamma=cfg.nav.gamma)
    if name == "astar":
        from apfnav.nav.astar import AStarPlanner
        return AStarPlanner()
    from apfnav.nav.apf import ClassicAPFPlanner
    return ClassicAPFPlanner()


def _serial_base(cfg: Any, sim_base: DriveBase, closers: list) -> tuple[DriveBase, str]:
    """The serial drive base; with ``virtual_base`` the simulated base is served on a
    pty by a thread of this process (hardware in the loop without hardware)."""
    from apfnav.bridge.serial_base import SerialDriveBase

    s = cfg.driver.serial
    url = s.port
    if s.virtual_base:
        from apfnav.bridge.virtual_base import VirtualBase, open_link
        if not s.lockstep:
            # the device thread would step the PyBullet client while the session's
            # Kinect renders from it; PyBullet clients are not thread-safe
            raise InputError("driver.serial.lockstep: an in-process virtual base "
                             "(virtual_base: true) needs lockstep: true; serve a "
                             "real-time base with 'apfnav virtual-base' in another process")
        vb = VirtualBase(sim_base, open_link("pty"), lockstep=s.lockstep,
                         watchdog_timeout_s=s.command_timeout_s).start()
        closers.append(vb.close)
        url = vb.url
    if not url:
        raise InputError("driver.serial.port: no port given (and virtual_base is false)")
    base = SerialDriveBase(url, wheel=cfg.robot.wheel.params(),
                           control_rate_hz=cfg.session.control_rate_hz, baud=s.baud,
                           lockstep=s.lockstep, link_timeout_s=s.link_timeout_s,
                           watchdog_timeout_s=s.command_timeout_s,
                           read_timeout_s=s.read_timeout_s)
    closers.append(base.close)
    return base, f"serial:{'virtual' if s.virtual_base else url}"
