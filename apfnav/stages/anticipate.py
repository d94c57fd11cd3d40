"""Anticipate stage: slow down where an unseen walker could appear.

On each frame the depth points give a per-column scan (as depthimage_to_laserscan),
the cells observed free this frame (:func:`apfnav.nav.visibility.visible_free_mask`),
and the phantom-walker set P -- the free cells an unseen walker at the configured
top human speed could occupy now (:class:`apfnav.nav.anticipation.PhantomWalkers`,
grown geodesically around the mapped obstacles, cleared where seen). Each tick the
speed along the path ahead is limited so the robot can stop before the first
point where a phantom could step into its swept disc, with a stricter margin
where the path crosses a lane the predictor has learned walkers use
(:func:`apfnav.nav.anticipation.occlusion_speed_limit`). The limit acts as a cap
on the speed scale the controller gets. docs/tracking.md states every rule and
its parameters.

Look before crossing (:mod:`apfnav.nav.looking`): where unseen space outside the
camera's view comes near the path ahead (a doorway, a corner, an open flank),
:meth:`AnticipateStage.look` stops the robot and turns the camera to it before
going on, unless avoidance is busy with a walker it sees. Flank looks
(:mod:`apfnav.nav.flank`) do the same for open unseen floor from which a walker
could reach the path, the blind flanks of the narrow view, unless a walker that
is not judged static is in view.
"""

from __future__ import annotations

import math

import numpy as np

from apfnav.nav.anticipation import (
    AnticipationParams,
    PhantomWalkers,
    disc_on_lane,
    occlusion_speed_limit,
)
from apfnav.nav.costmap import Costmap
from apfnav.nav.flank import FlankParams, find_flank_target
from apfnav.nav.following import FollowParams, following_speed_limit
from apfnav.nav.looking import LookBehaviour, LookParams, LookTarget, find_look_target
from apfnav.nav.visibility import column_ranges, visible_free_mask
from apfnav.stages.plan import PlanState
from apfnav.stages.types import Command, Perception, Tick
from apfnav.trajectory import remaining_path

_FLANK_PERIOD_S = 0.2
"""Period of the flank hazard search (s)."""
_BLOCKED_M_S = 0.05
"""An occlusion limit at or below this (m/s) holds the robot: the flank looks then turn
the camera to its touching point when it is out of view."""


def clip_path(path_m: np.ndarray, length_m: float) -> np.ndarray:
    """The first ``length_m`` of a (K, 2) polyline (m)."""
    path = np.asarray(path_m, float).reshape(-1, 2)
    out = [path[0]]
    left = float(length_m)
    for a, b in zip(path[:-1], path[1:], strict=True):
        seg = float(np.hypot(*(b - a)))
        if seg >= left:
            out.append(a + (b - a) * (left / seg if seg > 0 else 0.0))
            break
        out.append(b)
        left -= seg
    return np.asarray(out)


class FlowOnGrid:
    """The predictor's learned walker flow resampled onto the costmap grid, normalised
    to [0, 1] by its maximum: ``flow()`` -> (rows, cols) float (zeros before any
    learning, and for predictors that do not learn)."""

    def __init__(self, predictor, costmap: Costmap) -> None:
        self.predictor = predictor
        fg = predictor.flow_grid()
        grid = costmap.as_grid()
        rr, cc = np.mgrid[0:grid.rows, 0:grid.cols]
        xy = grid.cell_to_world(np.stack([cc, rr], axis=-1).astype(float))
        rows, cols = fg.shape
        fc = np.floor((xy[..., 0] - fg.origin_m[0]) / fg.cell_m).astype(np.int64)
        fr = rows - 1 - np.floor((xy[..., 1] - fg.origin_m[1]) / fg.cell_m).astype(np.int64)
        self._inside = (fc >= 0) & (fc < cols) & (fr >= 0) & (fr < rows)
        self._idx = np.where(self._inside, fr * cols + fc, 0)
        self.shape = grid.shape

    def __call__(self) -> np.ndarray | None:
        traffic = np.asarray(self.predictor.flow_grid().traffic, float)
        top = float(traffic.max()) if traffic.size else 0.0
        if top <= 0:
            return None
        out = traffic.ravel()[self._idx] / top
        out[~self._inside] = 0.0
        return out


class AnticipateStage:
    """``observe(tick, perception)`` on frames; ``run(tick, plan) -> speed limit (m/s)``;
    ``look(tick, command, busy) -> Command`` (the look-before-crossing override)."""

    def __init__(self, costmap: Costmap, params: AnticipationParams, *, hfov_deg: float,
                 range_min_m: float, range_max_m: float, n_columns: int, lookahead_m: float,
                 robot_radius_m: float, blind_rays_clear: bool = True,
                 enabled: bool = True, flow=None, look: LookParams | None = None,
                 behind_rule: bool = True, flank: FlankParams | None = None,
                 follow: FollowParams | None = None) -> None:
        self.costmap = costmap
        self.params = params
        self.hfov_rad = math.radians(hfov_deg)
        self.range_min_m = range_min_m
        self.range_max_m = range_max_m
        self.n_columns = int(n_columns)
        self.lookahead_m = lookahead_m
        self.robot_radius_m = robot_radius_m
        self.blind_rays_clear = blind_rays_clear
        self.enabled = enabled
        self.flow = flow
        """Callable -> (rows, cols) learned walker flow on the costmap grid, or None."""
        self.phantoms = PhantomWalkers(costmap.shape, costmap.resolution_m, params,
                                       origin_m=tuple(costmap.origin_m))
        self.behind_rule = behind_rule
        self.looker = LookBehaviour(look) if look is not None else None
        self.flank = flank if look is not None else None
        self.flank_looker = (LookBehaviour(flank.look_params(look), self.looker.stats)
                             if self.flank is not None else None)
        """The flank looks: their own gates, the door looks' turn and counters."""
        self.target: LookTarget | None = None
        self.flank_target: LookTarget | None = None
        self._flank_t_s = -math.inf
        self._travel: np.ndarray | None = None
        self.limits = 0
        """Ticks on which the occlusion limit was below the cruise speed."""
        self.follow = follow
        """Keep walkers ahead measurable (:mod:`apfnav.nav.following`), or ``None``."""
        self.follow_limits = 0
        """Ticks on which the following limit was the binding one."""
        self.in_lane = False
        """The robot's disc touched a learned walker lane on the last :meth:`run`."""
        self.last = None

    def observe(self, tick: Tick, perception: Perception) -> None:
        if not self.enabled:
            return
        yaw = tick.pose.theta_rad
        bearings, ranges = column_ranges(perception.obstacle_points_m[:, :2],
                                         tuple(perception.sensor_xy_m), yaw, self.hfov_rad,
                                         self.n_columns)
        # the floor seen beyond the blind range in a column: nothing stands in front of it
        _, floor_r = column_ranges(perception.floor_xy_m, tuple(perception.sensor_xy_m), yaw,
                                   self.hfov_rad, self.n_columns)
        c = self.costmap
        visible = visible_free_mask(c.shape, c.resolution_m, c.origin_m,
                                    tuple(perception.sensor_xy_m), yaw, bearings, ranges,
                                    self.range_min_m, self.range_max_m, self.hfov_rad,
                                    blind_rays_clear=self.blind_rays_clear,
                                    blind_clear=np.isfinite(floor_r)
                                    & (floor_r >= self.range_min_m))
        behind = ((tick.xy, self._travel) if self.behind_rule and self._travel is not None
                  else None)
        self.phantoms.update(perception.t_s, visible, c.occupied, behind)

    def run(self, tick: Tick, plan: PlanState, cruise_m_s: float, walkers=()) -> float:
        """The speed limit (m/s) on the path ahead; ``inf`` when off or without a plan.

        ``walkers``: the confirmed tracks that are not judged static (for the
        following limit, :mod:`apfnav.nav.following`)."""
        self.target = None
        if not self.enabled or not plan.found or self.phantoms.P is None:
            return math.inf
        path = clip_path(remaining_path(tick.xy, plan.waypoints_m, plan.index),
                         self.lookahead_m)
        self._travel = self._direction(path)
        follow = math.inf
        if self.follow is not None and len(walkers):
            follow = following_speed_limit(
                tick.xy, self._travel, np.array([t.position for t in walkers], float),
                np.array([t.velocity for t in walkers], float), self.robot_radius_m,
                self.params.walker_radius_m, self.follow)
        R = self.robot_radius_m + self.params.walker_radius_m
        self.target = None
        unseen = (self.phantoms.stale(tick.t_s, self.params.look_unseen_s)
                  if self.looker is not None else None)
        if self.looker is not None:
            self.target = find_look_target(path, unseen, self.costmap.as_grid(),
                                           tick.xy, tick.pose.theta_rad, self.hfov_rad, R,
                                           self.looker.params,
                                           obstacles=self.costmap.occupied,
                                           travel_dir=self._travel)
        if self.flank is not None and tick.t_s - self._flank_t_s >= _FLANK_PERIOD_S:
            # at a few hertz: P changes on depth frames only
            self._flank_t_s = tick.t_s
            self.flank_target = find_flank_target(
                path, unseen, self.costmap.as_grid(), tick.xy, tick.pose.theta_rad,
                self.hfov_rad, R, self.looker.params.ignore_m, self.flank,
                obstacles=self.costmap.occupied, travel_dir=self._travel)
        flow = self.flow() if self.flow is not None else None
        self.in_lane = (self.looker is not None and self.looker.params.lane_hold
                        and disc_on_lane(flow, self.costmap.as_grid(), tick.xy, R,
                                         self.params.lane.threshold))
        lim = occlusion_speed_limit(path, self.phantoms.P, self.costmap.as_grid(),
                                    self.robot_radius_m, self.params.walker_radius_m,
                                    self.params, flow=flow)
        self.last = lim
        if (self.flank is not None and lim.v_max_m_s <= _BLOCKED_M_S
                and lim.point_m is not None):
            # held by unseen space on the path: look at it if the camera does not
            d = np.asarray(lim.point_m) - tick.xy
            b = math.atan2(d[1], d[0])
            if abs(math.remainder(b - tick.pose.theta_rad, math.tau)) > self.hfov_rad / 2.0:
                self.flank_target = LookTarget(tuple(lim.point_m), lim.distance_m, b)
        if lim.v_max_m_s < cruise_m_s:
            self.limits += 1
        if follow < min(lim.v_max_m_s, cruise_m_s):
            self.follow_limits += 1
        return float(min(lim.v_max_m_s, follow))

    @staticmethod
    def _direction(path: np.ndarray) -> np.ndarray | None:
        """Unit direction of travel: towards the path point 0.5 m ahead (or its end)."""
        if len(path) < 2:
            return None
        end = clip_path(path, 0.5)[-1]
        d = end - path[0]
        n = float(np.hypot(*d))
        return d / n if n > 1e-6 else None

    def walker_near(self, tick: Tick, tracks) -> bool:
        """One of ``tracks`` (the session passes every track that is not judged static:
        tentative, young or moving) within ``look.busy_track_m`` of the robot: keep the
        camera on what may be a walker rather than look away."""
        if self.looker is None:
            return False
        r = self.looker.params.busy_track_m
        return any(float(np.hypot(*(np.asarray(t.position) - tick.xy))) <= r for t in tracks)

    def walker_in_view(self, tick: Tick, tracks) -> bool:
        """One of ``tracks`` within ``look.busy_track_m`` and inside the camera's view:
        looking away would lose it."""
        if self.looker is None:
            return False
        r = self.looker.params.busy_track_m
        for t in tracks:
            d = np.asarray(t.position, float) - tick.xy
            if float(np.hypot(*d)) > r:
                continue
            rel = math.atan2(d[1], d[0]) - tick.pose.theta_rad
            if abs(math.remainder(rel, math.tau)) <= self.hfov_rad / 2.0:
                return True
        return False

    def look(self, tick: Tick, command: Command, busy: bool,
             busy_flank: bool | None = None) -> Command:
        """The look override of ``command`` (unchanged when no look runs): the door looks
        first, then the flank looks. ``busy`` holds the door looks, ``busy_flank``
        (default ``busy``) the flank looks; standing in a learned lane holds both
        (rule 5 of :mod:`apfnav.nav.looking`)."""
        if not self.enabled or self.looker is None:
            return command
        if self.in_lane:
            if (self.target is not None or self.flank_target is not None
                    or self.looker.active
                    or (self.flank_looker is not None and self.flank_looker.active)):
                self.looker.stats.lane_holds += 1
            busy, busy_flank = True, True
        t, xy, yaw = tick.t_s, tick.xy, tick.pose.theta_rad
        fl = self.flank_looker
        twist = None
        if fl is None or not fl.active:
            twist = self.looker.update(t, xy, yaw, self.target, busy=busy)
        if twist is None and fl is not None and not self.looker.active:
            twist = fl.update(t, xy, yaw, self.flank_target,
                              busy=busy if busy_flank is None else busy_flank)
            if twist is not None and self.flank.drive_m_s > 0 and self._travel is not None:
                along = math.cos(yaw) * self._travel[0] + math.sin(yaw) * self._travel[1]
                twist = (self.flank.drive_m_s * max(along, 0.0), twist[1])
        if twist is None:
            return command
        return Command(twist[0], twist[1], "look")
