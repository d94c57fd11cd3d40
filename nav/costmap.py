"""Log-odds occupancy costmap updated from 2-D obstacle points by ray casting.

Each :meth:`Costmap.update` takes the obstacle points seen in one sensor frame
(world x, y in m, already cut to the obstacle height band) and the sensor's
position, and applies the inverse sensor model of an occupancy grid
(Thrun, Burgard, Fox, *Probabilistic Robotics*, ch. 9.2):

* every cell holding an end point within ``range_max_m`` gets ``+hit_log_odds``;
* every cell a ray passes *before* its end point gets ``miss_log_odds`` (< 0),
  once per update, unless some end point hit it in the same update; rays to
  points beyond ``range_max_m`` clear only up to ``range_max_m`` and mark nothing
  (as ROS costmap_2d's ``raytrace_range`` / ``obstacle_range``);
* log-odds are clamped to ``[min_log_odds, max_log_odds]`` so that a cell can
  flip back quickly when a mover leaves it.

A cell is occupied when its log-odds exceed ``occupied_log_odds`` or it is in
the known static map; clearing never removes known cells.

Hygiene against a drifted pose (issue 14):

* **Prior-consistent marking.** With ``pose_sigma_m > 0`` an end point whose cell
  lies within ``prior_k_sigma * pose_sigma_m + resolution / 2`` (centre to centre)
  of a known cell is taken for the known wall seen from a pose that is off by
  up to ``k sigma``: it marks nothing and does not clear its own cell (the ray
  before it still clears). The distance to the known map is one exact EDT of
  ``~known``, computed on first use.
* **Clearing by looking through.** A learned (phantom) cell on a ray to a
  farther end point gets ``miss_log_odds`` once per update; from the clamp
  ``max_log_odds`` it is free again after
  ``ceil((max_log_odds - occupied_log_odds) / -miss_log_odds)`` updates (8 at the
  defaults), from a single hit after ``ceil((hit - occupied) / -miss)`` (1).
* **Reset around the robot** (:meth:`Costmap.reset_radius`): the recovery's
  "clear costmap" behaviour forgets learned cells within a radius and keeps the
  prior map.

Rays are traced with a vectorised DDA: a ray spanning ``n`` cells along its
major axis is sampled at ``n`` equal steps, one cell per step (the cells
Bresenham's algorithm picks, up to tie-breaking). End points are first merged
by cell and each ray is traced to its end cell's centre (a shift of at most
half a cell), so the cost is O(unique end cells x ray length), not O(points);
a ray grazing a wall face can then cut a corner of a wall cell (about 0.2 %
of the cleared cells in a Kinect frame of the u_trap scenario), which the hits
of the same frame and the known map override.

Cells follow :mod:`apfnav.nav.grid`: ``grid[row, col]``, ``(0, 0)`` top-left,
``origin_m`` the lower-left corner.
"""

from __future__ import annotations

import math

import numpy as np
from apfnav.nav.grid import GridMap, world_to_cell


def disc_offsets(radius_cells: float) -> np.ndarray:
    """(K, 2) integer (drow, dcol) offsets with ``drow^2 + dcol^2 <= radius_cells^2``."""
    n = int(math.floor(radius_cells))
    d = np.arange(-n, n + 1)
    dr, dc = np.meshgrid(d, d, indexing="ij")
    keep = dr * dr + dc * dc <= radius_cells * radius_cells + 1e-9
    return np.stack([dr[keep], dc[keep]], axis=1)


def dilate(mask: np.ndarray, radius_cells: float) -> np.ndarray:
    """Binary dilation of a (rows, cols) bool mask by a disc of ``radius_cells``.

    Cells whose centre is within ``radius_cells`` (centre to centre) of a True
    cell become True. Implemented as the OR of shifted copies over the disc's
    boundary-row spans (one shift per disc row and column extent), so the cost
    is O(rows x cols x radius).
    """
    mask = np.asarray(mask, dtype=bool)
    if radius_cells < 1.0 or not mask.any():
        return mask.copy()
    n = int(math.floor(radius_cells))
    rows, cols = mask.shape
    # Horizontal runs: for each row offset dr, the disc spans |dc| <= w(dr).
    # First build H[k] = OR of mask shifted by dc in [-k, k] (incrementally), then
    # OR H[w(dr)] shifted by dr.
    widths = [int(math.floor(math.sqrt(max(radius_cells ** 2 - dr * dr, 0.0)) + 1e-9))
              for dr in range(n + 1)]
    h = [mask]
    cur = mask
    for k in range(1, n + 1):
        nxt = cur.copy()
        if k < cols:
            nxt[:, k:] |= mask[:, :-k]
            nxt[:, :-k] |= mask[:, k:]
        cur = nxt
        h.append(cur)
    out = h[widths[0]].copy()
    for dr in range(1, n + 1):
        if dr >= rows:
            break
        hw = h[widths[dr]]
        out[dr:, :] |= hw[:-dr, :]
        out[:-dr, :] |= hw[dr:, :]
    return out


class Costmap:
    """Occupancy costmap with a version counter and cached inflation.

    Parameters
    ----------
    shape:
        ``(rows, cols)`` of the grid.
    resolution_m:
        Cell edge (m).
    origin_m:
        World (x, y) of the grid's lower-left corner (m).
    known:
        Static map known in advance (same shape); its cells are always occupied.
    hit_log_odds, miss_log_odds:
        Log-odds increments for an end point / a traversed cell.
    occupied_log_odds:
        Threshold above which a cell counts as occupied.
    min_log_odds, max_log_odds:
        Clamping bounds.
    range_max_m:
        Sensor range: end points farther than this clear up to it and mark nothing.
    prior_k_sigma:
        End points within ``prior_k_sigma * pose_sigma_m`` of a known cell are not
        marked (see the module docstring and :meth:`update`).

    Attributes
    ----------
    log_odds: (rows, cols) float32.
    observed: (rows, cols) bool, cells touched by any ray or end point.
    version: int, incremented whenever the occupied set changes.
    last_added, last_removed: (rows, cols) bool, cells that became occupied /
        free in the latest update.
    """

    def __init__(
        self,
        shape: tuple[int, int],
        resolution_m: float,
        origin_m: tuple[float, float] = (0.0, 0.0),
        *,
        known: GridMap | np.ndarray | None = None,
        hit_log_odds: float = 0.85,
        miss_log_odds: float = -0.4,
        occupied_log_odds: float = 0.5,
        min_log_odds: float = -2.0,
        max_log_odds: float = 3.5,
        range_max_m: float = 4.0,
        prior_k_sigma: float = 2.0,
    ) -> None:
        rows, cols = int(shape[0]), int(shape[1])
        if rows < 1 or cols < 1:
            raise ValueError(f"shape must be positive, got {shape!r}")
        if not (math.isfinite(resolution_m) and resolution_m > 0):
            raise ValueError(f"resolution_m must be > 0, got {resolution_m!r}")
        if not hit_log_odds > 0:
            raise ValueError(f"hit_log_odds must be > 0, got {hit_log_odds!r}")
        if not miss_log_odds < 0:
            raise ValueError(f"miss_log_odds must be < 0, got {miss_log_odds!r}")
        if not min_log_odds < occupied_log_odds < max_log_odds:
            raise ValueError("need min_log_odds < occupied_log_odds < max_log_odds, got "
                             f"{min_log_odds}, {occupied_log_odds}, {max_log_odds}")
        if not range_max_m > 0:
            raise ValueError(f"range_max_m must be > 0, got {range_max_m!r}")
        if not (math.isfinite(prior_k_sigma) and prior_k_sigma >= 0):
            raise ValueError(f"prior_k_sigma must be >= 0, got {prior_k_sigma!r}")
        self.resolution_m = float(resolution_m)
        self.origin_m = (float(origin_m[0]), float(origin_m[1]))
        self.hit_log_odds = float(hit_log_odds)
        self.miss_log_odds = float(miss_log_odds)
        self.occupied_log_odds = float(occupied_log_odds)
        self.min_log_odds = float(min_log_odds)
        self.max_log_odds = float(max_log_odds)
        self.range_max_m = float(range_max_m)
        self.prior_k_sigma = float(prior_k_sigma)
        self._known_dist_m: np.ndarray | None = None
        self.last_prior_matched = 0
        """End points of the latest update not marked because they match the prior."""
        self.log_odds = np.zeros((rows, cols), np.float32)
        self.observed = np.zeros((rows, cols), bool)
        if known is None:
            self.known = np.zeros((rows, cols), bool)
        else:
            k = known.occupied if isinstance(known, GridMap) else np.asarray(known, bool)
            if k.shape != (rows, cols):
                raise ValueError(f"known map shape {k.shape} != costmap shape {(rows, cols)}")
            self.known = k.copy()
        self._occupied = self.known.copy()
        self.version = 0
        self.last_added = np.zeros((rows, cols), bool)
        self.last_removed = np.zeros((rows, cols), bool)
        self._inflated: dict[float, tuple[int, np.ndarray]] = {}

    # ------------------------------------------------------------------ construction
    @classmethod
    def like(cls, grid: GridMap, *, known: bool = True, **kw: float) -> Costmap:
        """A costmap with ``grid``'s shape and placement; ``known=True`` uses its cells
        as the known static map, ``False`` starts empty."""
        return cls(grid.shape, grid.resolution_m, grid.origin_m,
                   known=grid if known else None, **kw)

    # ------------------------------------------------------------------ properties
    @property
    def shape(self) -> tuple[int, int]:
        return self.log_odds.shape  # type: ignore[return-value]

    @property
    def occupied(self) -> np.ndarray:
        """(rows, cols) bool: known cells or log-odds above the threshold (read-only)."""
        v = self._occupied.view()
        v.flags.writeable = False
        return v

    def probability(self) -> np.ndarray:
        """Occupancy probability ``1 - 1 / (1 + exp(l))`` per cell (known cells: 1)."""
        p = 1.0 - 1.0 / (1.0 + np.exp(self.log_odds.astype(float)))
        p[self.known] = 1.0
        return p

    def as_grid(self) -> GridMap:
        """The occupied cells as a :class:`GridMap` (a copy)."""
        return GridMap(self._occupied.copy(), self.resolution_m, self.origin_m)

    def _window(self, p: np.ndarray, radius_m: float) -> tuple[int, int, int, int]:
        """Half-open cell window ``(c0, c1, r0, r1)`` covering the disc of ``radius_m``
        around world point ``p`` (one cell of margin), clipped to the grid (may be empty)."""
        rows, cols = self.shape
        c = self.world_to_cell(p)
        n = int(math.ceil(radius_m / self.resolution_m)) + 1
        return (max(int(c[0]) - n, 0), min(int(c[0]) + n + 1, cols),
                max(int(c[1]) - n, 0), min(int(c[1]) + n + 1, rows))

    def obstacle_points_near(self, xy_m: tuple[float, float] | np.ndarray, radius_m: float
                             ) -> np.ndarray:
        """(M, 2) world centres of the occupied cells within ``radius_m`` of ``xy_m``
        (for the local controller's repulsion). Looks only at the bounding window."""
        if not radius_m >= 0:
            raise ValueError(f"radius_m must be >= 0, got {radius_m!r}")
        rows = self.shape[0]
        p = np.asarray(xy_m, float).reshape(2)
        c0, c1, r0, r1 = self._window(p, radius_m)
        if c0 >= c1 or r0 >= r1:
            return np.zeros((0, 2))
        rr, cc = np.nonzero(self._occupied[r0:r1, c0:c1])
        if len(rr) == 0:
            return np.zeros((0, 2))
        x = self.origin_m[0] + (cc + c0 + 0.5) * self.resolution_m
        y = self.origin_m[1] + (rows - (rr + r0) - 0.5) * self.resolution_m
        keep = np.hypot(x - p[0], y - p[1]) <= radius_m
        return np.stack([x[keep], y[keep]], axis=1)

    def changed_since(self, version: int) -> bool:
        """True when the occupied set changed after ``version`` was read."""
        return self.version > version

    # ------------------------------------------------------------------ geometry
    def _continuous(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World (N, 2) -> continuous (u, w) in cells from the lower-left corner."""
        u = (xy[:, 0] - self.origin_m[0]) / self.resolution_m
        w = (xy[:, 1] - self.origin_m[1]) / self.resolution_m
        return u, w

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) world (x, y) -> (..., 2) integer (col, row), as in :mod:`apfnav.nav.grid`."""
        return world_to_cell(xy, self.shape[0], self.resolution_m, self.origin_m)

    # ------------------------------------------------------------------ update
    def update(self, points_xy_m: np.ndarray, sensor_xy_m: tuple[float, float] | np.ndarray,
               range_max_m: float | None = None, pose_sigma_m: float = 0.0, *,
               protect: np.ndarray | None = None) -> int:
        """Mark end points and clear along rays from the sensor; returns the new version.

        Parameters
        ----------
        points_xy_m:
            (N, 2) obstacle points in the world frame (m); non-finite rows are
            dropped; N may be 0.
        sensor_xy_m:
            (2,) sensor position in the world frame (m).
        range_max_m:
            Override of the costmap's sensor range for this update.
        pose_sigma_m:
            Position standard deviation of the pose the points were projected
            from (m; e.g. ``sqrt(max eig)`` of the localizer's xy covariance, or an
            odometry drift bound). End points within ``prior_k_sigma *
            pose_sigma_m`` (+ half a cell) of a known cell mark nothing. 0 = off.
        protect:
            Optional (rows, cols) bool: cells the rays of this update do not clear
            (e.g. the cells of this frame's obstacle points, grown by a cell: a wall
            face crossed by the grazing rays to the wall farther on). End cells are
            marked as usual.
        """
        if not (math.isfinite(pose_sigma_m) and pose_sigma_m >= 0):
            raise ValueError(f"pose_sigma_m must be >= 0, got {pose_sigma_m!r}")
        return self._trace(points_xy_m, sensor_xy_m, range_max_m, mark=True,
                           prior_tol_m=self.prior_k_sigma * pose_sigma_m, protect=protect)

    def clear_rays(self, free_xy_m: np.ndarray, sensor_xy_m: tuple[float, float] | np.ndarray,
                   range_max_m: float | None = None, *,
                   protect: np.ndarray | None = None) -> int:
        """Clear along rays to points seen to be free (e.g. pixels with no return, put
        at ``range_max``), including their end cells, except the ``protect`` cells
        (as in :meth:`update`); marks nothing."""
        return self._trace(free_xy_m, sensor_xy_m, range_max_m, mark=False, protect=protect)

    def known_distance_m(self) -> np.ndarray:
        """(rows, cols) distance from each cell centre to the nearest known cell's
        centre (m; ``inf`` everywhere without a known map). Exact EDT, cached."""
        if self._known_dist_m is None:
            if self.known.any():
                from scipy import ndimage
                d = ndimage.distance_transform_edt(~self.known) * self.resolution_m
            else:
                d = np.full(self.shape, np.inf)
            self._known_dist_m = d.astype(np.float32)
        return self._known_dist_m

    def _trace(self, points_xy_m: np.ndarray, sensor_xy_m: tuple[float, float] | np.ndarray,
               range_max_m: float | None, mark: bool, prior_tol_m: float = 0.0,
               protect: np.ndarray | None = None) -> int:
        pts = np.asarray(points_xy_m, float).reshape(-1, 2)
        pts = pts[np.isfinite(pts).all(axis=1)]
        s = np.asarray(sensor_xy_m, float).reshape(2)
        rmax = self.range_max_m if range_max_m is None else float(range_max_m)
        rows, cols = self.shape
        if len(pts) == 0:
            return self.version
        d = pts - s
        dist = np.hypot(d[:, 0], d[:, 1])
        beyond = dist > rmax
        hit = (dist <= rmax) & mark
        # rays beyond range end at range_max along the same direction
        ends = pts.copy()
        if beyond.any():
            ends[beyond] = s + d[beyond] * (rmax / dist[beyond])[:, None]
        clear_last = ~hit  # a ray that marks nothing also clears its end cell

        u_end, w_end = self._continuous(ends)
        ce = np.floor(u_end).astype(np.int64)
        re = np.floor(w_end).astype(np.int64)  # row counted from the bottom
        self.last_prior_matched = 0
        if prior_tol_m > 0 and hit.any() and self.known.any():
            # the known wall seen from a drifted pose: mark nothing, keep the end cell
            inb_all = (ce >= 0) & (ce < cols) & (re >= 0) & (re < rows)
            kd = np.full(len(pts), np.inf)
            kd[inb_all] = self.known_distance_m()[rows - 1 - re[inb_all], ce[inb_all]]
            matched = hit & (kd <= prior_tol_m + 0.5 * self.resolution_m)
            self.last_prior_matched = int(matched.sum())
            hit = hit & ~matched
        hit_cells = np.zeros((rows, cols), bool)
        inb = hit & (ce >= 0) & (ce < cols) & (re >= 0) & (re < rows)
        hit_cells[rows - 1 - re[inb], ce[inb]] = True

        # one ray per unique (end cell, clears-its-end) pair, traced to the cell centre
        key = (re * (cols + 2) + ce) * 2 + clear_last.astype(np.int64)
        _, first = np.unique(key, return_index=True)
        ce_u, re_u, last_u = ce[first], re[first], clear_last[first]
        u0, w0 = self._continuous(s[None, :])
        u0, w0 = float(u0[0]), float(w0[0])
        du = ce_u + 0.5 - u0
        dw = re_u + 0.5 - w0
        n = np.maximum(np.ceil(np.maximum(np.abs(du), np.abs(dw))).astype(np.int64), 1)
        steps = n + last_u.astype(np.int64)  # sample k = 0..n-1 (and k = n for clearing rays)
        total = int(steps.sum())
        offs = np.arange(total, dtype=np.float64)
        offs -= np.repeat((np.cumsum(steps) - steps).astype(np.float64), steps)
        # sample k of ray i: (u0, w0) + k * (du_i, dw_i) / n_i
        cu = np.floor(offs * np.repeat(du / n, steps) + u0).astype(np.int64)
        cw = np.floor(offs * np.repeat(dw / n, steps) + w0).astype(np.int64)
        ok = (cu >= 0) & (cu < cols) & (cw >= 0) & (cw < rows)
        free_cells = np.zeros((rows, cols), bool)
        free_cells.ravel()[(rows - 1 - cw[ok]) * cols + cu[ok]] = True
        free_cells &= ~hit_cells
        if protect is not None:
            free_cells &= ~np.asarray(protect, bool)

        lo = self.log_odds
        lo[free_cells] += self.miss_log_odds
        lo[hit_cells] += self.hit_log_odds
        np.clip(lo, self.min_log_odds, self.max_log_odds, out=lo)
        self.observed |= free_cells | hit_cells
        return self._refresh()

    def decay(self, dt_s: float, half_life_s: float) -> int:
        """Fade sensed evidence towards unknown: ``l <- l * 2^(-dt / half_life)``.

        Stale marks left by movers that were mapped before being tracked (or by
        obstacles that went away out of view) drop below the occupied threshold
        after ``half_life * log2(l / occupied_log_odds)`` seconds; known cells are
        unaffected. ``half_life_s <= 0`` disables it. Returns the new version.
        """
        if not (math.isfinite(dt_s) and dt_s >= 0):
            raise ValueError(f"dt_s must be >= 0, got {dt_s!r}")
        if half_life_s <= 0 or dt_s == 0:
            return self.version
        self.log_odds *= np.float32(2.0 ** (-dt_s / half_life_s))
        return self._refresh()

    def reset_radius(self, xy_m: tuple[float, float] | np.ndarray, radius_m: float) -> int:
        """Forget the sensed evidence of the cells whose centre is within ``radius_m``
        of ``xy_m`` (log-odds back to 0, not observed); known cells stay occupied.

        Nav2's ``ClearCostmapAroundRobot`` recovery (``reset_distance``), but a disc
        rather than a square. Returns the new version.
        """
        if not (math.isfinite(radius_m) and radius_m >= 0):
            raise ValueError(f"radius_m must be >= 0, got {radius_m!r}")
        rows = self.shape[0]
        p = np.asarray(xy_m, float).reshape(2)
        c0, c1, r0, r1 = self._window(p, radius_m)
        if c0 >= c1 or r0 >= r1:
            return self.version
        cc, rr = np.meshgrid(np.arange(c0, c1), np.arange(r0, r1))
        x = self.origin_m[0] + (cc + 0.5) * self.resolution_m
        y = self.origin_m[1] + (rows - rr - 0.5) * self.resolution_m
        inside = np.hypot(x - p[0], y - p[1]) <= radius_m
        self.log_odds[rr[inside], cc[inside]] = 0.0
        self.observed[rr[inside], cc[inside]] = False
        return self._refresh()

    def mark_unobserved_ahead(self, pose: tuple[float, float, float] | np.ndarray,
                              fov_rad: float, range_m: float, start_m: float = 0.0,
                              log_odds: float | None = None) -> int:
        """Mark the never-observed cells of a sector ahead as occupied (learned).

        For a depth sensor with minimum range ``range_m`` (a Kinect's 0.8 m), cells in
        the sector ``|bearing - theta| <= fov_rad / 2``, ``start_m <= r <= range_m``
        that no ray has crossed cannot be verified from here: a wall can stand there
        unseen. They are set to ``log_odds`` (default ``occupied_log_odds +
        hit_log_odds``, one hit's worth: the first look through them from farther
        away clears them again); each ray of the sector stops at its first observed
        occupied cell; observed and known cells are left alone. Returns the new
        version. Used by the recovery's back-up (:mod:`apfnav.nav.recovery`).
        """
        if not (math.isfinite(range_m) and range_m > 0):
            raise ValueError(f"range_m must be > 0, got {range_m!r}")
        value = np.float32(self.occupied_log_odds + self.hit_log_odds
                           if log_odds is None else log_odds)
        rows, cols = self.shape
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        n_rays = max(int(math.ceil(fov_rad * range_m / (0.5 * self.resolution_m))), 2)
        radii = np.arange(max(start_m, 0.0), range_m + 1e-9, 0.5 * self.resolution_m)
        for b in th + np.linspace(-0.5 * fov_rad, 0.5 * fov_rad, n_rays):
            px = x + radii * math.cos(b)
            py = y + radii * math.sin(b)
            col = np.floor((px - self.origin_m[0]) / self.resolution_m).astype(np.int64)
            row = rows - 1 - np.floor((py - self.origin_m[1]) / self.resolution_m
                                      ).astype(np.int64)
            ok = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
            col, row = col[ok], row[ok]
            stop = self._occupied[row, col] & (self.observed[row, col] | self.known[row, col])
            if stop.any():
                k = int(np.argmax(stop))
                col, row = col[:k], row[:k]
            blind = ~self.observed[row, col] & ~self.known[row, col]
            self.log_odds[row[blind], col[blind]] = np.maximum(
                self.log_odds[row[blind], col[blind]], value)
        return self._refresh()

    def blind_unobserved(self, xy_m: tuple[float, float] | np.ndarray, range_m: float,
                         keep_radius_m: float) -> np.ndarray:
        """(rows, cols) bool: never-observed, not known cells with centres within
        ``range_m`` of ``xy_m`` but farther than ``keep_radius_m`` (the robot's own
        footprint). For a depth sensor with minimum range ``range_m`` these cannot be
        observed from here: a wall may stand there unseen."""
        rows, cols = self.shape
        out = np.zeros((rows, cols), bool)
        p = np.asarray(xy_m, float).reshape(2)
        c = self.world_to_cell(p)
        n = int(math.ceil(range_m / self.resolution_m)) + 1
        c0, c1 = max(int(c[0]) - n, 0), min(int(c[0]) + n + 1, cols)
        r0, r1 = max(int(c[1]) - n, 0), min(int(c[1]) + n + 1, rows)
        if c0 >= c1 or r0 >= r1:
            return out
        cc, rr = np.meshgrid(np.arange(c0, c1), np.arange(r0, r1))
        x = self.origin_m[0] + (cc + 0.5) * self.resolution_m
        y = self.origin_m[1] + (rows - rr - 0.5) * self.resolution_m
        d = np.hypot(x - p[0], y - p[1])
        win = (d <= range_m) & (d > keep_radius_m)
        win &= ~self.observed[r0:r1, c0:c1] & ~self.known[r0:r1, c0:c1]
        out[r0:r1, c0:c1] = win
        return out

    def learned(self) -> np.ndarray:
        """(rows, cols) bool: occupied cells that are not in the known map."""
        return self._occupied & ~self.known

    def reset(self) -> None:
        """Forget all sensed evidence (the known map stays)."""
        self.log_odds[:] = 0.0
        self.observed[:] = False
        self._refresh()

    def _refresh(self) -> int:
        occ = self.known | (self.log_odds > self.occupied_log_odds)
        added = occ & ~self._occupied
        removed = self._occupied & ~occ
        if added.any() or removed.any():
            self.version += 1
            self._occupied = occ
            self.last_added, self.last_removed = added, removed
        else:
            self.last_added = np.zeros_like(occ)
            self.last_removed = np.zeros_like(occ)
        return self.version

    # ------------------------------------------------------------------ inflation
    def inflated(self, radius_m: float) -> np.ndarray:
        """(rows, cols) bool: occupied cells dilated by a disc of ``radius_m``.

        A cell is marked when its centre is within ``radius_m`` of an occupied
        cell's centre. Cached until the next change of the occupied set.
        """
        if not (math.isfinite(radius_m) and radius_m >= 0):
            raise ValueError(f"radius_m must be >= 0, got {radius_m!r}")
        cached = self._inflated.get(radius_m)
        if cached is not None and cached[0] == self.version:
            return cached[1]
        out = dilate(self._occupied, radius_m / self.resolution_m)
        out.flags.writeable = False
        self._inflated[radius_m] = (self.version, out)
        return out

    def inflated_grid(self, radius_m: float) -> GridMap:
        """:meth:`inflated` as a :class:`GridMap` (a copy)."""
        return GridMap(self.inflated(radius_m).copy(), self.resolution_m, self.origin_m)
