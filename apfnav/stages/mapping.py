"""Map stage: mark and clear the costmap from a frame, movers left out.

Obstacle-band points are marked (log-odds hits, misses along each ray) except
those :func:`apfnav.tracking.map_filter.points_to_map` keeps out as possible
movers; rays to floor points (every ``floor_decimation``-th) clear free space;
sensed evidence decays with ``decay_half_life_s`` (0 = never); with a pose
uncertainty ``pose_sigma_m`` > 0, end points that could be the prior map's walls
seen from a drifted pose mark nothing.

Two optional rules (both off by default, ``ray_margin_m`` and ``protect_cells``)
keep rays from clearing the walls they end at, for the ghost tracks of issue 14
(without a prior map a wall cell cleared this way is "seen free", and the wall's
own points there are taken for a mover):

* **margin**: a ray to a point it does not mark (a floor point; an obstacle point
  beyond the costmap's range) clears only up to ``ray_margin_m`` short of it --
  a floor point at the foot of a wall lies in, or with the axial noise beyond,
  the wall's own cell (3 sigma about 8 cm at 4 m, plus up to a cell);
* **protect**: the cells of this frame's obstacle-band points, grown by
  ``protect_cells``, are not cleared by this frame's rays (a ray grazing a wall
  crosses the face's cells on its way to the wall farther on).

Measured on the floors (docs/benchmarks.md, "Floors"): on, they cut the ghosts,
but at the costs that keep them off: with a 0.15 m margin the floor no longer
clears the noise marks depth returns leave near the end of the range (three
cells in the middle of an empty 1.1 m corridor, 4 m ahead, blocked every plan
and the session ended ``stuck``); protection keeps spurious cells beside a
wall face from being cleared (plan failures and recoveries in the same
corridor). The rule that is on is in the track stage
(:func:`mover_candidates`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from apfnav.nav.costmap import Costmap, dilate
from apfnav.nav.grid import GridMap
from apfnav.stages.types import Perception, TrackingOut
from apfnav.tracking.map_filter import MapFilterParams, points_to_map
from apfnav.tracking.tracker import Track

RAY_MARGIN_M = 0.0
"""A ray to a point it does not mark clears up to this far short of it (m; module
docstring; 0 = off)."""
PROTECT_CELLS = 0.0
"""This frame's obstacle-point cells grown by this radius (cells; 1.5 would be the
8-neighbourhood) are not cleared by this frame's rays (module docstring; 0 = off)."""


def clip_rays(points_xy_m: np.ndarray, sensor_xy_m: np.ndarray | tuple[float, float],
              margin_m: float, range_max_m: float = np.inf) -> np.ndarray:
    """The end points (N', 2) of the clearing rays to ``points_xy_m`` (N, 2): each
    point moved along its ray to ``min(r - margin_m, range_max_m)`` from the sensor
    (``r`` its distance, m); points within ``margin_m`` of the sensor are dropped."""
    pts = np.asarray(points_xy_m, float).reshape(-1, 2)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if len(pts) == 0:
        return pts
    s = np.asarray(sensor_xy_m, float).reshape(2)
    d = pts - s
    r = np.hypot(d[:, 0], d[:, 1])
    e = np.minimum(r - max(margin_m, 0.0), range_max_m)
    keep = e > 0
    return s + d[keep] * (e[keep] / r[keep])[:, None]


def mover_candidates(points_xy_m: np.ndarray, seen_free: np.ndarray, margin_m: float
                     ) -> np.ndarray:
    """(N,) bool: which of the points (N, 2) may be a mover without a prior map.

    A point on a cell never seen free is new structure coming into view, not a mover
    (:mod:`apfnav.stages.track`); so is a point on a seen-free cell within
    ``margin_m`` of one of those (the detector's static margin): the same surface
    spilling, with depth noise, into the free cell beside it -- walls and furniture
    faces in these floors lie on cell boundaries -- or wrapping round a corner into
    space seen free before. Such a spill, taken for a detection, kept the surface
    around it out of the map and was confirmed as a ghost track. A walker stands in
    space seen free: its points beyond ``margin_m`` from new structure are kept.

    ``seen_free`` (N,) bool: the point's cell has been seen free (log-odds < 0).
    """
    pts = np.asarray(points_xy_m, float).reshape(-1, 2)
    ok = np.asarray(seen_free, bool).copy()
    if margin_m <= 0 or ok.all() or not ok.any():
        return ok
    new = cKDTree(pts[~ok])
    d, _ = new.query(pts[ok], k=1, distance_upper_bound=margin_m + 1e-9)
    ok[np.flatnonzero(ok)[np.isfinite(d)]] = False
    return ok


def near_learned_structure(points_xy_m: np.ndarray, sensor_xy_m: np.ndarray | tuple[float, float],
                           occupied: np.ndarray, grid: GridMap, margin_m: float,
                           pose_sigma_m: float,
                           pose_sigma_rad: float, k_sigma: float) -> np.ndarray:
    """(N,) bool: which of the points (N, 2) could be the *learned* map's structure seen
    from a drifted pose -- no mover candidates without a prior map.

    The test the detector applies to a prior map (:func:`apfnav.tracking.detect.detect`),
    applied to the cells the robot has mapped occupied itself: a point within
    ``margin_m + k_sigma (pose_sigma_m + r pose_sigma_rad)`` (``r`` its range from the
    sensor, m) of an occupied cell (centre to centre, plus half a cell for the point's
    place in its cell) is static. Without a prior the map is built from the
    odometry pose, whose heading drifts by a degree or two over a tour: a wall mapped
    on the way in, seen again on the way back, lands up to ``r`` times that error
    off its own cells -- 0.1-0.2 m at 3-4 m, on floor the robot has seen free and
    beyond the detector's fixed ``static_margin_m``. Each such stretch of wall was a
    cluster of "mover" points, kept out of the map, and confirmed as a ghost track
    (issue 14: every ghost of the no-prior floors lay within 0.15 m of a true wall
    with the odometry 1-2 degrees off).

    ``occupied`` (rows, cols) bool on ``grid``'s cells. The distance is an exact EDT
    on the points' bounding window grown by the largest margin (an occupied cell
    outside it is farther than any margin).
    """
    pts = np.asarray(points_xy_m, float).reshape(-1, 2)
    out = np.zeros(len(pts), bool)
    occ = np.asarray(occupied, bool)
    if len(pts) == 0 or not occ.any():
        return out
    s = np.asarray(sensor_xy_m, float).reshape(2)
    r = np.hypot(pts[:, 0] - s[0], pts[:, 1] - s[1])
    res = grid.resolution_m
    margin = margin_m + k_sigma * (pose_sigma_m + r * pose_sigma_rad) + 0.5 * res
    cells = grid.world_to_cell(pts)
    col, row = cells[:, 0], cells[:, 1]
    inb = (col >= 0) & (col < occ.shape[1]) & (row >= 0) & (row < occ.shape[0])
    if not inb.any():
        return out
    g = int(np.ceil(float(margin[inb].max()) / res)) + 1
    r0, r1 = max(int(row[inb].min()) - g, 0), min(int(row[inb].max()) + g + 1, occ.shape[0])
    c0, c1 = max(int(col[inb].min()) - g, 0), min(int(col[inb].max()) + g + 1, occ.shape[1])
    win = occ[r0:r1, c0:c1]
    if not win.any():
        return out
    from scipy.ndimage import distance_transform_edt
    dist = distance_transform_edt(~win) * res
    out[inb] = dist[row[inb] - r0, col[inb] - c0] <= margin[inb] + 1e-9
    return out


class MapStage:
    """``run(perception, tracking)``: updates the costmap in place."""

    def __init__(self, costmap: Costmap, *, filter_params: MapFilterParams,
                 is_static: Callable[[Track], bool],
                 floor_decimation: int, decay_half_life_s: float,
                 pose_sigma_m: float = 0.0, ray_margin_m: float = RAY_MARGIN_M,
                 protect_cells: float = PROTECT_CELLS) -> None:
        self.costmap = costmap
        self.filter_params = filter_params
        self.is_static = is_static
        self.floor_decimation = int(floor_decimation)
        self.decay_half_life_s = float(decay_half_life_s)
        self.pose_sigma_m = float(pose_sigma_m)
        """Pose uncertainty (m): an end point that could be a known wall seen from a
        drifted pose is not marked (:meth:`apfnav.nav.costmap.Costmap.update`)."""
        self.ray_margin_m = float(ray_margin_m)
        self.protect_cells = float(protect_cells)
        self._last_frame_t: float | None = None

    def _already_occupied(self, xy: np.ndarray) -> np.ndarray:
        cells = self.costmap.world_to_cell(xy)
        rows, cols = self.costmap.shape
        inside = ((cells[:, 0] >= 0) & (cells[:, 0] < cols) & (cells[:, 1] >= 0)
                  & (cells[:, 1] < rows))
        out = np.zeros(len(xy), dtype=bool)
        out[inside] = self.costmap.occupied[cells[inside, 1], cells[inside, 0]]
        return out

    def _protected(self, xy: np.ndarray) -> np.ndarray | None:
        """(rows, cols) bool: the cells of the points ``xy`` (N, 2) grown by
        ``protect_cells``; ``None`` when there are none or the rule is off."""
        if self.protect_cells <= 0 or len(xy) == 0:
            return None
        rows, cols = self.costmap.shape
        cells = self.costmap.world_to_cell(xy[np.isfinite(xy).all(axis=1)])
        inside = ((cells[:, 0] >= 0) & (cells[:, 0] < cols) & (cells[:, 1] >= 0)
                  & (cells[:, 1] < rows))
        if not inside.any():
            return None
        mask = np.zeros((rows, cols), bool)
        mask[cells[inside, 1], cells[inside, 0]] = True
        return dilate(mask, self.protect_cells)

    def run(self, perception: Perception, tracking: TrackingOut) -> None:
        xy = perception.obstacle_points_m[:, :2]
        static_xy = points_to_map(xy, self._already_occupied(xy), tracking.detections,
                                  tracking.tracks, self.is_static, self.filter_params)
        protect = self._protected(xy)
        s = np.asarray(perception.sensor_xy_m, float).reshape(2)
        floor = perception.floor_xy_m[::self.floor_decimation]
        if self.ray_margin_m > 0:
            far = np.hypot(*(static_xy - s).T) > self.costmap.range_max_m
            self.costmap.update(static_xy[~far], s, pose_sigma_m=self.pose_sigma_m,
                                protect=protect)
            # beyond the range: clear towards the point, short of it and of the range
            if far.any():
                self.costmap.clear_rays(clip_rays(static_xy[far], s, self.ray_margin_m,
                                                  self.costmap.range_max_m), s,
                                        protect=protect)
            floor = clip_rays(floor, s, self.ray_margin_m, self.costmap.range_max_m)
        else:
            self.costmap.update(static_xy, s, pose_sigma_m=self.pose_sigma_m, protect=protect)
        # floor seen = the space between camera and floor is free
        self.costmap.clear_rays(floor, s, protect=protect)
        if self._last_frame_t is not None:
            self.costmap.decay(perception.t_s - self._last_frame_t, self.decay_half_life_s)
        self._last_frame_t = perception.t_s
