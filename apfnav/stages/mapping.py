"""Map stage: mark and clear the costmap from a frame, movers left out.

Obstacle-band points are marked (log-odds hits, misses along each ray) except
those :func:`apfnav.tracking.map_filter.points_to_map` keeps out as possible
movers; rays to floor points (every ``floor_decimation``-th) clear free space;
sensed evidence decays with ``decay_half_life_s`` (0 = never); with a pose
uncertainty ``pose_sigma_m`` > 0, end points that could be the prior map's walls
seen from a drifted pose mark nothing.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from apfnav.nav.costmap import Costmap
from apfnav.stages.types import Perception, TrackingOut
from apfnav.tracking.map_filter import MapFilterParams, points_to_map
from apfnav.tracking.tracker import Track


class MapStage:
    """``run(perception, tracking)``: updates the costmap in place."""

    def __init__(self, costmap: Costmap, *, filter_params: MapFilterParams,
                 is_static: Callable[[Track], bool],
                 floor_decimation: int, decay_half_life_s: float,
                 pose_sigma_m: float = 0.0) -> None:
        self.costmap = costmap
        self.filter_params = filter_params
        self.is_static = is_static
        self.floor_decimation = int(floor_decimation)
        self.decay_half_life_s = float(decay_half_life_s)
        self.pose_sigma_m = float(pose_sigma_m)
        """Pose uncertainty (m): an end point that could be a known wall seen from a
        drifted pose is not marked (:meth:`apfnav.nav.costmap.Costmap.update`)."""
        self._last_frame_t: float | None = None

    def _already_occupied(self, xy: np.ndarray) -> np.ndarray:
        cells = self.costmap.world_to_cell(xy)
        rows, cols = self.costmap.shape
        inside = ((cells[:, 0] >= 0) & (cells[:, 0] < cols) & (cells[:, 1] >= 0)
                  & (cells[:, 1] < rows))
        out = np.zeros(len(xy), dtype=bool)
        out[inside] = self.costmap.occupied[cells[inside, 1], cells[inside, 0]]
        return out

    def run(self, perception: Perception, tracking: TrackingOut) -> None:
        xy = perception.obstacle_points_m[:, :2]
        static_xy = points_to_map(xy, self._already_occupied(xy), tracking.detections,
                                  tracking.tracks, self.is_static, self.filter_params)
        self.costmap.update(static_xy, perception.sensor_xy_m, pose_sigma_m=self.pose_sigma_m)
        # floor seen = the space between camera and floor is free
        self.costmap.clear_rays(perception.floor_xy_m[::self.floor_decimation],
                                perception.sensor_xy_m)
        if self._last_frame_t is not None:
            self.costmap.decay(perception.t_s - self._last_frame_t, self.decay_half_life_s)
        self._last_frame_t = perception.t_s
