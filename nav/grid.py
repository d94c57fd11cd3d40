"""Occupancy grid and the one cell <-> world convention used everywhere.

Cells are addressed ``(x, y) = (column, row)`` with ``(0, 0)`` the top-left
cell, as in MovingAI maps; arrays are indexed ``grid[row, col]``.

The world frame is x right, y up (metres). As in ROS map_server, ``origin_m``
is the world position of the *lower-left corner* of the grid (the bottom row's
left edge), so the centre of cell ``(col, row)`` is at

    x = origin_x + (col + 0.5) * resolution
    y = origin_y + (rows - row - 0.5) * resolution
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class GridMap:
    """A boolean occupancy grid with its metric placement.

    Attributes
    ----------
    occupied: (rows, cols) bool array, True = obstacle.
    resolution_m: cell edge length (m).
    origin_m: world (x, y) of the lower-left corner of the grid (m).
    """

    occupied: np.ndarray
    resolution_m: float = 1.0
    origin_m: tuple[float, float] = field(default=(0.0, 0.0))

    def __post_init__(self) -> None:
        self.occupied = np.asarray(self.occupied, dtype=bool)
        if self.occupied.ndim != 2 or min(self.occupied.shape) < 1:
            raise ValueError(f"occupied must be a non-empty 2-D array, got shape "
                             f"{self.occupied.shape}")
        if not (np.isfinite(self.resolution_m) and self.resolution_m > 0):
            raise ValueError(f"resolution_m must be > 0, got {self.resolution_m!r}")
        self.origin_m = (float(self.origin_m[0]), float(self.origin_m[1]))

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape  # type: ignore[return-value]

    @property
    def rows(self) -> int:
        return self.occupied.shape[0]

    @property
    def cols(self) -> int:
        return self.occupied.shape[1]

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) in metres."""
        return self.cols * self.resolution_m, self.rows * self.resolution_m

    def in_bounds(self, col: int, row: int) -> bool:
        return 0 <= col < self.cols and 0 <= row < self.rows

    def cell_to_world(self, cells: np.ndarray) -> np.ndarray:
        """(..., 2) cells as (col, row), integer or fractional -> (..., 2) world (x, y) in m."""
        c = np.asarray(cells, dtype=float)
        x = self.origin_m[0] + (c[..., 0] + 0.5) * self.resolution_m
        y = self.origin_m[1] + (self.rows - c[..., 1] - 0.5) * self.resolution_m
        return np.stack([x, y], axis=-1)

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) world (x, y) in m -> (..., 2) integer cells (col, row), not clipped."""
        return world_to_cell(xy, self.rows, self.resolution_m, self.origin_m)


def world_to_cell(xy: np.ndarray, rows: int, resolution_m: float,
                  origin_m: tuple[float, float]) -> np.ndarray:
    """(..., 2) world (x, y) in m -> (..., 2) integer cells (col, row) of a grid with
    ``rows`` rows placed as in the module docstring; not clipped."""
    p = np.asarray(xy, dtype=float)
    col = np.floor((p[..., 0] - origin_m[0]) / resolution_m)
    row = rows - 1 - np.floor((p[..., 1] - origin_m[1]) / resolution_m)
    return np.stack([col, row], axis=-1).astype(np.int64)


def nearest_free_cell(blocked: np.ndarray, cell: tuple[int, int], max_r: int = 12
                      ) -> tuple[int, int] | None:
    """The free cell nearest (Euclidean, centre to centre) to ``cell``.

    Parameters
    ----------
    blocked: (rows, cols) bool, True = not allowed (e.g. an inflated costmap).
    cell: (col, row); clipped into the grid first.
    max_r: search radius in cells: only the (2 max_r + 1)^2 window around the
        cell is searched.

    Returns
    -------
    (col, row) of the nearest free cell (``cell`` itself when free; ties go to the
    first in row-major order), or ``None`` when the window holds no free cell.
    """
    blocked = np.asarray(blocked, dtype=bool)
    rows, cols = blocked.shape
    c, r = int(np.clip(cell[0], 0, cols - 1)), int(np.clip(cell[1], 0, rows - 1))
    if not blocked[r, c]:
        return (c, r)
    max_r = int(max_r)
    r0, r1 = max(r - max_r, 0), min(r + max_r + 1, rows)
    c0, c1 = max(c - max_r, 0), min(c + max_r + 1, cols)
    rr, cc = np.nonzero(~blocked[r0:r1, c0:c1])
    if len(rr) == 0:
        return None
    d2 = (rr + r0 - r) ** 2 + (cc + c0 - c) ** 2
    k = int(np.argmin(d2))
    return (int(cc[k] + c0), int(rr[k] + r0))


def escape_direction(distance_cells: np.ndarray, cell: tuple[int, int]) -> np.ndarray:
    """Unit world direction (x right, y up) of steepest ascent of the obstacle distance.

    The way out of an inflation margin: drive along ``+grad D`` where ``D`` is the
    distance to the nearest obstacle (e.g. :func:`apfnav.nav.potential.distance_transform`).
    The gradient is the central difference ``(D[r, c+1] - D[r, c-1]) / 2`` (one-sided
    at the border); the row axis points down, so ``dy = -(D[r+1, c] - D[r-1, c]) / 2``.

    Parameters
    ----------
    distance_cells: (rows, cols) distance to the nearest obstacle (any unit).
    cell: (col, row), clipped into the grid.

    Returns
    -------
    (2,) unit vector, or zeros when the gradient vanishes (a ridge or a flat patch).
    """
    d = np.asarray(distance_cells, dtype=float)
    rows, cols = d.shape
    c, r = int(np.clip(cell[0], 0, cols - 1)), int(np.clip(cell[1], 0, rows - 1))
    cl, cr = max(c - 1, 0), min(c + 1, cols - 1)
    ru, rd = max(r - 1, 0), min(r + 1, rows - 1)
    gx = (d[r, cr] - d[r, cl]) / max(cr - cl, 1)
    gy = -(d[rd, c] - d[ru, c]) / max(rd - ru, 1)
    n = float(np.hypot(gx, gy))
    if n < 1e-12:
        return np.zeros(2)
    return np.array([gx / n, gy / n])


GOAL_OK = "ok"
GOAL_IN_INFLATION = "goal in inflation"
GOAL_IN_OBSTACLE = "goal in obstacle"
GOAL_FALLBACK = "goal in obstacle: nearest reachable free cell"
GOAL_UNREACHABLE = "goal unreachable"


def resolve_goal(blocked: np.ndarray, occupied: np.ndarray, goal_cell: tuple[int, int],
                 start_cell: tuple[int, int] | None = None, fallback: str = "none",
                 max_r: int = 12) -> tuple[tuple[int, int] | None, str]:
    """Where to plan to for a goal that may lie in an obstacle or its inflation.

    * goal free: the goal, ``"ok"``;
    * goal free of obstacles but inside the inflation: the nearest free cell
      within ``max_r`` (reachable from ``start_cell`` when given),
      ``"goal in inflation"`` -- not a failure, the robot stops at the margin;
    * goal in an obstacle (``occupied``), or inflated with no free cell near:
      ``fallback="none"``: ``(None, "goal in obstacle")``; ``"nearest_free"``:
      the nearest free cell of the start's connected free region (8-connected,
      whole grid; Euclidean), ``"goal in obstacle: nearest reachable free cell"``,
      or ``(None, "goal unreachable")`` when that region is empty.

    Parameters
    ----------
    blocked: (rows, cols) bool, the inflated costmap (True = the centre may not go).
    occupied: (rows, cols) bool, the obstacles themselves.
    goal_cell, start_cell: (col, row).
    fallback: ``"none"`` or ``"nearest_free"`` (config ``nav.goal_fallback``).
    max_r: search radius (cells) for the inflation case.
    """
    if fallback not in ("none", "nearest_free"):
        raise ValueError(f"fallback must be 'none' or 'nearest_free', got {fallback!r}")
    blocked = np.asarray(blocked, dtype=bool)
    occupied = np.asarray(occupied, dtype=bool)
    rows, cols = blocked.shape
    gc, gr = int(np.clip(goal_cell[0], 0, cols - 1)), int(np.clip(goal_cell[1], 0, rows - 1))
    if not blocked[gr, gc]:
        return (gc, gr), GOAL_OK
    allowed = ~blocked
    if start_cell is not None:
        from scipy import ndimage
        labels, _ = ndimage.label(~blocked, structure=np.ones((3, 3), bool))
        s = nearest_free_cell(blocked, start_cell, max_r)
        allowed = labels == labels[s[1], s[0]] if s is not None else np.zeros_like(blocked)
    if not occupied[gr, gc]:
        near = nearest_free_cell(~allowed, (gc, gr), max_r)
        if near is not None:
            return near, GOAL_IN_INFLATION
    if fallback == "none":
        return None, GOAL_IN_OBSTACLE
    rr, cc = np.nonzero(allowed)
    if len(rr) == 0:
        return None, GOAL_UNREACHABLE
    k = int(np.argmin((rr - gr) ** 2 + (cc - gc) ** 2))
    return (int(cc[k]), int(rr[k])), GOAL_FALLBACK
