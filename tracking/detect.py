"""Moving-obstacle detections from depth: points -> height band -> not-in-map -> clusters.

Pipeline (each step a pure NumPy / SciPy array operation):

1. depth image + intrinsics + camera pose -> world points
   (:func:`points_from_depth`, a thin wrapper of :func:`apfnav.robot.camera.depth_to_points`);
2. keep points with ``height_min_m < z < height_max_m`` (drops the floor and the ceiling);
3. drop points explained by the static map: those in a cell within
   ``static_margin_m`` of an occupied cell (centre to centre, checked only for
   the cells the points fall in), and those outside the map unless ``keep_outside_map``;
   and, with a *static prior* (:class:`StaticPrior`, the prior map's static
   structure) and the caller's localisation uncertainty, those within
   ``static_margin_m + prior_sigma_k (pose_sigma_m + r pose_sigma_rad)`` of a
   prior occupied cell (``r`` the point's range from the sensor): a wall seen
   from a pose that is off by up to that much is not a mover candidate;
4. rasterise the rest on a ``cluster_cell_m`` grid and label its 8-connected
   components (``scipy.ndimage.label``);
5. one :class:`Detection` per component with at least ``min_points`` points and
   at most ``max_extent_m`` extent (larger ones are unmapped structure, not movers).

A depth camera sees only the near side of an obstacle, so the surface centroid
lies in front of the obstacle's centre. Obstacles are modelled as upright
cylinders: the radius is half the cluster's extent across the viewing ray and,
for points spread uniformly across the visible half-circle, the surface
centroid lies ``pi r / 4`` in front of the axis, so the centre estimate is
shifted by ``centre_offset_factor * r`` (default pi/4; 0 disables) along the ray.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from apfnav.nav.grid import GridMap
from apfnav.robot.camera import CameraIntrinsics, depth_to_points
from apfnav.tracking.noise import KINECT_FX_PX, measurement_covariance
from scipy import ndimage


@dataclass
class Detection:
    """One detected obstacle in the world plane.

    Attributes
    ----------
    centroid_m: (2,) estimated centre (x, y) of the obstacle (m).
    extent_m: (2,) axis-aligned extent (dx, dy) of its points (m).
    covariance: (2, 2) measurement covariance of ``centroid_m`` (m^2).
    n_points: number of points in the cluster.
    range_m: planar distance from the sensor to ``centroid_m`` (m).
    radius_m: estimated radius (m), half the extent across the viewing ray.
    """

    centroid_m: np.ndarray
    extent_m: np.ndarray
    covariance: np.ndarray
    n_points: int
    range_m: float
    radius_m: float = 0.0


@dataclass
class DetectorParams:
    """Detector settings (all lengths in m).

    Attributes
    ----------
    height_min_m, height_max_m: height band kept (floor and ceiling removed).
    static_margin_m: points this close to an occupied map cell are static.
    cluster_cell_m: clustering grid cell; points in 8-connected cells join.
    min_points: smallest cluster reported.
    max_extent_m: clusters wider than this (either axis) are rejected.
    min_radius_m: floor on the reported radius.
    centre_offset_factor: surface-centroid -> centre shift in radii (pi/4 for a cylinder).
    centroid_sigma_m: floor on the measurement standard deviation (m).
    fx_px: focal length used for the lateral noise model (px).
    keep_outside_map: keep points outside the static map's bounds.
    prior_sigma_k: standard deviations of the pose uncertainty within which a
        point still counts as the static prior's structure (see :func:`detect`).
    """

    height_min_m: float = 0.05
    height_max_m: float = 1.9
    static_margin_m: float = 0.15
    cluster_cell_m: float = 0.1
    min_points: int = 5
    max_extent_m: float = 1.2
    min_radius_m: float = 0.05
    centre_offset_factor: float = math.pi / 4.0
    centroid_sigma_m: float = 0.02
    fx_px: float = KINECT_FX_PX
    keep_outside_map: bool = False
    prior_sigma_k: float = 2.0

    def validate(self) -> None:
        if not self.height_max_m > self.height_min_m:
            raise ValueError(f"height_max_m must be > height_min_m, got {self.height_min_m}, "
                             f"{self.height_max_m}")
        for name in ("cluster_cell_m", "max_extent_m", "fx_px"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        for name in ("static_margin_m", "min_radius_m", "centroid_sigma_m",
                     "centre_offset_factor", "prior_sigma_k"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v!r}")
        if self.min_points < 1:
            raise ValueError(f"min_points must be >= 1, got {self.min_points}")


def points_from_depth(depth_m: np.ndarray, intrinsics: CameraIntrinsics,
                      T_world_cam: np.ndarray, stride: int = 1) -> np.ndarray:
    """World-frame (N, 3) points of a depth image (m); NaN / zero pixels dropped.

    ``T_world_cam`` is the 4x4 pose of the optical frame in the world
    (``T_world_base @ camera_in_base``). See :func:`apfnav.robot.camera.depth_to_points`.
    """
    T = np.asarray(T_world_cam, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"T_world_cam must be 4x4, got shape {T.shape}")
    return depth_to_points(depth_m, intrinsics, T, stride=stride)


def static_explained_mask(static_map: GridMap, margin_m: float) -> np.ndarray:
    """(rows, cols) bool: cells within ``margin_m`` of an occupied cell (incl. occupied).

    Whole-map reference of what :func:`detect` checks per point: centre-to-centre
    distance by ``scipy.ndimage.distance_transform_edt``.
    """
    occ = static_map.occupied
    if not occ.any():
        return np.zeros_like(occ)
    return ndimage.distance_transform_edt(~occ) * static_map.resolution_m <= margin_m + 1e-9


class StaticPrior:
    """The prior map's static structure, as a distance field for :func:`detect`.

    ``distance_m[row, col]``: distance (m) from the cell centre to the nearest
    occupied cell centre of ``grid`` (0 on occupied cells; ``inf`` everywhere if
    nothing is occupied), by ``scipy.ndimage.distance_transform_edt``, computed
    once (the prior does not change; build it once per session).
    """

    def __init__(self, grid: GridMap) -> None:
        self.grid = grid
        occ = np.asarray(grid.occupied, dtype=bool)
        if occ.any():
            self.distance_m = ndimage.distance_transform_edt(~occ) * grid.resolution_m
        else:
            self.distance_m = np.full(occ.shape, np.inf)

    def distance_at(self, xy_m: np.ndarray) -> np.ndarray:
        """(N,) distance (m) of the cells of points ``xy_m`` (N, 2) to the prior's
        structure; ``inf`` outside the grid."""
        xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        out = np.full(len(xy), np.inf)
        if len(xy) == 0:
            return out
        cells = self.grid.world_to_cell(xy)
        col, row = cells[:, 0], cells[:, 1]
        inb = (col >= 0) & (col < self.grid.cols) & (row >= 0) & (row < self.grid.rows)
        out[inb] = self.distance_m[row[inb], col[inb]]
        return out


def _near_occupied(static_map: GridMap, row: np.ndarray, col: np.ndarray,
                   margin_m: float) -> np.ndarray:
    """(K,) bool: cell (row, col) has an occupied cell within ``margin_m`` (centre to centre).

    Only the distinct cells that points fall in are examined, each against the
    disc of offsets ``dr^2 + dc^2 <= (margin / resolution)^2``: the cost grows
    with the points, not with the map, and nothing is cached, so a costmap that
    changes every frame is fine. Same cells as thresholding the Euclidean
    distance transform (:func:`static_explained_mask`).
    """
    occ = static_map.occupied
    rows, cols = occ.shape
    flat = row * cols + col
    touched = np.zeros(rows * cols, dtype=bool)
    touched[flat] = True
    uniq = np.flatnonzero(touched)  # distinct cells without a sort
    ur, uc = np.divmod(uniq, cols)
    m = int(math.floor(margin_m / static_map.resolution_m + 1e-9))
    hit = occ[ur, uc].copy()
    for dr in range(-m, m + 1):
        for dc in range(-m, m + 1):
            if (dr == 0 and dc == 0) or dr * dr + dc * dc > (margin_m / static_map.resolution_m
                                                              ) ** 2 + 1e-9:
                continue
            r, c = ur + dr, uc + dc
            ok = ~hit & (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
            hit[ok] = occ[r[ok], c[ok]]
    touched[uniq] = hit
    return touched[flat]


def detect(points_world: np.ndarray, static_map: GridMap | None,
           sensor_xy_m: np.ndarray, params: DetectorParams | None = None,
           static_prior: StaticPrior | GridMap | None = None, pose_sigma_m: float = 0.0,
           pose_sigma_rad: float = 0.0) -> list[Detection]:
    """Cluster world points not explained by the static map into detections.

    Parameters
    ----------
    points_world: (N, 3) world points (m); rows with NaN/inf are ignored. N = 0 is fine.
    static_map: the known static map, or ``None`` to keep every point in the band.
    sensor_xy_m: (2,) sensor position in the world plane (m), for range and
        measurement covariance.
    params: :class:`DetectorParams`.
    static_prior: the prior map's static structure (a :class:`StaticPrior`, or a
        :class:`GridMap` turned into one per call), or ``None``. A point whose
        distance to it is at most
        ``static_margin_m + prior_sigma_k (pose_sigma_m + range pose_sigma_rad)``
        is static: consistent with a prior occupied cell seen from a pose that is
        wrong by the localisation uncertainty (a position error moves every point
        by up to it, a heading error by ``range * angle``).
    pose_sigma_m: the caller's position standard deviation of the sensor pose (m, >= 0).
    pose_sigma_rad: the caller's heading standard deviation (rad, >= 0).

    Returns
    -------
    list of :class:`Detection`, largest cluster first; empty if nothing moves.
    """
    p = params if params is not None else DetectorParams()
    p.validate()
    pts = np.asarray(points_world, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points_world must have shape (N, 3), got {pts.shape}")
    sensor = np.asarray(sensor_xy_m, dtype=float).reshape(-1)
    if sensor.shape != (2,) or not np.all(np.isfinite(sensor)):
        raise ValueError(f"sensor_xy_m must be a finite (2,) array, got {sensor_xy_m!r}")
    for name, v in (("pose_sigma_m", pose_sigma_m), ("pose_sigma_rad", pose_sigma_rad)):
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be >= 0, got {v!r}")
    z = pts[:, 2]
    xy = pts[(z > p.height_min_m) & (z < p.height_max_m), :2]  # NaN z compares False
    fin = np.isfinite(xy[:, 0]) & np.isfinite(xy[:, 1])
    if not fin.all():
        xy = xy[fin]
    if static_map is not None and len(xy):
        cells = static_map.world_to_cell(xy)
        col, row = cells[:, 0], cells[:, 1]
        inb = (col >= 0) & (col < static_map.cols) & (row >= 0) & (row < static_map.rows)
        explained = np.zeros(len(xy), dtype=bool)
        explained[inb] = _near_occupied(static_map, row[inb], col[inb], p.static_margin_m)
        drop = explained | (~inb if not p.keep_outside_map else False)
        xy = xy[~drop]
    if static_prior is not None and len(xy):
        prior = static_prior if isinstance(static_prior, StaticPrior) else StaticPrior(
            static_prior)
        rng_m = np.hypot(xy[:, 0] - sensor[0], xy[:, 1] - sensor[1])
        margin = p.static_margin_m + p.prior_sigma_k * (pose_sigma_m + rng_m * pose_sigma_rad)
        xy = xy[~(prior.distance_at(xy) <= margin + 1e-9)]
    if len(xy) < p.min_points:
        return []
    return _clusters_to_detections(xy, sensor, p)


def _clusters_to_detections(xy: np.ndarray, sensor: np.ndarray,
                            p: DetectorParams) -> list[Detection]:
    lo = xy.min(axis=0)
    ij = np.floor((xy - lo) / p.cluster_cell_m).astype(np.int64)
    shape = tuple(ij.max(axis=0) + 1)
    if shape[0] * shape[1] > 16_000_000:
        raise ValueError(f"points span {shape} clustering cells; raise cluster_cell_m "
                         f"(got {p.cluster_cell_m}) or crop points_world")
    occ = np.zeros(shape, dtype=bool)
    occ[ij[:, 0], ij[:, 1]] = True
    lab, n = ndimage.label(occ, structure=np.ones((3, 3), dtype=bool))
    pl = lab[ij[:, 0], ij[:, 1]]  # 1..n
    counts = np.bincount(pl, minlength=n + 1)
    big = counts >= p.min_points
    big[0] = False
    sel = big[pl]
    if not sel.any():
        return []
    xy, pl = xy[sel], pl[sel]
    # one sort by label, then per-cluster reductions over contiguous runs
    order = np.argsort(pl, kind="stable")
    xs, pls = xy[order], pl[order]
    starts = np.concatenate([[0], np.flatnonzero(np.diff(pls)) + 1])
    ids = pls[starts]
    cnt = np.diff(np.concatenate([starts, [len(pls)]]))
    mean = np.add.reduceat(xs, starts, axis=0) / cnt[:, None]
    lo_xy = np.minimum.reduceat(xs, starts, axis=0)
    hi_xy = np.maximum.reduceat(xs, starts, axis=0)
    ext = hi_xy - lo_xy
    ray = mean - sensor
    rng = np.hypot(ray[:, 0], ray[:, 1])
    u = ray / np.maximum(rng, 1e-9)[:, None]
    # lateral coordinate of each point across its cluster's viewing ray
    k = np.repeat(np.arange(len(ids)), cnt)
    lat = (xs[:, 0] - sensor[0]) * -u[k, 1] + (xs[:, 1] - sensor[1]) * u[k, 0]
    lat_w = np.maximum.reduceat(lat, starts) - np.minimum.reduceat(lat, starts)
    ok = ext.max(axis=1) <= p.max_extent_m
    if not ok.any():
        return []
    ids, mean, ext, u, cnt, lat_w = ids[ok], mean[ok], ext[ok], u[ok], cnt[ok], lat_w[ok]
    radius = np.maximum(0.5 * lat_w, p.min_radius_m)
    centre = mean + (p.centre_offset_factor * radius)[:, None] * u
    crange = np.hypot(centre[:, 0] - sensor[0], centre[:, 1] - sensor[1])
    cov = measurement_covariance(centre, sensor, p.centroid_sigma_m, p.fx_px)
    order = np.argsort(-cnt, kind="stable")
    return [Detection(centroid_m=centre[i].copy(), extent_m=ext[i].copy(),
                      covariance=cov[i].copy(), n_points=int(cnt[i]),
                      range_m=float(crange[i]), radius_m=float(radius[i]))
            for i in order]
