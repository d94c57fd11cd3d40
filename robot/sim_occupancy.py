"""Occupancy grid -> few axis-aligned boxes (pure NumPy).

Grid convention (the same as ``nav.grid``, re-derived here to keep ``robot``
free of ``nav``): ``cells[row, col]`` with row 0 at the top; ``origin_m`` is
the world position of the grid's lower-left corner, so cell ``(col, row)``
spans ``x in origin_x + [col, col + 1] r`` and
``y in origin_y + [rows - row - 1, rows - row] r``.

Merging: each row's runs of occupied cells are found, then a run is extended
downwards over the following rows while they contain the exact same run
(greedy maximal rectangles). A room of thousands of wall cells becomes a
handful of boxes.
"""

from __future__ import annotations

import numpy as np


def grid_rectangles(cells: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the True cells of a 2-D bool grid with disjoint rectangles.

    Returns
    -------
    list of ``(row0, col0, row1, col1)``: half-open cell ranges
    ``rows [row0, row1)``, ``cols [col0, col1)``.
    """
    grid = np.asarray(cells, dtype=bool)
    if grid.ndim != 2:
        raise ValueError(f"occupancy.cells must be a 2-D array, got shape {grid.shape}")
    rows, _ = grid.shape
    padded = np.zeros((rows, grid.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = grid
    edges = np.diff(padded, axis=1)
    runs_by_row: list[set[tuple[int, int]]] = []
    for r in range(rows):
        starts = np.flatnonzero(edges[r] == 1)
        ends = np.flatnonzero(edges[r] == -1)
        runs_by_row.append({(int(a), int(b)) for a, b in zip(starts, ends, strict=True)})
    rects = []
    for r in range(rows):
        for run in sorted(runs_by_row[r]):
            r1 = r + 1
            while r1 < rows and run in runs_by_row[r1]:
                runs_by_row[r1].discard(run)
                r1 += 1
            rects.append((r, run[0], r1, run[1]))
    return rects


def rectangles_to_boxes(rects: list[tuple[int, int, int, int]], n_rows: int,
                        resolution_m: float, origin_m: tuple[float, float]
                        ) -> list[tuple[float, float, float, float]]:
    """Cell rectangles -> world boxes ``(center_x_m, center_y_m, size_x_m, size_y_m)``."""
    out = []
    for r0, c0, r1, c1 in rects:
        x0 = origin_m[0] + c0 * resolution_m
        x1 = origin_m[0] + c1 * resolution_m
        y0 = origin_m[1] + (n_rows - r1) * resolution_m
        y1 = origin_m[1] + (n_rows - r0) * resolution_m
        out.append((0.5 * (x0 + x1), 0.5 * (y0 + y1), x1 - x0, y1 - y0))
    return out
