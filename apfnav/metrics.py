"""Session bookkeeping: per-phase timers and ground-truth evaluation metrics."""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import numpy as np

from apfnav.nav.grid import GridMap
from apfnav.nav.potential import distance_transform
from apfnav.robot.movers import MoverState


class PhaseTimer:
    """Wall-clock time per phase per tick (ms), for the mean / p99 table.

    Usage::

        with timer.phase("plan"):
            ...
        timer.end_tick()
    """

    PHASES = ("sense", "costmap", "track", "anticipate", "predict", "plan", "control",
              "safety", "step")

    def __init__(self) -> None:
        self._current: dict[str, float] = defaultdict(float)
        self.ticks: dict[str, list[float]] = {p: [] for p in self.PHASES}
        self.totals_ms: list[float] = []

    @contextmanager
    def phase(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self._current[name] += (time.perf_counter() - t0) * 1e3

    def end_tick(self) -> dict[str, float]:
        tick = {p: self._current.get(p, 0.0) for p in self.PHASES}
        for p in self.PHASES:
            self.ticks[p].append(tick[p])
        self.totals_ms.append(sum(tick.values()))
        self._current.clear()
        return tick

    def table(self) -> dict[str, dict[str, float]]:
        """{phase: {mean_ms, p99_ms, max_ms}} plus a ``tick`` row for the whole tick."""
        out: dict[str, dict[str, float]] = {}
        rows = dict(self.ticks)
        rows["tick"] = self.totals_ms
        for name, values in rows.items():
            a = np.asarray(values, dtype=float)
            if a.size == 0:
                out[name] = {"mean_ms": 0.0, "p99_ms": 0.0, "max_ms": 0.0}
                continue
            out[name] = {"mean_ms": float(a.mean()), "p99_ms": float(np.percentile(a, 99)),
                         "max_ms": float(a.max())}
        return out


class ClearanceProbe:
    """Ground-truth clearance of a disc robot to the static map and to movers.

    The static part is the exact Euclidean distance transform of the map
    (:func:`apfnav.nav.potential.distance_transform`, compiled where built) computed once,
    read at the true robot position's cell, minus the robot radius and half a
    cell (cell centres to cell edge).
    """

    def __init__(self, static_grid: GridMap, robot_radius_m: float) -> None:
        self.grid = static_grid
        self.robot_radius_m = robot_radius_m
        self._dist_m = distance_transform(static_grid.occupied) * static_grid.resolution_m

    def static_clearance_m(self, xy_m: np.ndarray) -> float:
        col, row = self.grid.world_to_cell(np.asarray(xy_m, dtype=float))
        if not self.grid.in_bounds(int(col), int(row)):
            return 0.0
        d = float(self._dist_m[row, col]) - 0.5 * self.grid.resolution_m
        return d - self.robot_radius_m

    def mover_clearance_m(self, xy_m: np.ndarray, movers: Sequence[MoverState]) -> float:
        """Smallest surface-to-surface distance (m) from the robot at ``xy_m`` to the
        movers (``inf`` without movers)."""
        best = np.inf
        for m in movers:
            d = float(np.hypot(m.x_m - xy_m[0], m.y_m - xy_m[1])) - m.radius_m \
                - self.robot_radius_m
            best = min(best, d)
        return best
