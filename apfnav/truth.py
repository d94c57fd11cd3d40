"""Ground-truth recording of a simulated session (evaluation only).

The robot's own pipeline never reads any of this: the true pose, the true mover
states and the contacts feed the log, the collision count, the clearance and
separation metrics (CrowdNav / Arena-Rosnav conventions) and the session picture.

* ``min_clearance_static_m``: robot surface to the nearest static obstacle;
* ``min_separation_m``: robot surface to the nearest walker's surface;
* ``discomfort_fraction``: share of ticks with that separation below
  ``discomfort_m`` (0.2 m);
* ``ghost_tracks``: confirmed tracks with no true mover within ``ghost_radius_m``
  (0.5 m) when they were first confirmed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from apfnav.metrics import ClearanceProbe
from apfnav.nav.grid import GridMap
from apfnav.plots import SessionTrace
from apfnav.robot.movers import MoverState
from apfnav.tracking.tracker import Track

if TYPE_CHECKING:
    from apfnav.robot.sim_world import SimWorld

DISCOMFORT_M = 0.2
GHOST_RADIUS_M = 0.5


@dataclass(frozen=True)
class TruthSample:
    """The world's true state at one tick (``pose`` ``None`` without a simulated world)."""

    pose: tuple[float, float, float] | None
    movers: list[MoverState]
    collisions: int


class TruthRecorder:
    """Records ground truth each tick; :meth:`metrics` gives the summary figures."""

    def __init__(self, world: SimWorld | None, static_grid: GridMap, robot_radius_m: float,
                 trace: SessionTrace) -> None:
        self.world = world
        self.trace = trace
        self.probe = ClearanceProbe(static_grid, robot_radius_m)
        self.min_clear_static = math.inf
        self.min_clear_mover = math.inf
        self.collisions = 0
        self.ticks = 0
        self.discomfort_ticks = 0
        self._confirmed: set[int] = set()
        self.ghost_ids: list[int] = []
        self.true_yaw: list[float] = []
        self.odom_yaw: list[float] = []

    def sample(self) -> TruthSample:
        """The true state now (read before the robot acts on this tick)."""
        if self.world is None:
            return TruthSample(None, [], 0)
        return TruthSample(self.world.robot_pose(), self.world.mover_states(),
                           self.world.collisions)

    def record(self, truth: TruthSample, odom_pose: tuple[float, float, float],
               tracks: Sequence[Track]) -> None:
        """Accumulate one tick: paths, clearances, collisions, tracks."""
        self.trace.odom_path.append((odom_pose[0], odom_pose[1]))
        self.odom_yaw.append(float(odom_pose[2]))
        for tr in tracks:
            if tr.confirmed:
                self.trace.tracks.setdefault(tr.id, []).append(tuple(tr.position))
        if truth.pose is None:
            return
        self.ticks += 1
        txy = np.array(truth.pose[:2])
        self.trace.true_path.append(tuple(txy))
        self.true_yaw.append(float(truth.pose[2]))
        self.min_clear_static = min(self.min_clear_static, self.probe.static_clearance_m(txy))
        sep = self.probe.mover_clearance_m(txy, truth.movers)
        self.min_clear_mover = min(self.min_clear_mover, sep)
        if sep < DISCOMFORT_M:
            self.discomfort_ticks += 1
        for m in truth.movers:
            self.trace.mover_truth.setdefault(int(m.id), []).append((m.x_m, m.y_m))
        world_collisions = self.world.collisions if self.world is not None else 0
        if world_collisions > self.collisions:
            self.collisions = world_collisions
            self.trace.collisions.append(tuple(txy))
        for tr in tracks:
            if tr.confirmed and tr.id not in self._confirmed:
                self._confirmed.add(tr.id)
                near = any(math.hypot(m.x_m - tr.position[0], m.y_m - tr.position[1])
                           <= GHOST_RADIUS_M + m.radius_m for m in truth.movers)
                if not near:
                    self.ghost_ids.append(tr.id)

    def smoothness(self) -> float:
        """``angle_over_length_rad_m`` of the driven path (true where known, else
        believed): total absolute heading change per metre (Arena-Rosnav)."""
        from apfnav.nav.metrics import angle_over_length_rad_m
        if self.trace.true_path:
            return angle_over_length_rad_m(np.asarray(self.trace.true_path),
                                           np.asarray(self.true_yaw))
        return angle_over_length_rad_m(np.asarray(self.trace.odom_path),
                                       np.asarray(self.odom_yaw))

    def metrics(self) -> dict:
        """Summary figures (``None`` where the session had no ground truth)."""
        if self.world is None:
            return {"collisions": None, "min_clearance_m": None,
                    "min_clearance_static_m": None, "min_clearance_movers_m": None,
                    "min_separation_m": None, "discomfort_fraction": None,
                    "ghost_tracks": None}
        sep = self.min_clear_mover
        return {
            "collisions": self.collisions,
            "min_clearance_m": min(self.min_clear_static, sep),
            "min_clearance_static_m": self.min_clear_static,
            "min_clearance_movers_m": sep,
            "min_separation_m": sep if math.isfinite(sep) else None,
            "discomfort_fraction": (self.discomfort_ticks / self.ticks if self.ticks else 0.0),
            "ghost_tracks": len(self.ghost_ids),
        }
