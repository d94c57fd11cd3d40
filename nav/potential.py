"""Distance field, robot-radius inflation and the bidirectional potential.

The potential of the source paper over grid cells ``x`` is

    U(x) = g / D(x, a) + g / D(x, b) - gamma / D(x, c)

with ``a`` the start, ``b`` the destination (Euclidean distance between cell
centres, in cells) and ``D(x, c)`` the distance from ``x`` to the nearest obstacle
of the *inflated* map. It is high near the two end points and low near obstacles.
Singularities are guarded: ``U(a) = U(b) = +inf`` and ``D(x, c)`` is clamped to
``d_min`` (default 0.5 cell) so cells touching an obstacle stay finite.

Everything that depends only on the map -- the Euclidean distance transform
(EDT), the inflated obstacle mask and ``D`` -- is computed once per map (and
robot radius) in :func:`inflate` and reused by every query and every level of
the midpoint recursion: the query-dependent attractive terms are evaluated
lazily, only on the cells the threshold search touches.

EDT: the exact algorithm of Felzenszwalb & Huttenlocher ("Distance transforms
of sampled functions", Theory of Computing 8, 2012), compiled in nav/_native.c,
O(N) in two passes (column distances by two linear sweeps, then the lower
envelope of parabolas along rows); without the extension ``scipy.ndimage.
distance_transform_edt`` gives the same values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nav.grid import GridMap

try:  # compiled kernels (setup.py, optional); pure NumPy/SciPy otherwise
    from nav import _native
except ImportError:  # pragma: no cover - exercised only without a C compiler
    _native = None

D_MIN_CELLS = 0.5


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
    occ = np.ascontiguousarray(occupied, dtype=np.uint8)
    if occ.ndim != 2:
        raise ValueError(f"occupied must be 2-D, got shape {occ.shape}")
    native = _native is not None if use_native is None else use_native
    if native:
        if _native is None:
            raise ValueError("use_native=True but nav._native is not built")
        out = np.empty(occ.shape, dtype=np.float32)
        _native.edt(occ, occ.shape[0], occ.shape[1], False, out)
        return out
    if not occ.any():
        return np.full(occ.shape, np.inf, dtype=np.float32)
    from scipy import ndimage

    return ndimage.distance_transform_edt(occ == 0).astype(np.float32)


@dataclass
class InflatedMap:
    """Map-only part of the planning problem, computed once per costmap update.

    Attributes
    ----------
    occupied : (rows, cols) bool, the raw (non-inflated) obstacles.
    blocked : (rows, cols) bool, cells the robot centre may not occupy: raw obstacles,
        cells within the robot radius of one, and cells outside ``allowed``.
    distance : (rows, cols) float32, EDT of the raw obstacles (cells, centre to centre).
    clearance : (rows, cols) float32, ``D(x, c)`` = distance to the inflated obstacles,
        ``max(distance - radius_cells, 0)`` (cells).
    radius_cells : robot radius used for the inflation (cells).
    """

    occupied: np.ndarray
    blocked: np.ndarray
    distance: np.ndarray
    clearance: np.ndarray
    radius_cells: float

    def __post_init__(self) -> None:
        self.blocked_u8 = np.ascontiguousarray(self.blocked, dtype=np.uint8)

    @property
    def shape(self) -> tuple[int, int]:
        return self.blocked.shape  # type: ignore[return-value]

    def restrict(self, allowed: np.ndarray | None) -> InflatedMap:
        """Copy that also blocks every cell where ``allowed`` is False (same shape)."""
        if allowed is None:
            return self
        allowed = np.asarray(allowed, dtype=bool)
        if allowed.shape != self.shape:
            raise ValueError(f"allowed has shape {allowed.shape}, map has {self.shape}")
        return InflatedMap(self.occupied, self.blocked | ~allowed, self.distance,
                           self.clearance, self.radius_cells)


def inflate(grid: GridMap | np.ndarray, radius_cells: float = 0.0) -> InflatedMap:
    """Inflate the obstacles by the robot radius and compute the distance fields.

    A cell is blocked when its centre is closer than ``radius_cells`` to the edge of
    an obstacle cell along the EDT, i.e. ``distance - 0.5 < radius_cells`` (so a robot
    of diameter ``w`` cells passes a straight gap ``w`` cells wide). ``radius_cells = 0``
    blocks only the obstacles themselves.

    Parameters
    ----------
    grid : GridMap or (rows, cols) bool occupancy (True = obstacle).
    radius_cells : robot radius (cells), >= 0.

    Returns
    -------
    InflatedMap; one EDT pass plus O(N) element-wise work.
    """
    if not (np.isfinite(radius_cells) and radius_cells >= 0):
        raise ValueError(f"radius_cells must be a finite number >= 0, got {radius_cells!r}")
    occ = grid.occupied if isinstance(grid, GridMap) else np.asarray(grid, dtype=bool)
    dist = distance_transform(occ)
    if radius_cells > 0:
        blocked = occ | (dist - 0.5 < radius_cells)
        clearance = np.maximum(dist - np.float32(radius_cells), np.float32(0.0))
    else:
        blocked = occ.copy()
        clearance = dist
    return InflatedMap(occ, blocked, dist, clearance.astype(np.float32), float(radius_cells))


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
        u = g / da + g / db - gamma / np.maximum(field.clearance.astype(np.float64), d_min)
    u[field.blocked] = -np.inf
    u[a[1], a[0]] = np.inf
    u[b[1], b[0]] = np.inf
    return u
