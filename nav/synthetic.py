"""Synthetic occupancy maps for tests and benchmarks (seeded, pure NumPy)."""

from __future__ import annotations

import numpy as np


def random_boxes(rng: np.random.Generator, side_cells: int = 300, n_boxes: int = 40,
                 box_cells: int = 20, corner_free_cells: int = 3) -> np.ndarray:
    """(side, side) bool map with ``n_boxes`` axis-aligned square boxes of
    ``box_cells`` at uniform positions, the top-left and bottom-right
    ``corner_free_cells`` squares kept free (start and goal of a diagonal query)."""
    occ = np.zeros((side_cells, side_cells), bool)
    for _ in range(n_boxes):
        x, y = rng.integers(0, side_cells - box_cells, 2)
        occ[y:y + box_cells, x:x + box_cells] = True
    k = corner_free_cells
    occ[:k, :k] = occ[-k:, -k:] = False
    return occ
