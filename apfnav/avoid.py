"""Predictive avoidance in the session: from a predicted collision to an action.

Each tick, the robot's plan is rolled out at the *nominal* cruise speed (the
question asked is "if I drive as planned, do I meet a mover?") and the Markov
predictor gives the earliest collision. Inside the lead time,
:func:`apfnav.nav.avoidance.decide` picks, as in the source paper, either

* a speed scale within ``[speed_scale_min, speed_scale_max]`` (slow down so the
  mover passes first, or speed up to pass before it), or
* a local replan with midpoints on the sub-map window around the predicted
  collision point, the mover's corridor blocked; the new piece is spliced into
  the global path between the window's entry and exit points.

When no scale works and no local path exists (a mover crossing the path cuts
every path through the window), the robot waits (scale 0) before the conflict
zone, or, when it is already inside the zone, leaves it at the top speed scale.
The scale is re-decided every tick; it returns to 1 ``release_s`` after the last
prediction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from apfnav.trajectory import remaining_path, sample_along


@dataclass
class AvoidanceState:
    """Speed scale, local-plan hold and counters of one session."""

    speed_scale: float = 1.0
    scale_until_s: float = -math.inf
    local_plan_until_s: float = -math.inf
    episodes: int = 0
    """Predicted collisions: rising edges of "a collision is predicted within the lead time"."""
    scale_events: int = 0
    local_replans: int = 0
    waits: int = 0
    actions: dict[str, int] = field(default_factory=dict)
    _active: bool = False

    def holding_local_plan(self, t_s: float) -> bool:
        return t_s < self.local_plan_until_s


def splice_path(path_m: np.ndarray, window: Any, local_m: np.ndarray) -> np.ndarray:
    """Replace the part of ``path_m`` (K, 2) inside a replanning window by ``local_m``.

    ``window.entry_index`` / ``window.exit_index`` are the waypoints just before the
    path enters and just after it leaves the window (:class:`apfnav.nav.avoidance.ReplanWindow`);
    the result runs ``path[:entry+1] -> entry point -> local path -> exit point ->
    path[exit:]`` and so still ends at the goal.
    """
    path = np.asarray(path_m, dtype=float).reshape(-1, 2)
    return np.vstack([path[:window.entry_index + 1], np.asarray(window.entry_m)[None],
                      np.asarray(local_m, dtype=float).reshape(-1, 2),
                      np.asarray(window.exit_m)[None], path[window.exit_index:]])


def avoidance_step(state: AvoidanceState, parts: Any, plan: Any, t_s: float, xy: np.ndarray,
                   moving: list, release_s: float = 0.5) -> Any:
    """One tick of predictive avoidance; returns the prediction (or ``None``).

    May replace ``plan.waypoints_m`` with a locally replanned path.
    """
    cfg = parts.cfg
    prediction = None
    active = False
    if cfg.avoidance.enabled and moving and plan.found:
        pred = cfg.tracking.prediction
        cruise = cfg.nav.max_speed_m_s
        path_ahead = remaining_path(xy, plan.waypoints_m, plan.index)
        times, traj = sample_along(path_ahead, cruise, pred.step_s, pred.horizon_s)
        prediction = parts.predict_collision(times, traj, moving)
        if prediction is not None and prediction.time_s <= cfg.avoidance.lead_time_s:
            active = True
            d, R = parts.avoid(prediction, path_ahead, cruise, moving)
            action = d.action
            scale = d.scale
            if action == "replan":
                new_path = parts.local_replan(d.window, path_ahead)
                if new_path is not None:
                    if not state.holding_local_plan(t_s):
                        state.local_replans += 1
                    plan.waypoints_m = new_path
                    plan.index = 1
                    state.local_plan_until_s = t_s + max(d.mover_window_s[1], 1.0) \
                        if math.isfinite(d.mover_window_s[1]) else t_s + 2.0
                    scale = 1.0
                else:
                    action = "stop"
            if action == "stop":
                # wait before the conflict zone; inside it, get out of the way
                scale = 0.0 if d.arc_length_m > R else cfg.avoidance.speed_scale_max
                action = "wait" if scale == 0.0 else "clear"
                if scale == 0.0 and state.speed_scale != 0.0:
                    state.waits += 1
            if action != "none":
                state.actions[action] = state.actions.get(action, 0) + 1
            if abs(scale - state.speed_scale) > 1e-6 and action in ("slow_down", "speed_up"):
                state.scale_events += 1
            state.speed_scale = scale
            state.scale_until_s = t_s + release_s
    if active and not state._active:
        state.episodes += 1
    state._active = active
    if t_s > state.scale_until_s:
        state.speed_scale = 1.0
    return prediction if active else None
