"""Costmap hygiene (issue 14): phantom cells cleared by looking through them, prior-
consistent marking under pose uncertainty, reset around the robot."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.nav.costmap import Costmap

RES = 0.05
ROWS, COLS = 40, 100  # 2 m x 5 m, origin (0, 0)


def corridor_known() -> np.ndarray:
    """Walls below y = 0.45 and above y = 1.55: a 1.1 m corridor along x."""
    y = (ROWS - np.arange(ROWS) - 0.5) * RES
    known = np.zeros((ROWS, COLS), bool)
    known[(y < 0.45) | (y > 1.55), :] = True
    return known


def cell_of(cm: Costmap, x: float, y: float) -> tuple[int, int]:
    c = cm.world_to_cell(np.array([x, y]))
    return int(c[1]), int(c[0])  # (row, col)


def frame(sensor: np.ndarray) -> np.ndarray:
    """End points seen from ``sensor``: the side walls' faces (just inside the known
    cells) for x in (sensor, 4) and
    a real end wall at x = 4.0 across the corridor."""
    xs = np.arange(sensor[0] + 0.3, 4.0, 0.02)
    side = np.concatenate([np.stack([xs, np.full_like(xs, 0.445)], 1),
                           np.stack([xs, np.full_like(xs, 1.555)], 1)])
    ys = np.arange(0.47, 1.54, 0.02)
    end = np.stack([np.full_like(ys, 4.01), ys], 1)
    return np.concatenate([side, end])


def test_phantom_wall_across_a_corridor_is_cleared_by_rays_through_it_real_wall_stays():
    cm = Costmap((ROWS, COLS), RES, known=corridor_known())
    r_lo, c = cell_of(cm, 2.02, 0.5)
    r_hi, _ = cell_of(cm, 2.02, 1.5)
    cm.log_odds[r_hi:r_lo + 1, c] = cm.max_log_odds  # a saturated phantom wall at x = 2.0
    cm._refresh()
    assert cm.learned()[:, c].sum() == r_lo - r_hi + 1
    sensor = np.array([0.5, 1.0])
    # known answer: ceil((max - occupied) / -miss) = ceil(3.0 / 0.4) = 8 frames
    n_frames = math.ceil((cm.max_log_odds - cm.occupied_log_odds) / -cm.miss_log_odds)
    assert n_frames == 8
    for k in range(n_frames):
        assert cm.learned()[:, c].any(), f"cleared early, after {k} frames"
        cm.update(frame(sensor), sensor)
    assert not cm.learned()[:, c].any()
    wall_r, wall_c = cell_of(cm, 4.01, 1.0)
    assert cm.occupied[wall_r, wall_c]
    assert cm.learned()[r_hi:r_lo + 1, wall_c].all()  # the whole real end wall is marked


def test_points_from_a_pose_0p2_m_off_beside_a_prior_wall_add_no_new_cells():
    known = corridor_known()
    true_pose = np.array([1.0, 1.0])
    believed = true_pose + np.array([0.0, 0.2])  # odometry drifted 0.2 m towards +y
    xs = np.arange(1.5, 3.5, 0.02)
    wall_face = np.stack([xs, np.full_like(xs, 0.46)], 1)  # the lower wall, seen truly
    seen = wall_face + (believed - true_pose)  # projected from the drifted pose: y = 0.66

    naive = Costmap((ROWS, COLS), RES, known=known)
    for _ in range(3):
        naive.update(seen, believed)
    assert naive.learned().sum() >= 30  # without the pose uncertainty: a smeared wall

    cm = Costmap((ROWS, COLS), RES, known=known, prior_k_sigma=2.0)
    for _ in range(3):
        cm.update(seen, believed, pose_sigma_m=0.15)  # tolerance 2 x 0.15 + 0.025 m
    assert cm.learned().sum() == 0
    assert cm.last_prior_matched == len(seen)


def test_a_new_obstacle_away_from_the_prior_is_still_marked_under_uncertainty():
    cm = Costmap((ROWS, COLS), RES, known=corridor_known(), prior_k_sigma=2.0)
    box = np.array([[2.5, 1.0], [2.52, 1.02]])  # 0.55 m from both walls
    sensor = np.array([1.0, 1.0])
    cm.update(box, sensor, pose_sigma_m=0.15)
    r, c = cell_of(cm, 2.5, 1.0)
    assert cm.learned()[r, c]
    assert cm.last_prior_matched == 0


def test_known_distance_is_the_exact_edt_in_metres():
    cm = Costmap((ROWS, COLS), RES, known=corridor_known())
    d = cm.known_distance_m()
    r, c = cell_of(cm, 1.0, 1.0)
    # the cell centre at y = 0.975 / 1.025; the nearest wall cell centres at 0.425 / 1.575
    assert d[r, c] == pytest.approx(min(cm_y(r) - 0.425, 1.575 - cm_y(r)), abs=1e-6)
    assert np.isinf(Costmap((ROWS, COLS), RES).known_distance_m()).all()


def cm_y(row: int) -> float:
    return (ROWS - row - 0.5) * RES


def test_reset_radius_forgets_learned_cells_in_the_disc_and_keeps_the_prior():
    known = corridor_known()
    cm = Costmap((ROWS, COLS), RES, known=known)
    cm.log_odds[:] = cm.max_log_odds
    cm._refresh()
    v0 = cm.version
    centre = np.array([2.0, 1.0])
    v = cm.reset_radius(centre, 0.3)
    assert v == v0 + 1
    rr, cc = np.meshgrid(np.arange(ROWS), np.arange(COLS), indexing="ij")
    x, y = (cc + 0.5) * RES, (ROWS - rr - 0.5) * RES
    inside = np.hypot(x - centre[0], y - centre[1]) <= 0.3
    assert inside.sum() > 100
    assert not cm.occupied[inside & ~known].any()
    assert cm.occupied[~inside].all()  # outside: untouched; known: always occupied
    assert (cm.log_odds[inside] == 0).all()
    with pytest.raises(ValueError):
        cm.reset_radius(centre, -1.0)
