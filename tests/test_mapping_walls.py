"""The map stage's rays do not clear the walls they end at (issue 14, ghosts without a
prior map): rays to points that are not marked (floor, beyond the range) stop short
of them, and this frame's obstacle-point cells (grown by a cell) are not cleared by
this frame's rays.

A wall cell cleared this way has log-odds < 0 -- "seen free" -- and without a prior
map the track stage takes points on seen-free cells for mover candidates: the wall's
own points there were kept out of the map and became a confirmed ghost track.
"""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.nav.costmap import Costmap
from apfnav.tracking.map_filter import MapFilterParams

from apfnav.stages.mapping import MapStage, clip_rays, mover_candidates
from apfnav.stages.types import Perception, TrackingOut

RES = 0.05


def stage(costmap: Costmap, **kw: float) -> MapStage:
    return MapStage(costmap, filter_params=MapFilterParams(), is_static=lambda t: True,
                    floor_decimation=1, decay_half_life_s=0.0, **kw)


def frame(t: float, sensor: np.ndarray, band_xy: np.ndarray, floor_xy: np.ndarray
          ) -> Perception:
    band = (np.column_stack([band_xy, np.full(len(band_xy), 0.5)]) if len(band_xy)
            else np.zeros((0, 3)))
    return Perception(t_s=t, sensor_xy_m=sensor, obstacle_points_m=band, floor_xy_m=floor_xy)


def test_clip_rays_ends_short_of_the_point_and_within_the_range() -> None:
    pts = np.array([[3.0, 4.0], [0.06, 0.0], [0.0, -2.0], [np.nan, 1.0]])
    out = clip_rays(pts, (0.0, 0.0), 0.1, range_max_m=4.0)
    # 5 m -> 4.0 m (the range) along (0.6, 0.8); 2 m -> 1.9 m; the point within the
    # margin and the non-finite one are dropped
    assert out == pytest.approx(np.array([[2.4, 3.2], [0.0, -1.9]]))
    assert clip_rays(pts[:3], (0.0, 0.0), 0.0) == pytest.approx(pts[:3])


@pytest.mark.parametrize("margin, clears_wall", [(0.0, True), (0.15, False)])
def test_floor_at_the_foot_of_a_wall_does_not_clear_the_wall(margin: float,
                                                             clears_wall: bool) -> None:
    # a wall face at x = 3.02 seen once from (0, 1.5) (its cells marked), then frames in
    # which only the floor up to its foot returns in those columns (a grazing or
    # sparsely sampled face), with the Kinect's axial noise at 3 m (sigma 0.0012 +
    # 0.0019 (z - 0.4)^2 = 0.014 m): noisy floor points fall in and beyond the wall's
    # cell. The margin the rule needs: 3 sigma + a cell = 0.09 m
    rng = np.random.default_rng(0)
    cm = Costmap((60, 120), RES, range_max_m=4.0)
    st = stage(cm, ray_margin_m=margin)
    sensor = np.array([0.0, 1.5])
    y_wall = np.linspace(1.41, 1.59, 40)
    st.run(frame(0.0, sensor, np.column_stack([np.full(40, 3.02), y_wall]), np.zeros((0, 2))),
           TrackingOut())
    rows = cm.shape[0]
    face = (slice(rows - 1 - int(1.55 / RES), rows - int(1.45 / RES)), int(3.02 / RES))
    assert (cm.log_odds[face] > 0).all()
    for k in range(1, 30):
        floor = np.column_stack([rng.uniform(2.5, 3.02, 200) + rng.normal(0.0, 0.014, 200),
                                 rng.uniform(1.45, 1.55, 200)])
        st.run(frame(k / 30, sensor, np.zeros((0, 2)), floor), TrackingOut())
    # without the margin the wall's cell is cleared to "seen free" (log-odds < 0), and
    # the wall's points on it would be mover candidates; with it the hit stands
    assert bool((cm.log_odds[face] < 0).any()) is clears_wall
    if not clears_wall:
        assert (cm.log_odds[face] > 0).all()
    # the floor well short of the wall is cleared either way
    assert cm.log_odds[rows - 1 - int(1.5 / RES), int(2.5 / RES)] < 0


@pytest.mark.parametrize("protect, cleared", [(0.0, True), (1.5, False)])
def test_grazing_rays_do_not_clear_the_wall_face_they_cross(protect: float,
                                                            cleared: bool) -> None:
    # a wall along y = 2.02 seen at a grazing angle from (0.5, 1.8); its points are
    # sampled every 0.16 m along the face (a depth camera's pixels along a grazing
    # wall: 0.36 deg apart at 160 px), shifted each frame; a ray traced to the end
    # cell's centre (y = 2.025) crosses the face's row of cells (y 2.0-2.05) for
    # 0.025 / tan(angle) before its end: 0.28 m, 5-6 cells, at x = 3
    cm = Costmap((60, 120), RES, range_max_m=4.0)
    st = stage(cm, ray_margin_m=0.1, protect_cells=protect)
    sensor = np.array([0.5, 1.8])
    for k in range(20):
        x = np.arange(2.5 + 0.04 * (k % 4), 4.3, 0.16)
        st.run(frame(k / 30, sensor, np.column_stack([x, np.full(len(x), 2.02)]),
                     np.zeros((0, 2))), TrackingOut())
    rows = cm.shape[0]
    r_face = rows - 1 - int(np.floor(2.02 / RES))
    face = cm.log_odds[r_face, int(3.0 / RES):int(4.2 / RES)]
    # every face cell is hit in some frame; with the rule none is left "seen free"
    assert bool((face < 0).any()) is cleared
    if not cleared:
        assert (face > 0).all()


def test_a_surface_spilling_into_seen_free_cells_is_no_mover_candidate() -> None:
    rng = np.random.default_rng(1)
    # a face on the cell boundary x = 2.5: with 1 cm of depth noise half its points
    # fall in the free cell beyond it (seen free), half in its own (never seen free)
    face = np.column_stack([2.5 + rng.normal(0.0, 0.01, 100), np.linspace(1.0, 1.5, 100)])
    # a walker (a 0.25 m circle's near half) 1 m from it, in seen-free space
    a = np.linspace(-np.pi / 2, np.pi / 2, 40)
    walker = np.column_stack([3.75 - 0.25 * np.cos(a), 1.25 + 0.25 * np.sin(a)])
    pts = np.vstack([face, walker])
    seen_free = np.concatenate([face[:, 0] >= 2.5, np.ones(len(walker), bool)])
    assert seen_free[:100].any() and not seen_free[:100].all()
    ok = mover_candidates(pts, seen_free, 0.15)
    assert not ok[:100].any()  # the spill is the face's own
    assert ok[100:].all()  # the walker, 1 m away, is kept whole
    # the rule off: the spill stays a candidate (what became a ghost track)
    assert (mover_candidates(pts, seen_free, 0.0) == seen_free).all()
    # a walker 0.1 m from the face: only its points within the margin go
    near = walker - np.array([3.5 - 2.6, 0.0])  # nearest point at x = 2.6
    pts2 = np.vstack([face, near])
    ok2 = mover_candidates(pts2, np.concatenate([seen_free[:100], np.ones(40, bool)]), 0.15)
    d = np.min(np.hypot(*(near[:, None, :] - face[None, seen_free[:100] == 0]).T), axis=0)
    assert (ok2[100:] == (d > 0.15)).all() and ok2[100:].any()


# ------------------------------------------------------- learned structure, drifted pose

def test_near_learned_structure_is_the_pose_uncertainty_margin_around_mapped_cells() -> None:
    from apfnav.nav.grid import GridMap

    from apfnav.stages.mapping import near_learned_structure

    # a mapped wall: the column of cells x in [5.0, 5.05), sensor at the origin
    shape = (200, 200)  # 10 m x 10 m, origin (0, 0)
    occ = np.zeros(shape, bool)
    occ[:, 100] = True
    grid = GridMap(np.zeros(shape, bool), RES)
    margin, sig, sig_rad, k = 0.15, 0.05, np.radians(1.0), 2.0
    # points at y = 5.025 (range about 5 + ... m) in front of the wall's cell centre
    # x = 5.025, at cell-centre distances 0.05 .. 0.60 m
    d = np.arange(1, 13) * RES
    pts = np.column_stack([5.025 - d, np.full(len(d), 0.025)])
    r = np.hypot(pts[:, 0], pts[:, 1])
    got = near_learned_structure(pts, (0.0, 0.0), occ, grid, margin, sig, sig_rad, k)
    want = d <= margin + k * (sig + r * sig_rad) + 0.5 * RES + 1e-9
    np.testing.assert_array_equal(got, want)
    assert want.any() and not want.all()  # the bound falls inside the sampled range
    # no uncertainty: the detector's own margin (plus half a cell) and nothing more
    got0 = near_learned_structure(pts, (0.0, 0.0), occ, grid, margin, 0.0, 0.0, k)
    np.testing.assert_array_equal(got0, d <= margin + 0.5 * RES + 1e-9)
    # nothing mapped: nothing is explained
    assert not near_learned_structure(pts, (0.0, 0.0), np.zeros(shape, bool), grid, margin,
                                      sig, sig_rad, k).any()


def test_a_mapped_wall_seen_with_a_heading_error_is_static_a_walker_is_not(
) -> None:
    from apfnav.nav.grid import GridMap

    from apfnav.stages.mapping import near_learned_structure

    # the wall y = 3.0 .. 3.05 mapped across x 0-10 m; the robot at (5, 0) sees it again
    # with its heading 3 degrees off (twice a pose_sigma of 1.5 degrees): the points
    # rotate about the sensor
    shape = (200, 200)
    occ = np.zeros(shape, bool)
    occ[200 - 61, :] = True  # row of y in [3.0, 3.05)
    grid = GridMap(np.zeros(shape, bool), RES)
    sensor = np.array([5.0, 0.0])
    x = np.linspace(1.0, 9.0, 81)
    true_pts = np.column_stack([x, np.full(len(x), 3.0)])
    a = np.radians(3.0)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    seen = sensor + (true_pts - sensor) @ rot.T
    off = np.abs(seen[:, 1] - 3.025)
    assert off.max() > 0.15 + 0.5 * RES  # beyond the detector's fixed margin ...
    assert near_learned_structure(seen, sensor, occ, grid, 0.15, 0.05, np.radians(1.5),
                                  2.0).all()  # ... within the uncertainty's
    # a walker's surface 0.6 m in front of the wall, 2.4 m from the robot: a candidate
    walker = np.column_stack([np.linspace(4.8, 5.2, 9), np.full(9, 2.4)])
    assert not near_learned_structure(walker, sensor, occ, grid, 0.15, 0.05, np.radians(1.5),
                                      2.0).any()
