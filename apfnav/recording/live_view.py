"""The live GUI view as a session observer: what the robot thinks, drawn in PyBullet.

At the end of each tick (the same call as the recorder's ``on_tick``) this hands
:class:`apfnav.robot.sim_gui.SimGui` plain arrays: the plan, the latest plan's
midpoints, the confirmed tracks with what the session's predictor forecasts for
the moving ones (:mod:`apfnav.recording.forecast`: the mean path and, for the
Markov chain, the cells holding at least ``p_min`` at the drawn steps), the
predicted collision point and the costmap's occupied cells near the robot. The
view redraws at its own rate (a few Hz of session time). Only built when the
world has a GUI; pure NumPy here, PyBullet only in :mod:`apfnav.robot.sim_gui`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from apfnav.recording.forecast import forecasts

if TYPE_CHECKING:
    from apfnav.nav.costmap import Costmap
    from apfnav.robot.sim_gui import SimGui

NEAR_M = 2.0
"""Occupied costmap cells within this distance of the robot are marked (m)."""
MAX_CELLS = 200


def occupied_near(costmap: Costmap, xy_m: np.ndarray, radius_m: float = NEAR_M,
                  max_cells: int = MAX_CELLS) -> np.ndarray:
    """(N, 2) world centres (m) of the costmap's occupied cells within ``radius_m`` of
    ``xy_m``, the nearest first, at most ``max_cells``."""
    grid = costmap.as_grid()
    rows, cols = np.nonzero(costmap.occupied)
    if len(rows) == 0:
        return np.zeros((0, 2))
    xy = grid.cell_to_world(np.stack([cols, rows], axis=1))
    d = np.hypot(*(xy - np.asarray(xy_m, dtype=float)).T)
    keep = np.flatnonzero(d <= radius_m)
    return xy[keep[np.argsort(d[keep], kind="stable")][:max_cells]]


class LiveView:
    """Feeds a :class:`SimGui` from the session's tick data (see the module docstring).

    ``view`` None: no window, only :meth:`scene` is used (the tests)."""

    def __init__(self, view: SimGui | None, costmap: Costmap, *, predictor: object = None,
                 horizon_s: float = 4.0) -> None:
        self.view = view
        self.costmap = costmap
        self.predictor = predictor
        self.horizon_s = horizon_s
        self._midpoints = np.zeros((0, 2))
        self._plans_seen = 0
        self._mid_seen = 0

    def scene(self, *, tick: Any, plan: Any, tracking: Any, prediction: Any, truth: Any
              ) -> dict[str, Any]:
        """The keyword arguments of :meth:`SimGui.draw` (and
        :func:`apfnav.robot.debug_draw.draw_items`) for this tick's session state: the rest
        of the plan from the waypoint last passed (``waypoints_m[index - 1:]``, None
        without a plan), the midpoints of the latest plan, the confirmed tracks
        ``(id, x, y, vx, vy, radius)``, the predictor's mean path (finite points) per
        moving track and its likely cells (at most ``MAX_CELLS``), the predicted
        collision point, and the occupied costmap cells near the robot
        (:func:`occupied_near`). Pure but for remembering which plan's midpoints it
        showed."""
        trace = truth.trace
        if len(trace.plans) != self._plans_seen:
            self._midpoints = np.asarray(trace.midpoints[self._mid_seen:], float).reshape(-1, 2)
            self._plans_seen, self._mid_seen = len(trace.plans), len(trace.midpoints)
        tracks = [(tr.id, *tr.position, *tr.velocity, tr.radius_m) for tr in tracking.tracks
                  if tr.confirmed]
        fc = forecasts(self.predictor, tracking.moving, self.horizon_s)
        futures = [f.mean_xy_m[np.isfinite(f.mean_xy_m).all(axis=1)] for f in fc]
        cells = np.concatenate([f.cells_xy_m for f in fc]) if fc else np.zeros((0, 2))
        return {"plan_xy": plan.waypoints_m[plan.index - 1:] if plan.found else None,
                "midpoints_xy": self._midpoints, "tracks": tracks, "futures_xy": futures,
                "forecast_cells_xy": cells[:MAX_CELLS],
                "collision_xy": None if prediction is None else prediction.point_m,
                "occupied_xy": occupied_near(self.costmap, tick.xy)}

    def on_tick(self, *, tick: Any, plan: Any, tracking: Any, prediction: Any, truth: Any,
                **_: Any) -> None:
        t = tick.t_s
        if not self.view.tick(t, tick.xy):
            return
        self.view.draw(t, **self.scene(tick=tick, plan=plan, tracking=tracking,
                                       prediction=prediction, truth=truth))

    def on_summary(self, summary: dict[str, Any]) -> None:
        pass

    def close(self) -> None:
        pass
