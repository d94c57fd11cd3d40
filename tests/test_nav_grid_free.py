"""nearest_free_cell, escape_direction and resolve_goal on analytic maps (issue 14)."""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.nav.grid import (
    GOAL_FALLBACK,
    GOAL_IN_INFLATION,
    GOAL_IN_OBSTACLE,
    GOAL_OK,
    GOAL_UNREACHABLE,
    escape_direction,
    nearest_free_cell,
    resolve_goal,
)
from apfnav.nav.potential import distance_transform, inflate


def room() -> np.ndarray:
    """20 x 30 cells, a wall in rows 0-4 (the top), a 3 x 3 block at rows 10-12, cols 10-12."""
    occ = np.zeros((20, 30), bool)
    occ[:5, :] = True
    occ[10:13, 10:13] = True
    return occ


def test_nearest_free_cell_known_answers():
    occ = room()
    blocked = inflate(occ, 2.0).blocked  # centre closer than 2 cells to an obstacle edge
    assert nearest_free_cell(blocked, (20, 15)) == (20, 15)  # free: itself
    # (20, 5) is just below the wall: first free row is the first with distance - 0.5 >= 2
    first_free_row = int(np.argmax(~blocked[:, 20]))
    assert nearest_free_cell(blocked, (20, 5)) == (20, first_free_row)
    assert first_free_row == 7
    assert nearest_free_cell(blocked, (20, 0), max_r=3) is None
    assert nearest_free_cell(blocked, (-5, 100)) == (0, 19)  # clipped into the grid


def test_escape_direction_points_away_from_the_nearest_wall():
    d = distance_transform(room())
    # below the top wall, far from the block: straight down in the grid = -y in the world
    assert escape_direction(d, (25, 6)) == pytest.approx([0.0, -1.0])
    # right of the block (col 14, row 11): +x
    assert escape_direction(d, (14, 11)) == pytest.approx([1.0, 0.0])
    # flat region: no direction
    assert escape_direction(np.ones((5, 5)), (2, 2)) == pytest.approx([0.0, 0.0])


def test_resolve_goal_distinguishes_inflation_obstacle_and_fallback():
    occ = room()
    blocked = inflate(occ, 2.0).blocked
    assert resolve_goal(blocked, occ, (20, 15)) == ((20, 15), GOAL_OK)
    assert resolve_goal(blocked, occ, (20, 6), (25, 15)) == ((20, 7), GOAL_IN_INFLATION)
    assert resolve_goal(blocked, occ, (11, 11), (25, 15)) == (None, GOAL_IN_OBSTACLE)
    cell, why = resolve_goal(blocked, occ, (11, 11), (25, 15), fallback="nearest_free")
    assert why == GOAL_FALLBACK
    # nearest free cell to the block's centre: 1 + 2 (inflation) + 1 = 4 cells away on an axis
    assert not blocked[cell[1], cell[0]]
    assert (cell[0] - 11) ** 2 + (cell[1] - 11) ** 2 == 16
    assert resolve_goal(np.ones((5, 5), bool), np.ones((5, 5), bool), (2, 2), (0, 0),
                        fallback="nearest_free") == (None, GOAL_UNREACHABLE)
    with pytest.raises(ValueError):
        resolve_goal(blocked, occ, (0, 0), fallback="closest")


def test_the_fallback_only_picks_cells_reachable_from_the_start():
    occ = np.zeros((20, 40), bool)
    occ[:, 20] = True  # a full wall splits the map
    occ[8:12, 24:28] = True  # the goal's obstacle is on the far side
    blocked = inflate(occ, 1.0).blocked
    cell, why = resolve_goal(blocked, occ, (25, 10), (5, 10), fallback="nearest_free")
    assert why == GOAL_FALLBACK
    assert cell[0] < 20  # on the start's side of the wall, not beside the obstacle
