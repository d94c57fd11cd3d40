"""Plan stage: global replanning on its triggers.

Triggers (``nav.replan`` and ``nav.replan_rate_hz``):

* no plan yet, or the last one failed: plan, retrying at most every
  ``MIN_REPLAN_S``;
* ``on_blocked``: the costmap changed and the rest of the path now crosses a
  blocked cell -> a *forced* replan (the new path is taken whatever its length);
* ``on_map_change``: the costmap's occupied set changed -> replan; the new path
  replaces a still-free one only when it is shorter by the hysteresis factor (a
  door that opened gives a shorter way);
* the periodic rate (0 = triggers only), with the same hysteresis.

Map triggers are checked at most every ``MIN_REPLAN_S``. While avoidance holds a
locally replanned path, only ``on_blocked`` may replace it. A plan made for another
goal is no plan. Anytime partial plans (the midpoint planner
past its budget) are followed and finished on the next tick.

Without a prior map (nothing known), the never-observed cells within
``blind_range_m`` of the robot (the depth sensor's minimum range: the session passes
``robot.kinect.range_min_m``, Kinect v1 0.8 m; beyond twice the inflation radius, so
the robot's own cell stays free) are blocked for each plan
(:meth:`apfnav.nav.costmap.Costmap.blind_unobserved`): the sensor cannot see them
from here, so "unknown = free" would send the robot into a wall beside it that it
will never see (a corridor 1.2 m wide is mostly within 0.8 m of the robot).
Cells ahead are observed as soon as rays cross them to farther returns; what stays
unobserved nearby is what something blocks from view. When no path avoids them
(before the first frame, say) the plan ignores them. A plan that honoured the ring
is replaced (trigger ``blind``, forced) once the rest of it crosses the ring as the
robot moves or turns.

The first complete plan made for each goal is appended to ``PlanState.tour_m``: the
planned tour, whose angle over length (:meth:`PlanState.planned_angle_over_length`)
is the reference the driven path's smoothness is judged against (issue 14: at most
1.5 times it).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from apfnav.nav.costmap import Costmap
from apfnav.nav.costmap_planner import CostmapPlanner
from apfnav.nav.planner import polyline_length
from apfnav.plots import SessionTrace
from apfnav.trajectory import remaining_path

MIN_REPLAN_S = 0.2
"""Shortest interval between two global plans triggered by the map or a failure (s)."""
BLIND_RANGE_M = 0.8
"""Default ``blind_range_m``: Kinect v1's minimum range (m)."""
HYSTERESIS = 0.9
"""A non-forced replan must be this much shorter than the rest of the current path."""


@dataclass
class PlanState:
    """The current global plan and the planning counters (one owner: the plan stage;
    avoidance may splice a local piece into ``waypoints_m``)."""

    waypoints_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    index: int = 1
    """Next waypoint to reach."""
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
    goal_xy_m: np.ndarray | None = None
    """The goal the current plan was made for."""
    triggers: dict[str, int] = field(default_factory=dict)
    """Replans by trigger: initial, retry, blocked, map_change, blind, periodic,
    provisional."""
    tour_m: list[np.ndarray] = field(default_factory=list)
    """The first complete plan for each goal, in order ((K, 2) m each)."""
    _tour_goal: np.ndarray | None = None

    def planned_angle_over_length(self) -> float | None:
        """Angle over length (rad/m) of the planned tour: the first complete plan of
        every goal joined end to end (turns at the joins count), segment headings
        (:func:`apfnav.nav.metrics.angle_over_length_rad_m`); ``None`` before any plan."""
        from apfnav.nav.metrics import angle_over_length_rad_m
        if not self.tour_m:
            return None
        return angle_over_length_rad_m(np.vstack(self.tour_m))

    def invalidate(self) -> None:
        """Forget the plan (new goal, bumper contact): plan again on the next tick."""
        self.found = False
        self.last_plan_t = -math.inf


@dataclass(frozen=True)
class ReplanPolicy:
    """``nav.replan`` flags and ``nav.replan_rate_hz`` (0 = triggers only)."""

    on_blocked: bool = True
    on_map_change: bool = True
    rate_hz: float = 1.0


def _leaves_through(blocked: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> bool:
    """The first leg from the robot's cell ``a`` to ``b``: blocked cells after the
    robot has left the blocked patch it may stand in count."""
    from apfnav.nav.lines import supercover
    cells = supercover(a, b)
    inside = True
    for c, r in cells:
        if not blocked[r, c]:
            inside = False
        elif not inside:
            return True
    return False


class PlanStage:
    """``run(t_s, xy, goal_xy, holding_local_plan) -> PlanState``."""

    def __init__(self, planner: CostmapPlanner, costmap: Costmap, policy: ReplanPolicy,
                 trace: SessionTrace | None = None, *,
                 blind_range_m: float = BLIND_RANGE_M) -> None:
        self.blind_range_m = float(blind_range_m)
        """Without a prior map, never-observed cells this near are blocked (0 = off)."""
        self._blind_check = False
        """The current plan honoured the blind ring: replan (trigger ``blind``) when the
        rest of it crosses the ring as the robot moves."""
        self.planner = planner
        self.costmap = costmap
        self.policy = policy
        self.trace = trace
        self.state = PlanState()

    def trigger(self, t_s: float, xy: np.ndarray, holding_local_plan: bool) -> str | None:
        """The reason to replan now, or ``None`` (see the module docstring)."""
        plan, pol = self.state, self.policy
        if not plan.found:
            if plan.plans == 0:
                return "initial"
            return "retry" if t_s - plan.last_plan_t >= MIN_REPLAN_S else None
        if ((pol.on_blocked or pol.on_map_change)
                and self.costmap.version != plan.costmap_version
                and t_s - plan.last_plan_t >= MIN_REPLAN_S):
            plan.costmap_version = self.costmap.version
            if pol.on_blocked and self.planner.path_blocked(plan.waypoints_m, plan.index, xy):
                plan.force = True
                return "blocked"
            if pol.on_map_change and not holding_local_plan:
                return "map_change"
        if holding_local_plan:
            return None
        if (self._blind_check and t_s - plan.last_plan_t >= MIN_REPLAN_S
                and self._crosses_blind(xy)):
            plan.force = True
            return "blind"
        if plan.force:
            return "provisional"
        period = 1.0 / pol.rate_hz if pol.rate_hz > 0 else math.inf
        return "periodic" if t_s - plan.last_plan_t >= period else None

    def _blind(self, xy: np.ndarray) -> np.ndarray | None:
        """The blind ring around ``xy`` (module docstring), or ``None`` when off."""
        if self.blind_range_m <= 0 or self.costmap.known.any():
            return None
        keep = 2.0 * max(self.planner.params.inflation_m, self.costmap.resolution_m)
        return self.costmap.blind_unobserved(xy, self.blind_range_m, keep)

    def _crosses_blind(self, xy: np.ndarray) -> bool:
        """Does the rest of the current path cross the inflated blind ring?"""
        from apfnav.nav.lines import line_free
        plan = self.state
        extra = self._blind(xy)
        if extra is None or not extra.any():
            return False
        blocked = self.planner.field(extra).blocked
        cells = self.costmap.world_to_cell(np.vstack([xy, plan.waypoints_m[max(plan.index, 1):]]))
        rows, cols = self.costmap.shape
        cells[:, 0] = np.clip(cells[:, 0], 0, cols - 1)
        cells[:, 1] = np.clip(cells[:, 1], 0, rows - 1)
        chain = [tuple(int(v) for v in c) for c in cells]
        # the robot's own cell may lie in the ring's inflation: test from the next cell on
        return any(not line_free(blocked, a, b) for a, b in zip(chain[1:-1], chain[2:],
                                                                 strict=False)) or \
            (len(chain) >= 2 and _leaves_through(blocked, chain[0], chain[1]))

    def run(self, t_s: float, xy: np.ndarray, goal_xy: np.ndarray,
            holding_local_plan: bool = False) -> PlanState:
        plan = self.state
        if plan.found and (plan.goal_xy_m is None or not np.allclose(plan.goal_xy_m, goal_xy)):
            plan.found = False  # a plan made for another goal is no plan
        reason = self.trigger(t_s, xy, holding_local_plan)
        if reason is not None:
            plan.triggers[reason] = plan.triggers.get(reason, 0) + 1
            self._replan(t_s, xy, goal_xy)
        return plan

    def _replan(self, t_s: float, xy: np.ndarray, goal_xy: np.ndarray) -> None:
        """Global plan. A non-forced replan replaces a still-free path only when it is
        shorter by ``HYSTERESIS`` (no flip-flopping between equal homotopies)."""
        plan = self.state
        t0 = time.perf_counter()
        extra = self._blind(xy)
        result = self.planner.plan(xy, goal_xy, extra_blocked=extra)
        self._blind_check = extra is not None and extra.any()
        if self._blind_check and not result.found:
            result = self.planner.plan(xy, goal_xy)  # no verifiable way: plan optimistically
            self._blind_check = False
        plan.plan_ms.append((time.perf_counter() - t0) * 1e3)
        plan.plans += 1
        plan.last_plan_t = t_s
        plan.costmap_version = self.costmap.version
        forced, plan.force = plan.force or not plan.found, False
        if not result.found:
            plan.failures += 1
            plan.found = False
            return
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
        if result.complete and (plan._tour_goal is None
                                or not np.allclose(plan._tour_goal, goal_xy)):
            plan._tour_goal = np.asarray(goal_xy, dtype=float).copy()
            plan.tour_m.append(new.copy())
        plan.found = True
        plan.goal_xy_m = np.asarray(goal_xy, dtype=float).copy()
        plan.waypoints_m = new
        plan.index = 1
        plan.midpoints += len(result.midpoints)
        plan.threshold_searches += result.n_threshold_searches
        if self.trace is not None:
            self.trace.plans.append(new.copy())
            grid = self.costmap.as_grid()
            self.trace.midpoints.extend(tuple(p) for p in grid.cell_to_world(
                np.asarray(result.midpoints, dtype=float).reshape(-1, 2)))
