"""The learned-flow grid every predictor exposes (:class:`FlowGrid`) and the
prediction-grid geometry shared by the predictors.

Cells are placed like :class:`apfnav.nav.grid.GridMap`: ``(col, row)``, row 0 at
the top, ``origin_m`` the lower-left corner, so cell ``(col, row)`` has its centre
at ``origin + ((col + 0.5) cell_m, (rows - row - 0.5) cell_m)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def grid_shape(bounds_m: tuple[float, float, float, float], cell_m: float) -> tuple[int, int]:
    """(rows, cols) of a prediction grid over ``bounds_m = (xmin, ymin, xmax, ymax)`` (m).

    Raises
    ------
    ValueError: non-finite or inverted bounds, ``cell_m <= 0``, or fewer than 3 x 3 cells.
    """
    xmin, ymin, xmax, ymax = (float(b) for b in bounds_m)
    if not (np.isfinite([xmin, ymin, xmax, ymax]).all() and xmax > xmin and ymax > ymin):
        raise ValueError(f"bounds_m must be finite (xmin, ymin, xmax, ymax) with max > min, "
                         f"got {bounds_m!r}")
    if not (np.isfinite(cell_m) and cell_m > 0):
        raise ValueError(f"cell_m must be > 0, got {cell_m!r}")
    cols = int(math.ceil((xmax - xmin) / cell_m - 1e-9))
    rows = int(math.ceil((ymax - ymin) / cell_m - 1e-9))
    if rows < 3 or cols < 3:
        raise ValueError(f"cell_m={cell_m} too coarse for bounds_m={bounds_m}: "
                         f"{cols}x{rows} cells, need at least 3x3")
    return rows, cols


@dataclass(frozen=True)
class FlowGrid:
    """How much walker traffic the predictor's global model has seen, per cell.

    Attributes
    ----------
    traffic: (rows, cols) float, the number of chain steps (``step_s`` each) that
        movers were observed in each cell (the global Markov chain's transition
        counts out of that cell, "stay" included); zeros for predictors that do
        not learn (``cv``, ``none``). Multiply by ``step_s`` for walker-seconds.
    cell_m: cell edge (m).
    origin_m: (x, y) lower-left corner of the grid (m); row 0 at the top.
    step_s: the chain step (s).
    """

    traffic: np.ndarray
    cell_m: float
    origin_m: tuple[float, float]
    step_s: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.traffic.shape

    def cell_centres(self) -> np.ndarray:
        """(rows, cols, 2) world (x, y) of every cell centre (m)."""
        rows, cols = self.traffic.shape
        x = self.origin_m[0] + (np.arange(cols) + 0.5) * self.cell_m
        y = self.origin_m[1] + (rows - np.arange(rows) - 0.5) * self.cell_m
        X, Y = np.meshgrid(x, y)
        return np.stack([X, Y], axis=-1)
