"""Avoid stage: from a predicted collision to an action.

Each tick, the robot's plan is rolled out at the *nominal* cruise speed (the
question asked is "if I drive as planned, do I meet a mover?") and the
predictor (``tracking.prediction.model``: markov, cv or none) gives the earliest
collision, with the mover's occupancy window of the conflict disc from its
first-entry distribution. Inside the lead time,
:func:`apfnav.nav.avoidance.decide` picks, as in the source paper, either

* a speed scale within ``[speed_scale_min, speed_scale_max]`` (slow down so the
  mover passes first, or speed up to pass before it), or
* a local replan with midpoints on the sub-map window around the predicted
  collision point, the mover's corridor blocked; the new piece is spliced into
  the global path between the window's entry and exit points.

What the paper's two actions miss (scripted walkers do not see the robot, so
waiting in their way is a collision):

* **never wait inside a walker's lane**: when no scale works and no local path
  exists, or the robot already stands in the walker's predicted lane, it yields
  to a refuge outside the lane (:func:`apfnav.nav.yielding.refuge`) and waits
  there until the walker has passed (its position along its own motion is beyond
  the robot by ``R``), it is lost, or ``max_yield_s`` ran out; it then replans;
* **never speed up towards a conflict at the robot's own position** (the conflict
  point within ``R`` of the robot): yield instead;
* **pass a slower walker** who walks the robot's way (:mod:`apfnav.nav.passing`):
  a path beside it with clearance, at the top speed scale, instead of trailing it;
* **clear** (top speed scale along the path) only for a walker coming from behind;
* with no refuge, the robot waits before the conflict zone.

The scale is re-decided every tick; it returns to 1 ``release_s`` after the last
prediction. On frames, the predictor first learns from the moving tracks. Each
episode (a rising edge of "a collision is predicted within the lead time") is
counted with the action that resolved it (the strongest action used during it:
yield > replan > wait > clear > slow_down / speed_up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from apfnav.nav.avoidance import AvoidanceParams, MoverIntrusion, decide
from apfnav.nav.costmap_planner import CostmapPlanner
from apfnav.nav.passing import PassParams, is_overtaking, passing_path
from apfnav.nav.yielding import YieldParams, in_lane, refuge
from apfnav.stages.plan import PlanState
from apfnav.stages.types import TrackingOut
from apfnav.tracking.collision import CollisionPrediction
from apfnav.tracking.predictors import Predictor
from apfnav.tracking.tracker import Track
from apfnav.trajectory import remaining_path, sample_along


@dataclass
class AvoidanceStats:
    """Counters of one session's avoidance (for the summary)."""

    episodes: int = 0
    """Predicted collisions: rising edges of "a collision is predicted within the lead time"."""
    scale_events: int = 0
    local_replans: int = 0
    waits: int = 0
    yields: int = 0
    passes: int = 0
    actions: dict[str, int] = field(default_factory=dict)
    """Ticks per action."""
    resolved_by: dict[str, int] = field(default_factory=dict)
    """Episodes by the strongest action used in them (``none``: the prediction went
    away by itself)."""


STRENGTH = {"none": 0, "slow_down": 1, "speed_up": 1, "clear": 2, "wait": 3, "replan": 4,
            "pass": 5, "yield": 6}
"""Order of actions for :attr:`AvoidanceStats.resolved_by`."""


@dataclass
class _Yield:
    target_m: np.ndarray
    track_id: int
    until_s: float


@dataclass(frozen=True)
class PredictionQuery:
    """How the planned trajectory is rolled out and what counts as a collision.

    step_s, horizon_s : rollout step and look-ahead (s).
    probability : collision probability that counts as a predicted collision.
    robot_radius_m : the robot's footprint radius (m).
    cruise_m_s : nominal cruise speed of the rollout (m/s).
    """

    step_s: float
    horizon_s: float
    probability: float
    robot_radius_m: float
    cruise_m_s: float


class AvoidStage:
    """``run(t_s, xy, plan, tracking, learn) -> CollisionPrediction | None``.

    Owns the speed scale, the local-plan hold and the counters; may replace
    ``plan.waypoints_m`` with a locally replanned path.
    """

    def __init__(self, predictor: Predictor, planner: CostmapPlanner,
                 params: AvoidanceParams, query: PredictionQuery, *, enabled: bool = True,
                 release_s: float = 0.5, yield_params: YieldParams | None = None,
                 max_yield_s: float = 10.0) -> None:
        self.predictor = predictor
        self.planner = planner
        self.params = params
        self.query = query
        self.enabled = enabled
        self.release_s = release_s
        self.speed_scale = 1.0
        self.stats = AvoidanceStats()
        self._scale_until_s = -math.inf
        self._local_plan_until_s = -math.inf
        self._active = False
        self._episode_action = "none"
        self.yield_params = yield_params or YieldParams()
        self.max_yield_s = max_yield_s
        self._yield: _Yield | None = None
        self.pass_params = PassParams()
        self._pass_until_s = -math.inf
        self.override_path: np.ndarray | None = None
        """While yielding: the path (robot -> refuge, m) the controller follows instead
        of the plan."""

    def holding_local_plan(self, t_s: float) -> bool:
        return t_s < self._local_plan_until_s

    def engaged(self, t_s: float) -> bool:
        """A collision is predicted, or a yield, pass or local plan is running: the
        camera should stay on the walker (no look-before-crossing)."""
        return (self._active or self._yield is not None or t_s < self._pass_until_s
                or t_s < self._local_plan_until_s or self.speed_scale < 1.0)

    def _predict(self, path_ahead: np.ndarray, moving: list[Track]
                 ) -> CollisionPrediction | None:
        q = self.query
        times, traj = sample_along(path_ahead, q.cruise_m_s, q.step_s, q.horizon_s)
        return self.predictor.predict_collision(times, traj, q.robot_radius_m, moving,
                                                threshold=q.probability, horizon_s=q.horizon_s)

    def _collision(self, p: CollisionPrediction, moving: list[Track]) -> MoverIntrusion:
        track = next((t for t in moving if t.id == p.track_id), None)
        return MoverIntrusion(
            time_s=float(p.time_s), point_m=tuple(map(float, p.point_m)),
            mover_radius_m=float(track.radius_m) if track is not None else 0.25,
            mover_velocity_m_s=(tuple(map(float, track.velocity)) if track is not None
                                else (0.0, 0.0)),
            window_s=(None if p.window_s is None
                      else (float(p.window_s[0]), float(p.window_s[1]))),
            probability=float(p.probability))

    def _yield_step(self, t_s: float, xy: np.ndarray, plan: PlanState,
                    moving: list[Track]) -> bool:
        """Continue a yield; False once it is over (the plan is then redone)."""
        y = self._yield
        track = next((t for t in moving if t.id == y.track_id), None)
        passed = True
        if track is not None:
            v = np.asarray(track.velocity, float)
            speed = float(np.hypot(*v))
            R = self.params.robot_radius_m + track.radius_m + self.params.clearance_m
            ahead = float((np.asarray(track.position) - xy) @ (v / speed)) if speed > 0 else 0.0
            # still coming (not yet beyond the robot along its own motion by R)
            passed = ahead > R or speed < self.yield_params.still_speed_m_s
        if passed or t_s >= y.until_s:
            self._yield = None
            self.override_path = None
            plan.force = True
            plan.last_plan_t = -math.inf
            return False
        self.override_path = np.vstack([xy, y.target_m])
        return True

    def _try_yield(self, t_s: float, xy: np.ndarray, path_ahead: np.ndarray,
                   track: Track | None, R: float) -> bool:
        if track is None:
            return False
        heading = (path_ahead[1] - path_ahead[0]) if len(path_ahead) > 1 else np.zeros(2)
        f = self.planner.field()
        target = refuge(xy, heading, f.blocked, self.planner.costmap.as_grid(),
                        np.asarray(track.position), np.asarray(track.velocity), R,
                        self.query.cruise_m_s, self.yield_params)
        if target is None:
            return False
        self._yield = _Yield(target, track.id, t_s + self.max_yield_s)
        self.override_path = np.vstack([xy, target])
        self.stats.yields += 1
        return True

    def _try_pass(self, t_s: float, xy: np.ndarray, plan: PlanState, path_ahead: np.ndarray,
                  track: Track, R: float) -> bool:
        """Overtake a slower walker going our way (see :mod:`apfnav.nav.passing`)."""
        top = self.query.cruise_m_s * self.params.speed_scale_max
        if len(path_ahead) < 2 or not is_overtaking(path_ahead[1] - path_ahead[0],
                                                     track.velocity, top, self.pass_params):
            return False
        got = passing_path(xy, path_ahead, np.asarray(track.position),
                           np.asarray(track.velocity), R, top, self.planner.field().blocked,
                           self.planner.costmap.as_grid(), self.pass_params)
        if got is None:
            return False
        path, duration_s = got
        if t_s >= self._pass_until_s:
            self.stats.passes += 1
        plan.waypoints_m = path
        plan.index = 1
        self._pass_until_s = self._local_plan_until_s = t_s + duration_s
        return True

    def run(self, t_s: float, xy: np.ndarray, plan: PlanState, tracking: TrackingOut,
            learn: bool) -> CollisionPrediction | None:
        moving = tracking.moving
        if learn:
            self.predictor.learn(moving)
        prediction = None
        active = False
        st = self.stats
        if self._yield is not None and self._yield_step(t_s, xy, plan, moving):
            active = True
            self._count("yield")
            self.speed_scale = 1.0
            self._scale_until_s = t_s + self.release_s
        elif self.enabled and moving and plan.found:
            cruise = self.query.cruise_m_s
            path_ahead = remaining_path(xy, plan.waypoints_m, plan.index)
            prediction = self._predict(path_ahead, moving)
            if prediction is not None and prediction.time_s <= self.params.lead_time_s:
                active = True
                pc = self._collision(prediction, moving)
                track = next((t for t in moving if t.id == prediction.track_id), None)
                d = decide(pc, path_ahead, max(cruise, 1e-3), self.params,
                           self.planner.costmap.as_grid())
                R = self.params.robot_radius_m + pc.mover_radius_m + self.params.clearance_m
                action, scale = d.action, d.scale
                if track is not None and self._try_pass(t_s, xy, plan, path_ahead, track, R):
                    action, scale = "pass", self.params.speed_scale_max
                at_robot = d.arc_length_m <= R
                lane = track is not None and in_lane(xy, track.position, track.velocity, R,
                                                     self.yield_params)
                if action == "speed_up" and at_robot:
                    action = "stop"  # never speed up into a conflict at our own position
                if action == "replan":
                    new_path = self.planner.local_plan(d.window, path_ahead)
                    if new_path is not None:
                        if not self.holding_local_plan(t_s):
                            st.local_replans += 1
                        plan.waypoints_m = new_path
                        plan.index = 1
                        self._local_plan_until_s = (
                            t_s + max(d.mover_window_s[1], 1.0)
                            if math.isfinite(d.mover_window_s[1]) else t_s + 2.0)
                        scale = 1.0
                    else:
                        action = "stop"
                if action == "stop":
                    behind = track is not None and float(
                        np.asarray(track.velocity) @ (path_ahead[-1] - path_ahead[0])) > 0
                    if (lane or at_robot) and self._try_yield(t_s, xy, path_ahead, track, R):
                        action, scale = "yield", 1.0
                    elif not at_robot and not lane:
                        action, scale = "wait", 0.0  # before the conflict zone
                    elif behind:
                        action, scale = "clear", self.params.speed_scale_max
                    elif self._try_yield(t_s, xy, path_ahead, track, R):
                        action, scale = "yield", 1.0
                    else:
                        action, scale = "wait", 0.0
                    if action == "wait" and self.speed_scale != 0.0:
                        st.waits += 1
                self._count(action)
                if (abs(scale - self.speed_scale) > 1e-6
                        and action in ("slow_down", "speed_up")):
                    st.scale_events += 1
                self.speed_scale = scale
                self._scale_until_s = t_s + self.release_s
        if active and not self._active:
            st.episodes += 1
        if self._active and not active:
            st.resolved_by[self._episode_action] = st.resolved_by.get(
                self._episode_action, 0) + 1
            self._episode_action = "none"
        self._active = active
        if t_s < self._pass_until_s and self._yield is None:
            self.speed_scale = max(self.speed_scale, self.params.speed_scale_max)
        elif t_s > self._scale_until_s:
            self.speed_scale = 1.0
        return prediction if active else None

    def _count(self, action: str) -> None:
        if action != "none":
            self.stats.actions[action] = self.stats.actions.get(action, 0) + 1
        if STRENGTH.get(action, 0) > STRENGTH.get(self._episode_action, 0):
            self._episode_action = action
