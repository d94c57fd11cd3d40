"""Distance field, robot-radius inflation and the bidirectional potential.

The potential of the source paper over grid cells ``x`` is

    U(x) = g / D(x, a) + g / D(x, b) - gamma / D(x, c)

with ``a`` the start, ``b`` the destination (Euclidean distance between cell
centres, in cells) and ``D(x, c)`` the distance from ``x`` to the nearest obstacle
of the *inflated* map. It is high near the two end points and low near obstacles.
Singularities are guarded: ``U(a) = U(b) = +inf`` and ``D(x, c)`` is clamped to
``d_min`` (default 0.5 cell) so cells touching an obstacle stay finite.

Everything that depends only on the map is built once per map (and robot radius)
by :func:`inflate` and reused by every query and every level of the midpoint
recursion; the query-dependent attractive terms are evaluated lazily, only on the
cells the threshold search touches. What the map part costs depends on the radius:

* ``radius_cells > 0``: the inflation must be exact (a robot of diameter ``w``
  passes a gap ``w`` cells wide and no narrower), so the exact Euclidean distance
  transform (EDT) is computed -- Felzenszwalb & Huttenlocher ("Distance transforms
  of sampled functions", Theory of Computing 8, 2012), compiled in nav/_native.c,
  O(N) in two passes; ``scipy.ndimage.distance_transform_edt`` without the
  extension -- and ``D`` is the exact clearance ``EDT - r``.
* ``radius_cells = 0``: blocked = occupied needs no distance at all, and ``D`` only
  shapes the potential, so it is the chamfer 5-7-11 distance (within -1.7 % / +2.0 %
  of the EDT, integer passes only) capped at ``DISTANCE_CAP_CELLS`` = 16 cells
  (``gamma / D`` <= 1/16 beyond), and computed by 64 x 64 tiles the first time a
  compiled kernel reads a cell of the tile (each tile grown by the cap on every
  side: the same values as the whole-map pass). A query thus pays only for the
  tiles its searches touch. The exact EDT (``distance``, ``clearance``) is still
  there, computed on first access; the planners' minimum-clearance report does
  not need it (:func:`path_min_distance`, exact).
"""

from __future__ import annotations

import numpy as np
from apfnav.nav.grid import GridMap

try:  # compiled kernels (setup.py, optional); pure NumPy/SciPy otherwise
    from apfnav.nav import _native
except ImportError:  # pragma: no cover - exercised only without a C compiler
    _native = None

D_MIN_CELLS = 0.5
DISTANCE_CAP_CELLS = 16.0  # radius 0: D = min(chamfer, cap), computed by tiles on demand
TILE_CELLS = 64  # tile side of the lazy distance (TILE in nav/_native.c)


def _kernel_input(occupied: np.ndarray, use_native: bool | None) -> tuple[np.ndarray, bool]:
    """The (rows, cols) uint8 obstacle grid and whether to use the compiled kernel
    (``use_native`` None: when built; True without the kernel raises ``ValueError``)."""
    occ = _as_u8(occupied)
    if occ.ndim != 2:
        raise ValueError(f"occupied must be 2-D, got shape {occ.shape}")
    native = _native is not None if use_native is None else use_native
    if native and _native is None:
        raise ValueError("use_native=True but nav._native is not built")
    return occ, native


def distance_transform(occupied: np.ndarray, *, use_native: bool | None = None) -> np.ndarray:
    """Euclidean distance from every cell centre to the nearest occupied cell centre.

    Parameters
    ----------
    occupied : (rows, cols) bool array, True = obstacle.
    use_native : force (True) or forbid (False) the compiled kernel; None = use it
        when built.

    Returns
    -------
    (rows, cols) float32 array in cells; 0 on obstacles, ``inf`` everywhere when the
    map has no obstacle.
    """
    occ, native = _kernel_input(occupied, use_native)
    if native:
        out = np.empty(occ.shape, dtype=np.float32)
        _native.edt(occ, occ.shape[0], occ.shape[1], False, out)
        return out
    if not occ.any():
        return np.full(occ.shape, np.inf, dtype=np.float32)
    from scipy import ndimage

    return ndimage.distance_transform_edt(occ == 0).astype(np.float32)


CHAMFER_LOW, CHAMFER_HIGH = 0.9838699, 1.0198039  # chamfer / Euclidean, min and max


def chamfer_distance(occupied: np.ndarray, *, use_native: bool | None = None) -> np.ndarray:
    """Approximate (chamfer 5-7-11) distance from every cell to the nearest occupied cell.

    Two raster passes (Borgefors, "Distance transformations in digital images",
    CVGIP 34, 1986) with integer weights 5 (axial step), 7 (diagonal), 11 (knight
    move), divided by 5. The result is exactly ``min`` over the obstacle cells ``o``
    of the chamfer norm of ``x - o``,

        |(dx, dy)|_c = (5 M + m) / 5        if 2 m <= M
                     = (4 M + 3 m) / 5      otherwise      (M, m = max, min of |dx|, |dy|)

    which is between ``CHAMFER_LOW = 0.98387`` (direction (2, 1)) and
    ``CHAMFER_HIGH = 1.01980`` (direction (5, 1)) times the Euclidean norm: the
    exact EDT to within -1.7 % / +2.0 %, at the cost of two passes of integer
    min/add (no square roots, no parabola envelopes).

    Parameters
    ----------
    occupied : (rows, cols) bool array, True = obstacle.
    use_native : force (True) or forbid (False) the compiled kernel; None = use it
        when built. The NumPy version (one vectorised step per row: the
        in-row scan is ``5 c + cumulative min(d - 5 c)``) gives the same values.

    Returns
    -------
    (rows, cols) float32 array in cells; 0 on obstacles, ``inf`` everywhere when the
    map has no obstacle.
    """
    occ, native = _kernel_input(occupied, use_native)
    out = np.empty(occ.shape, dtype=np.float32)
    if native:
        _native.chamfer(occ, occ.shape[0], occ.shape[1], out)
        return out
    return _chamfer_numpy(occ, out)


_CBIG = 0x3FFFFFFF


def _chamfer_numpy(occ: np.ndarray, out: np.ndarray) -> np.ndarray:
    rows, cols = occ.shape
    d = np.full((rows + 4, cols + 4), _CBIG, dtype=np.int64)
    ramp = 5 * np.arange(cols, dtype=np.int64)

    def mask_terms(v, n1, n2):
        for off, w in ((0, 5), (-1, 7), (1, 7), (-2, 11), (2, 11)):
            np.minimum(v, n1[2 + off:2 + off + cols] + w, out=v)
        for off in (-1, 1):
            np.minimum(v, n2[2 + off:2 + off + cols] + 11, out=v)
        return v

    for r in range(rows):  # forward: rows above, then the left neighbour
        v = np.where(occ[r] != 0, 0, _CBIG).astype(np.int64)
        v = mask_terms(v, d[r + 1], d[r])
        d[r + 2, 2:cols + 2] = np.minimum.accumulate(v - ramp) + ramp
    for r in range(rows - 1, -1, -1):  # backward: rows below, then the right neighbour
        v = mask_terms(d[r + 2, 2:cols + 2].copy(), d[r + 3], d[r + 4])
        rv = v[::-1]
        d[r + 2, 2:cols + 2] = (np.minimum.accumulate(rv - ramp) + ramp)[::-1]
    core = d[2:rows + 2, 2:cols + 2]
    out[...] = np.where(core >= _CBIG // 2, np.float32(np.inf),
                        core.astype(np.float32) * np.float32(0.2))  # as the C kernel
    return out


def _as_u8(a: np.ndarray) -> np.ndarray:
    """uint8 view (no copy) of a contiguous bool/uint8 array, else a converted copy."""
    a = np.asarray(a)
    if a.flags.c_contiguous and a.dtype in (np.bool_, np.uint8):
        return a.view(np.uint8)
    return np.ascontiguousarray(a, dtype=np.uint8)


class InflatedMap:
    """Map-only part of the planning problem, computed once per costmap update.

    Attributes
    ----------
    occupied : (rows, cols) bool, the raw (non-inflated) obstacles.
    blocked : (rows, cols) bool, cells the robot centre may not occupy: raw obstacles,
        cells within the robot radius of one, and cells outside ``allowed``.
    distance : (rows, cols) float32, exact EDT of the raw obstacles (cells, centre to
        centre). Computed on first access when the map was built without it.
    clearance : (rows, cols) float32, distance to the inflated obstacles,
        ``max(distance - radius_cells, 0)`` (cells); on first access when not given.
    potential_distance : (rows, cols) float32, the obstacle distance ``D(x, c)`` that
        the potential's term ``-gamma / D`` uses: the given ``potential_distance``,
        else ``clearance`` (radius > 0); with ``lazy_cap_cells`` (radius 0, from
        :func:`inflate`) ``min(chamfer distance, lazy_cap_cells)``, computed by tiles
        on demand (reading this property computes the missing ones).
    approximate : ``D`` is not the exact clearance (chamfer, possibly capped).
    cap_cells : the cap of ``D`` (``inf`` when not capped).
    radius_cells : robot radius used for the inflation (cells).
    """

    def __init__(self, occupied: np.ndarray, blocked: np.ndarray,
                 distance: np.ndarray | None, clearance: np.ndarray | None,
                 radius_cells: float, *, potential_distance: np.ndarray | None = None,
                 lazy_cap_cells: float | None = None) -> None:
        self.occupied = occupied
        self.blocked = blocked
        self.radius_cells = float(radius_cells)
        self._distance = distance
        self._clearance = clearance
        self.blocked_u8 = _as_u8(blocked)
        self.shape: tuple[int, int] = blocked.shape  # (rows, cols)
        self.derived: dict[str, dict] = {}
        """Products computed from this map by planners (block reductions, coarse
        grids), keyed by kind then by parameter; they live and die with the map."""
        self._base: InflatedMap | None = None
        self._lazy: tuple[np.ndarray, np.ndarray, np.ndarray, int, float] | None = None
        rows, cols = blocked.shape
        tiles = (-(-rows // TILE_CELLS), -(-cols // TILE_CELLS))
        self.approximate = lazy_cap_cells is not None or (potential_distance is not None
                                                          and clearance is None)
        self.cap_cells = float("inf") if lazy_cap_cells is None else float(lazy_cap_cells)
        if lazy_cap_cells is not None:
            if not lazy_cap_cells >= 1:
                raise ValueError(f"lazy_cap_cells must be >= 1, got {lazy_cap_cells!r}")
            self._pd = np.empty((rows, cols), dtype=np.float32)
            self._tiles = np.zeros(tiles, dtype=np.uint8)
            if _native is None:  # no lazy kernels: the whole capped field now
                self._pd = np.minimum(chamfer_distance(occupied, use_native=False),
                                      np.float32(self.cap_cells))
                self._tiles[:] = 1
        else:
            if potential_distance is None:
                if clearance is None and distance is None:
                    raise ValueError("InflatedMap needs distance, clearance or "
                                     "potential_distance")
                potential_distance = clearance if clearance is not None else distance
            self._pd = np.ascontiguousarray(potential_distance, dtype=np.float32)
            self._tiles = np.ones(tiles, dtype=np.uint8)

    @property
    def distance(self) -> np.ndarray:
        if self._distance is None:
            if self._base is not None:
                self._distance = self._base.distance
            else:
                self._distance = distance_transform(self.occupied)
        return self._distance

    @property
    def has_exact_distance(self) -> bool:
        """The exact EDT is already there (reading ``distance`` costs nothing)."""
        return self._distance is not None or (self._base is not None
                                              and self._base.has_exact_distance)

    @property
    def clearance(self) -> np.ndarray:
        if self._clearance is None:
            if self._base is not None:
                self._clearance = self._base.clearance
            elif self.radius_cells > 0:
                self._clearance = np.maximum(self.distance - np.float32(self.radius_cells),
                                             np.float32(0.0))
            else:
                self._clearance = self.distance
        return self._clearance

    @property
    def potential_distance(self) -> np.ndarray:
        """The whole (rows, cols) ``D`` of the potential (computes any missing tiles)."""
        if not self._tiles.all():
            rows, cols = self.shape
            _native.lazy_fill(_as_u8(self.occupied), self._pd, self._tiles, rows, cols,
                              self.margin_cells, self.cap_cells)
        return self._pd

    @property
    def margin_cells(self) -> int:
        return int(np.ceil(self.cap_cells)) if np.isfinite(self.cap_cells) else 0

    def lazy_buffers(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float]:
        """(occupied u8, D f32, tile flags u8, margin, cap) for the compiled kernels,
        which compute a tile of ``D`` when they first read it. The same objects on every
        call (filled in place), so they are kept after the first (per-query cost)."""
        lb = self._lazy
        if lb is None or lb[1] is not self._pd or lb[4] != self.cap_cells:
            lb = self._lazy = (_as_u8(self.occupied), self._pd, self._tiles, self.margin_cells,
                               self.cap_cells)
        return lb

    def restrict(self, allowed: np.ndarray | None) -> InflatedMap:
        """Copy that also blocks every cell where ``allowed`` is False (same shape).

        The distance fields are shared with this map (also when computed later)."""
        if allowed is None:
            return self
        allowed = np.asarray(allowed, dtype=bool)
        if allowed.shape != self.shape:
            raise ValueError(f"allowed has shape {allowed.shape}, map has {self.shape}")
        out = InflatedMap(self.occupied, self.blocked | ~allowed, self._distance,
                          self._clearance, self.radius_cells, potential_distance=self._pd)
        out._pd, out._tiles = self._pd, self._tiles  # shared, also tiles computed later
        out.approximate, out.cap_cells = self.approximate, self.cap_cells
        out._base = self
        return out


def inflate(grid: GridMap | np.ndarray, radius_cells: float = 0.0) -> InflatedMap:
    """Inflate the obstacles by the robot radius and compute the distance fields.

    A cell is blocked when its centre is closer than ``radius_cells`` to the edge of
    an obstacle cell along the exact EDT, i.e. ``distance - 0.5 < radius_cells`` (so a
    robot of diameter ``w`` cells passes a straight gap ``w`` cells wide and no
    narrower). ``radius_cells = 0`` blocks only the obstacles themselves.

    Parameters
    ----------
    grid : GridMap or (rows, cols) bool occupancy (True = obstacle).
    radius_cells : robot radius (cells), >= 0.

    Returns
    -------
    InflatedMap. ``radius_cells > 0``: one exact EDT pass (Felzenszwalb-Huttenlocher)
    plus O(N) element-wise work; the potential uses the exact clearance.
    ``radius_cells = 0``: nothing needs a distance to decide what is blocked: O(N)
    copy only. The potential's ``D`` (capped chamfer) is computed by tiles when the
    searches first read them; the exact EDT (``distance``, ``clearance``) on first
    access, and the planners' minimum-clearance report does not need it
    (:func:`path_min_distance`).
    """
    if not (np.isfinite(radius_cells) and radius_cells >= 0):
        raise ValueError(f"radius_cells must be a finite number >= 0, got {radius_cells!r}")
    occ = grid.occupied if isinstance(grid, GridMap) else np.asarray(grid, dtype=bool)
    if occ.ndim != 2:
        raise ValueError(f"occupied must be 2-D, got shape {occ.shape}")
    occ = np.array(occ, dtype=bool, order="C")  # own copy: the caller may edit its grid
    if radius_cells > 0:
        dist = distance_transform(occ)
        blocked = occ | (dist - np.float32(0.5) < np.float32(radius_cells))
        clearance = np.maximum(dist - np.float32(radius_cells), np.float32(0.0))
        return InflatedMap(occ, blocked, dist, clearance, float(radius_cells))
    return InflatedMap(occ, occ, None, None, 0.0, lazy_cap_cells=DISTANCE_CAP_CELLS)


def path_min_distance(field: InflatedMap, points) -> float:
    """Minimum over a polyline's supercover cells of the exact raw-obstacle distance.

    Same value as :func:`apfnav.nav.planner.path_clearance` (centre-to-centre cells; ``inf``
    when the map has no obstacle), without computing the full EDT when ``field``
    only has the chamfer distance: a cell whose lower bound ``chamfer / CHAMFER_HIGH``
    (or the exact EDT when it is already there) cannot beat the best distance so
    far is skipped, the others get an exact search over square rings of obstacle
    cells, stopped at the best distance so far. O(path cells) plus the rings near
    the minimum (compiled; the NumPy fallback reads the exact EDT).

    Parameters
    ----------
    field : from :func:`inflate`.
    points : (K, 2) cells (col, row), K >= 1.
    """
    from apfnav.nav.planner import path_clearance

    pts = np.ascontiguousarray(np.asarray(points).reshape(-1, 2), dtype=np.int32)
    if _native is None:
        return path_clearance(field, pts)
    return _path_min_distance_native(field, pts)


def _path_min_distance_native(field: InflatedMap, pts: np.ndarray) -> float:
    """:func:`path_min_distance` for (K, 2) C-contiguous int32 ``pts`` (compiled)."""
    rows, cols = field.shape
    if field.approximate and not field.has_exact_distance:
        occ, pd, tiles, margin, cap = field.lazy_buffers()
    else:  # the exact EDT is its own lower bound
        occ, pd = _as_u8(field.occupied), np.ascontiguousarray(field.distance, np.float32)
        tiles, margin, cap = np.ones(field._tiles.shape, np.uint8), 0, float("inf")
    return _native.path_clearance(occ, pd, rows, cols, pts, len(pts), tiles, margin, cap)


def potential(field: InflatedMap, a: tuple[int, int], b: tuple[int, int], *, g: float = 1.0,
              gamma: float = 1.0, d_min: float = D_MIN_CELLS) -> np.ndarray:
    """The full bidirectional potential U over the grid (for plots and the fallback).

    Parameters
    ----------
    field : from :func:`inflate`.
    a, b : start and destination cells (col, row).
    g, gamma : attractive and obstacle weights (dimension: cells).

    Returns
    -------
    (rows, cols) float64 array; ``-inf`` on blocked cells, ``+inf`` at ``a`` and ``b``.
    """
    rows, cols = field.shape
    yy, xx = np.mgrid[0:rows, 0:cols]
    with np.errstate(divide="ignore"):
        da = np.hypot(xx - a[0], yy - a[1])
        db = np.hypot(xx - b[0], yy - b[1])
        u = g / da + g / db - gamma / np.maximum(field.potential_distance.astype(np.float64),
                                                   d_min)
    u[field.blocked] = -np.inf
    u[a[1], a[0]] = np.inf
    u[b[1], b[0]] = np.inf
    return u
