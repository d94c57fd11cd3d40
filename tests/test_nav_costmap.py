"""Costmap: log-odds marking and clearing along rays, known cells, range, inflation."""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.nav.costmap import Costmap, dilate, disc_offsets
from apfnav.nav.grid import GridMap
from scipy import ndimage

RES = 0.05


def cm(**kw) -> Costmap:
    return Costmap((120, 160), RES, (0.0, 0.0), **kw)


def centre(col: int, row: int, rows: int = 120) -> np.ndarray:
    return np.array([(col + 0.5) * RES, (rows - row - 0.5) * RES])


def test_one_ray_marks_end_and_clears_the_cells_before_it():
    c = cm()
    s = centre(10, 60)
    v = c.update(centre(50, 60)[None, :], s)
    lo = c.log_odds
    assert lo[60, 50] == pytest.approx(0.85)
    assert np.allclose(lo[60, 10:50], -0.4)
    assert (lo != 0).sum() == 41  # 40 cleared + 1 marked, nothing else touched
    assert c.occupied[60, 50] and c.occupied.sum() == 1
    assert v == 1 and c.changed_since(0) and not c.changed_since(1)
    assert c.last_added.sum() == 1 and c.last_added[60, 50]


def test_diagonal_ray_is_the_diagonal():
    c = cm()
    c.update(centre(30, 70)[None, :], centre(10, 90))
    free = np.argwhere(c.log_odds < 0)
    expected = np.array([[90 - k, 10 + k] for k in range(20)])
    assert sorted(map(tuple, free)) == sorted(map(tuple, expected))


def test_traced_cells_are_an_8_connected_chain_on_the_segment():
    rng = np.random.default_rng(3)
    for _ in range(50):
        c = cm()
        s = rng.uniform([0.2, 0.2], [7.8, 5.8])
        p = s + rng.uniform(-3, 3, 2)
        p = np.clip(p, 0.01, [7.99, 5.99])
        c.update(p[None, :], s, range_max_m=10.0)
        free = np.argwhere(c.log_odds < 0)  # (row, col)
        end = c.world_to_cell(p)
        # the end cell's centre is the ray target; dense samples of that segment
        tgt = centre(end[0], end[1])
        t = np.linspace(0, 1, 20001)[:, None]
        dense = c.world_to_cell(s + (tgt - s) * t)
        cover = {(int(r), int(cc)) for cc, r in dense}
        assert {tuple(x) for x in free} <= cover
        start = tuple(c.world_to_cell(s)[::-1])
        if (int(end[1]), int(end[0])) == start:
            continue
        assert start in {tuple(x) for x in free}
        # an 8-connected chain from the sensor's cell to a neighbour of the end cell
        d = (tgt - s) / np.hypot(*(tgt - s))
        xy = np.array([centre(cc, r) for r, cc in free])
        chain = free[np.argsort((xy - s) @ d)]
        steps = np.abs(np.diff(chain, axis=0)).max(axis=1)
        assert (steps == 1).all()
        assert np.abs(chain[-1] - np.array([end[1], end[0]])).max() == 1


def test_occupied_cell_flips_back_after_enough_misses():
    c = cm()
    s = centre(10, 60)
    target = centre(30, 60)
    for _ in range(3):
        c.update(target[None, :], s)
    assert c.log_odds[60, 30] == pytest.approx(2.55, abs=1e-5)
    v = c.version
    beyond = centre(40, 60)[None, :]  # rays through the cell to a point behind it
    for k in range(1, 7):
        c.update(beyond, s)
        # 2.55 - 0.4 k > 0.5 while k <= 5
        assert c.occupied[60, 30] == (k <= 5)
    assert c.last_removed[60, 30]
    assert c.version == v + 2  # (40, 60) became occupied on the first, (30, 60) freed on the 6th


def test_points_beyond_range_clear_up_to_range_and_mark_nothing():
    c = cm(range_max_m=2.0)
    s = centre(10, 60)
    c.update(centre(110, 60)[None, :], s)  # 5 m away
    assert not c.occupied.any() and c.version == 0
    cleared = np.flatnonzero(c.log_odds[60] < 0)
    assert cleared.min() == 10 and cleared.max() == 50  # 2.0 m = 40 cells, end cell included
    assert (c.log_odds[60, 51:] == 0).all()


def test_known_cells_are_never_cleared():
    known = np.zeros((120, 160), bool)
    known[60, 30] = True
    c = cm(known=GridMap(known, RES))
    for _ in range(10):
        c.update(centre(60, 60)[None, :], centre(10, 60))
    assert c.occupied[60, 30]
    assert c.occupied[60, 60]
    c.reset()
    assert c.occupied.sum() == 1 and c.occupied[60, 30]


def test_hits_win_over_misses_in_one_update_and_bad_points_are_ignored():
    c = cm()
    s = centre(10, 60)
    pts = np.array([centre(30, 60), centre(50, 60), [np.nan, 1.0]])
    c.update(pts, s)
    assert c.log_odds[60, 30] == pytest.approx(0.85)  # on the ray to (50, 60) but hit
    assert c.log_odds[60, 50] == pytest.approx(0.85)
    assert c.update(np.zeros((0, 2)), s) == c.version


def test_clear_rays_clears_including_end():
    c = cm()
    s = centre(10, 60)
    c.update(centre(30, 60)[None, :], s)
    c.update(centre(30, 60)[None, :], s)
    for _ in range(5):
        c.clear_rays(centre(30, 60)[None, :], s)
    assert not c.occupied[60, 30]
    assert c.log_odds[60, 30] == pytest.approx(2 * 0.85 - 5 * 0.4, abs=1e-5)


def test_many_points_mark_exactly_their_cells_within_range():
    rng = np.random.default_rng(0)
    s = np.array([4.0, 3.0])
    ang = rng.uniform(0, 2 * np.pi, 5000)
    r = rng.uniform(0.5, 5.0, 5000)
    pts = s + np.c_[np.cos(ang), np.sin(ang)] * r[:, None]
    c = cm()
    c.update(pts, s)
    cells = c.world_to_cell(pts[r <= 4.0])
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < 160) & (cells[:, 1] >= 0) & (cells[:, 1] < 120)
    hit_cells = {(int(col_row[1]), int(col_row[0])) for col_row in cells[inside]}
    assert {tuple(x) for x in np.argwhere(c.occupied)} == hit_cells
    assert np.allclose(c.log_odds[c.occupied], 0.85)
    assert np.allclose(c.log_odds[~c.occupied & c.observed], -0.4)


@pytest.mark.parametrize("radius_cells", [0.5, 1.0, 1.5, 2.4, 4.6, 7.0])
def test_dilate_matches_the_euclidean_distance_transform(radius_cells):
    rng = np.random.default_rng(1)
    m = rng.random((60, 80)) < 0.02
    edt = ndimage.distance_transform_edt(~m)
    assert (dilate(m, radius_cells) == (edt <= radius_cells + 1e-9)).all()
    assert len(disc_offsets(radius_cells)) == int(
        (ndimage.distance_transform_edt(~_point(15)) <= radius_cells + 1e-9).sum())


def _point(n: int) -> np.ndarray:
    a = np.zeros((2 * n + 1, 2 * n + 1), bool)
    a[n, n] = True
    return a


def test_inflated_is_cached_per_version():
    c = cm()
    c.update(centre(50, 60)[None, :], centre(10, 60))
    a = c.inflated(0.12)
    assert a.sum() == 21  # disc of 2.4 cells: 5 + 2 * 5 + 2 * 3
    assert c.inflated(0.12) is a
    c.update(centre(80, 20)[None, :], centre(80, 60))  # a ray that misses (50, 60)
    b = c.inflated(0.12)
    assert b is not a and b.sum() == 42
    g = c.inflated_grid(0.12)
    assert g.resolution_m == RES and (g.occupied == b).all()
    with pytest.raises(ValueError):
        b[0, 0] = True


def test_bad_parameters_raise():
    with pytest.raises(ValueError, match="resolution_m"):
        Costmap((10, 10), 0.0)
    with pytest.raises(ValueError, match="miss_log_odds"):
        Costmap((10, 10), 0.1, miss_log_odds=0.2)
    with pytest.raises(ValueError, match="known map shape"):
        Costmap((10, 10), 0.1, known=np.zeros((5, 5), bool))
    with pytest.raises(ValueError, match="radius_m"):
        Costmap((10, 10), 0.1).inflated(-1.0)


def test_obstacle_points_near_and_as_grid():
    c = cm()
    c.update(np.array([centre(50, 60), centre(60, 60), centre(100, 60)]), centre(10, 60))
    near = c.obstacle_points_near(centre(50, 60), 0.6)
    assert sorted(map(tuple, np.round(near, 6))) == sorted(
        [tuple(np.round(centre(50, 60), 6)), tuple(np.round(centre(60, 60), 6))])
    assert len(c.obstacle_points_near(centre(10, 10), 0.3)) == 0
    g = c.as_grid()
    assert (g.occupied == c.occupied).all() and g.resolution_m == RES


def test_decay_fades_sensed_marks_but_not_known_cells():
    known = np.zeros((120, 160), bool)
    known[10, 10] = True
    c = cm(known=known)
    for _ in range(4):
        c.update(centre(50, 60)[None, :], centre(10, 60))
    lo = c.log_odds[60, 50]
    assert lo == pytest.approx(3.4, abs=1e-5)
    # occupied while 3.4 * 2^(-t / 2) > 0.5, i.e. for t < 2 log2(6.8) = 5.53 s
    t = 0.0
    while c.occupied[60, 50]:
        c.decay(0.1, 2.0)
        t += 0.1
    assert t == pytest.approx(2.0 * np.log2(3.4 / 0.5), abs=0.1)
    assert c.occupied[10, 10]
    v = c.version
    assert c.decay(1.0, 0.0) == v  # disabled
