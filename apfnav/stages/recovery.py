"""Recovery stage: when planning fails or progress stalls, Nav2-style behaviours.

A :class:`apfnav.nav.recovery.ProgressChecker` watches the remaining path length
(no progress over ``time_allowance_s``); the
:class:`apfnav.nav.recovery.RecoveryManager` then runs, one per attempt, its
round-robin of behaviours -- clear the costmap around the robot (prior kept),
move to the nearest safe pose (backing up if it lies behind), spin in place to
re-observe, wait -- each followed by a replan, up to ``max_attempts``; after that
the session ends with ``end_reason: stuck`` naming the goal that failed, instead
of standing still until the timeout. While a behaviour runs its twist overrides
the controller's (the safety layer still comes after it).

A straight back-up (``move_to_safe`` when the robot already stands on a safe pose)
goes back far enough that the unobserved cells ahead come beyond the depth
sensor's minimum range (``nav.recovery.look_back_range_m``,
:func:`apfnav.nav.recovery.look_back_distance`): without a prior map a robot that
turned to face a wall nearer than 0.8 m cannot see it, the planner (unknown =
free) keeps routing through it, and the occlusion speed limit holds the robot
still in front of it. So when ``move_to_safe`` starts, the never-observed cells of
the sensor's sector within that range are first marked as obstacles until seen
(:meth:`apfnav.nav.costmap.Costmap.mark_unobserved_ahead`): the replan then goes
round what the robot cannot verify.
"""

from __future__ import annotations

import numpy as np

from apfnav.nav.costmap import Costmap
from apfnav.nav.costmap_planner import CostmapPlanner
from apfnav.nav.planner import polyline_length
from apfnav.nav.recovery import (
    ProgressChecker,
    RecoveryManager,
    look_back_distance,
    nearest_safe_pose,
)
from apfnav.stages.plan import PlanState
from apfnav.stages.types import Command, Tick
from apfnav.trajectory import remaining_path


class RecoveryStage:
    """``run(tick, plan, command) -> Command``; :attr:`stuck` ends the session."""

    def __init__(self, manager: RecoveryManager, progress: ProgressChecker, costmap: Costmap,
                 planner: CostmapPlanner, *, enabled: bool = True) -> None:
        self.manager = manager
        self.progress = progress
        self.costmap = costmap
        self.planner = planner
        self.enabled = enabled
        self._goal: np.ndarray | None = None
        self.events: list[dict] = []
        if manager.backup_distance_fn is None and manager.params.look_back_range_m > 0:
            manager.backup_distance_fn = self._look_back

    def _radius(self) -> float:
        return max(self.planner.params.inflation_m - self.costmap.resolution_m, 0.0)

    def _look_back(self, pose: tuple[float, float, float]) -> float:
        """Straight back-up distance (m) that brings the unobserved cells ahead into view."""
        c, P = self.costmap, self.manager.params
        radius = self._radius()
        return look_back_distance(c.observed, c.occupied, pose, c.resolution_m, c.origin_m,
                                  range_min_m=P.look_back_range_m, robot_radius_m=radius,
                                  min_distance_m=P.backup_distance_m,
                                  max_distance_m=max(P.backup_distance_m,
                                                     P.look_back_range_m))
    @staticmethod
    def safe_pose_fn(planner: CostmapPlanner, min_clearance_m: float, search_m: float):
        """``f(xy) -> (2,) | None``: the nearest pose with ``min_clearance_m`` clearance."""
        def find(xy: np.ndarray) -> np.ndarray | None:
            f = planner.field()
            c = planner.costmap
            clearance = np.asarray(f.distance, float) * c.resolution_m
            return nearest_safe_pose(clearance, xy, min_clearance_m, c.resolution_m,
                                     c.origin_m, search_m)
        return find

    @property
    def stuck(self) -> bool:
        return self.enabled and self.manager.stuck

    def run(self, tick: Tick, plan: PlanState, goal_xy: np.ndarray, command: Command
            ) -> Command:
        if not self.enabled:
            return command
        if self._goal is None or not np.allclose(self._goal, goal_xy):
            self._goal = np.asarray(goal_xy, float).copy()
            self.manager.set_goal(goal_xy)
            self.progress.reset(tick.t_s, tick.pose3)
        remaining = (polyline_length(remaining_path(tick.xy, plan.waypoints_m, plan.index))
                     if plan.found else None)
        progress_ok = self.progress.check(tick.t_s, tick.pose3, remaining)
        plan_ok = plan.found or plan.plans == 0
        before = len(self.manager.events)
        rc = self.manager.update(tick.t_s, tick.pose3, plan_ok, progress_ok)
        new = self.manager.events[before:]
        self.events.extend(e.as_dict() for e in new)
        P = self.manager.params
        if P.look_back_range_m > 0 and any(e.event == "start" and e.behaviour == "move_to_safe"
                                           for e in new):
            # what lies unverifiable in the blind range ahead is an obstacle until seen
            self.costmap.mark_unobserved_ahead(tick.pose3, P.look_back_fov_rad,
                                               P.look_back_range_m, start_m=self._radius())
        if rc is None:
            return command
        if rc.action == "clear_costmap":
            self.costmap.reset_radius(tick.xy, rc.radius_m or 1.5)
        if rc.action in ("replan", "clear_costmap"):
            plan.invalidate()
            plan.force = True
            self.progress.reset(tick.t_s, tick.pose3)
        if rc.twist is not None:
            return Command(rc.twist[0], rc.twist[1], f"recovery_{rc.behaviour}")
        if rc.action == "stuck":
            return Command(0.0, 0.0, "stuck")
        return command
