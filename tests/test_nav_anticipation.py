"""Anticipation: visibility of one frame, phantom-walker growth, occlusion speed limit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.nav.anticipation import (
    AnticipationParams,
    LaneParams,
    PhantomWalkers,
    occlusion_speed_limit,
    stopping_speed,
)
from apfnav.nav.grid import GridMap
from apfnav.nav.visibility import column_ranges, visible_free_mask

RES = 0.05


def ray_box(origin: tuple[float, float], bearings: np.ndarray,
            box: tuple[float, float, float, float]) -> np.ndarray:
    """(K,) range from ``origin`` along world bearings to the axis-aligned box
    (xmin, ymin, xmax, ymax) by the slab method; ``inf`` when missed."""
    ox, oy = origin
    dx, dy = np.cos(bearings), np.sin(bearings)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx1, tx2 = (box[0] - ox) / dx, (box[2] - ox) / dx
        ty1, ty2 = (box[1] - oy) / dy, (box[3] - oy) / dy
    tmin = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
    tmax = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
    return np.where((tmax >= tmin) & (tmax > 0), np.maximum(tmin, 0.0), np.inf)


def box_cells(shape: tuple[int, int], box: tuple[float, float, float, float]) -> np.ndarray:
    """Cells (grid origin (0, 0), RES) whose centre lies in the box."""
    rows, cols = shape
    x = (np.arange(cols) + 0.5) * RES
    y = (rows - np.arange(rows) - 0.5) * RES
    inx = (x >= box[0]) & (x <= box[2])
    iny = (y >= box[1]) & (y <= box[3])
    return iny[:, None] & inx[None, :]


# --------------------------------------------------------------------------- visibility

def test_visible_free_blind_range_fov_and_shadow() -> None:
    shape = (80, 80)  # 4 m x 4 m
    sensor = (2.0, 2.0)
    bearings = np.linspace(-math.radians(28.5), math.radians(28.5), 200)
    no_return = np.full(200, np.nan)
    kw = dict(range_min_m=0.8, range_max_m=1.5, hfov_rad=math.radians(57.0))
    grid = GridMap(np.zeros(shape, bool), RES)
    cells = np.stack(np.meshgrid(np.arange(80), np.arange(80)), -1)  # (row, col, [col,row])
    xy = grid.cell_to_world(cells)
    dist = np.hypot(xy[..., 0] - 2.0, xy[..., 1] - 2.0)
    bear = np.arctan2(xy[..., 1] - 2.0, xy[..., 0] - 2.0)
    in_fov = np.abs(bear) <= math.radians(28.5)
    m = visible_free_mask(shape, RES, (0, 0), sensor, 0.0, bearings, no_return, **kw)
    # nothing returned: free between range_min and range_max (whole cells), blind not
    expect = in_fov & (dist - RES / 2 >= 0.8) & (dist + RES / 2 <= 1.5)
    assert np.array_equal(m, expect)
    # every column hits at 1.2 m: the blind segment is crossed by the rays (cleared),
    # the cells behind 1.2 m are shadowed
    hits = np.full(200, 1.2)
    m2 = visible_free_mask(shape, RES, (0, 0), sensor, 0.0, bearings, hits, **kw)
    assert np.array_equal(m2, in_fov & (dist + RES / 2 <= 1.2))
    m3 = visible_free_mask(shape, RES, (0, 0), sensor, 0.0, bearings, hits,
                           blind_rays_clear=False, **kw)
    assert np.array_equal(m3, in_fov & (dist - RES / 2 >= 0.8) & (dist + RES / 2 <= 1.2))
    # turned by 180 deg: what was in view is not
    m4 = visible_free_mask(shape, RES, (0, 0), sensor, math.pi, bearings, hits, **kw)
    assert not (m4 & m2).any() and m4.sum() == m2.sum()


def test_column_ranges_nearest_point_per_bearing_bin() -> None:
    pts = np.array([[2.0, 0.0], [1.0, 0.0], [1.0, 1.0], [-1.0, 0.0]])
    b, r = column_ranges(pts, (0.0, 0.0), 0.0, math.radians(60), 3)
    assert np.allclose(b, np.radians([-20, 0, 20]))
    assert np.isnan(r[0]) and r[1] == 1.0 and np.isnan(r[2])  # 45 deg and behind: outside
    b2, r2 = column_ranges(pts, (0.0, 0.0), math.pi / 4, math.radians(60), 3)
    assert r2[1] == pytest.approx(math.sqrt(2)) and np.isnan(r2[0]) and np.isnan(r2[2])


# --------------------------------------------------------------------------- phantoms

def test_phantom_growth_rate_is_walker_speed_with_subcell_steps() -> None:
    shape = (1, 100)
    occ = np.zeros(shape, bool)
    seen = np.zeros(shape, bool)
    seen[0, :60] = True
    params = AnticipationParams(walker_speed_m_s=1.5, walker_radius_m=0.0)
    for dt in (0.5, 0.01):  # one big step, or 50 steps of 0.3 cell each
        ph = PhantomWalkers(shape, RES, params)
        ph.update(0.0, seen, occ)
        assert ph.P[0, :60].sum() == 0 and ph.P[0, 60:].all()
        t = 0.0
        for _ in range(round(0.5 / dt)):
            t += dt
            ph.update(t, np.zeros(shape, bool), occ)
        # 1.5 m/s x 0.5 s = 0.75 m = 15 cells back into the seen part
        assert np.flatnonzero(ph.P[0])[0] == 60 - 15


def test_phantoms_do_not_cross_walls_and_respect_the_walker_body() -> None:
    shape = (20, 40)
    occ = np.zeros(shape, bool)
    occ[:, 20] = True  # a full-height wall one cell thick
    seen = np.zeros(shape, bool)
    seen[:, :20] = True
    ph = PhantomWalkers(shape, RES, AnticipationParams(walker_radius_m=0.0))
    ph.update(0.0, seen, occ)
    ph.update(10.0, np.zeros(shape, bool), occ)  # 15 m of growth
    assert not ph.P[:, :21].any() and ph.P[:, 21:].all()
    # body rule: a walker (0.25 m) centred within 0.25 - res/2 of a seen cell would
    # have blocked that cell's ray: those centres are cleared too
    ph2 = PhantomWalkers((1, 100), RES, AnticipationParams(walker_radius_m=0.25))
    s = np.zeros((1, 100), bool)
    s[0, :50] = True
    ph2.update(0.0, s, np.zeros((1, 100), bool))
    assert np.flatnonzero(ph2.P[0])[0] == 50 + 4  # 0.225 m = 4.5 cells


def test_walker_fit_phantoms_keep_off_walls_and_pass_only_gaps_a_walker_fits() -> None:
    # a wall across a 3 m room at x = 2 m with one gap; unseen space east of it
    shape = (60, 80)  # 4 m x 3 m
    ys = (shape[0] - np.arange(shape[0]) - 0.5) * RES
    for gap_m, leaks in ((0.40, False), (0.80, True)):
        occ = np.zeros(shape, bool)
        occ[:, 40] = True
        occ[np.abs(ys - 1.5) < gap_m / 2, 40] = False
        seen = np.zeros(shape, bool)
        seen[:, :40] = True
        ph = PhantomWalkers(shape, RES, AnticipationParams(walker_radius_m=0.25))
        ph.update(0.0, seen, occ)
        ph.update(10.0, np.zeros(shape, bool), occ)  # 15 m of growth
        assert bool(ph.P[:, :40].any()) == leaks, gap_m
        # away from the gap, centres stay 0.225 m (4.5 cells) clear of the wall
        away = np.abs(ys - 1.5) > gap_m / 2 + 0.3
        assert not ph.P[away, 41:45].any() and ph.P[away, 45:].all()
    # walker_fit off: the literal free cells, through any gap
    occ = np.zeros(shape, bool)
    occ[:, 40] = True
    occ[np.abs(ys - 1.5) < 0.2, 40] = False
    ph = PhantomWalkers(shape, RES, AnticipationParams(walker_radius_m=0.25,
                                                       walker_fit=False))
    ph.update(0.0, np.zeros(shape, bool) | (np.arange(80) < 40)[None, :], occ)
    ph.update(10.0, np.zeros(shape, bool), occ)
    assert ph.P[:, :40].any() and ph.P[:, 41].any()


def test_space_that_grew_back_a_moment_ago_is_in_p_but_not_stale() -> None:
    shape = (1, 100)
    occ = np.zeros(shape, bool)
    seen = np.zeros(shape, bool)
    seen[0, :60] = True
    ph = PhantomWalkers(shape, RES, AnticipationParams(walker_speed_m_s=1.5,
                                                       walker_radius_m=0.0))
    ph.update(0.0, seen, occ)
    ph.update(0.5, np.zeros(shape, bool), occ)  # 0.75 m grows back: cells 45-59
    assert ph.P[0, 45:].all() and not ph.P[0, :45].any()
    st = ph.stale(0.5, 4.0)
    assert st[0, 60:].all() and not st[0, :60].any()  # never seen: stale at once
    assert ph.stale(4.0, 4.0)[0, 45:].all()  # 4 s after they were seen


# --------------------------------------------------------------------------- speed limit

# Corner case: the robot at (1, 1) looks along +x, the path runs along y = 1.
# A wall occupies x in [2, 3], y in [1.3, 3]; its far lower corner (3, 1.3) is
# the occlusion edge: the shadow behind the wall starts there (the shadow line
# rises at slope 0.15, so the corner is the shadow's point nearest the path).
# The disc of radius R = 0.18 + 0.25 around the path point (x, 1) touches the
# corner when (x - 3)^2 + 0.3^2 = R^2: x = 3 - sqrt(R^2 - 0.09), so
# d = 2 - sqrt(R^2 - 0.09) from the robot.
SHAPE = (60, 120)  # 6 m x 3 m
WALL = (2.0, 1.3, 3.0, 3.0)
ROBOT = (1.0, 1.0)
R_ROBOT, R_WALKER = 0.18, 0.25
D_CORNER = 2.0 - math.sqrt((R_ROBOT + R_WALKER) ** 2 - 0.3 ** 2)


def corner_phantoms() -> tuple[np.ndarray, GridMap]:
    occ = box_cells(SHAPE, WALL)
    bearings = np.linspace(-math.radians(85), math.radians(85), 2000)
    ranges = ray_box(ROBOT, bearings, WALL)
    vis = visible_free_mask(SHAPE, RES, (0, 0), ROBOT, 0.0, bearings, ranges,
                            range_min_m=0.1, range_max_m=10.0, hfov_rad=math.radians(170))
    # no body rule: P is exactly the unseen free space (the shadow's edge is the
    # ray through the corner)
    ph = PhantomWalkers(SHAPE, RES, AnticipationParams(walker_radius_m=0.0))
    ph.update(0.0, vis, occ)
    return ph.P, GridMap(occ, RES)


PATH = np.array([ROBOT, (5.5, 1.0)])


def test_occlusion_limit_matches_the_stopping_formula_at_a_corner() -> None:
    P, grid = corner_phantoms()
    col, row = grid.world_to_cell(np.array([3.3, 2.0]))
    assert P[row, col]  # behind the wall: unseen
    col, row = grid.world_to_cell(np.array([3.3, 1.2]))
    assert not P[row, col]  # beside the corner, in view
    params = AnticipationParams(decel_m_s2=1.0, reaction_s=0.1, margin_m=0.1)
    lim = occlusion_speed_limit(PATH, P, grid, R_ROBOT, R_WALKER, params)
    assert lim.source == "occlusion"
    # d within one cell diagonal plus the half-cell sampling of the path: the
    # shadow's first cell centre lies up to a cell from the corner and
    # dd/dy = 0.3 / sqrt(R^2 - 0.09) ~ 1
    assert lim.distance_m == pytest.approx(D_CORNER, abs=RES * math.sqrt(2) + RES / 2)
    a, t_r, m = 1.0, 0.1, 0.1
    v = a * (-t_r + math.sqrt(t_r ** 2 + 2 * (lim.distance_m - m) / a))
    assert lim.v_max_m_s == pytest.approx(v, rel=1e-12)
    # the allowed speed's stopping distance uses exactly the free arc
    assert v * t_r + v * v / (2 * a) == pytest.approx(lim.distance_m - m)
    v_true = stopping_speed(D_CORNER - m, a, t_r)
    assert lim.v_max_m_s == pytest.approx(v_true, abs=0.1 * v_true)
    assert lim.point_m[1] == pytest.approx(1.0)


def test_unseen_lane_crossing_gives_the_stricter_limit() -> None:
    P, grid = corner_phantoms()
    params = AnticipationParams(decel_m_s2=1.0, reaction_s=0.1, margin_m=0.1,
                                lane=LaneParams(threshold=0.2, margin_m=0.3))
    no_lane = occlusion_speed_limit(PATH, P, grid, R_ROBOT, R_WALKER, params,
                                    flow=np.zeros(SHAPE))
    flow = np.zeros(SHAPE)
    flow[:, 60:70] = 1.0  # a learned lane x in [3.0, 3.5], crossing the path
    lane = occlusion_speed_limit(PATH, P, grid, R_ROBOT, R_WALKER, params, flow=flow)
    assert no_lane.source == "occlusion" and lane.source == "lane"
    # the lane's unseen part begins at the corner: same d, 0.3 m more margin
    assert lane.distance_m == pytest.approx(no_lane.distance_m)
    assert no_lane.v_max_m_s == pytest.approx(stopping_speed(no_lane.distance_m - 0.1, 1, 0.1))
    assert lane.v_max_m_s == pytest.approx(stopping_speed(lane.distance_m - 0.4, 1, 0.1))
    assert lane.v_max_m_s < no_lane.v_max_m_s
    # a lane that lies in view adds nothing
    seen_lane = np.zeros(SHAPE)
    seen_lane[:, 30:34] = 1.0  # x in [1.5, 1.7], in front of the wall: seen free
    same = occlusion_speed_limit(PATH, P, grid, R_ROBOT, R_WALKER, params, flow=seen_lane)
    assert same == no_lane


def test_no_phantom_no_limit_and_stopping_speed_edges() -> None:
    grid = GridMap(np.zeros((20, 20), bool), RES)
    lim = occlusion_speed_limit(np.array([[0.1, 0.5], [0.9, 0.5]]), np.zeros((20, 20), bool),
                                grid, 0.18, 0.25)
    assert lim.v_max_m_s == math.inf and lim.source == "none"
    assert lim.to_dict() == {"v_max_m_s": None, "distance_m": None, "point_m": None,
                             "source": "none"}
    assert stopping_speed(0.0, 1.0, 0.1) == 0.0
    assert stopping_speed(-1.0, 1.0, 0.1) == 0.0
    assert stopping_speed(0.5, 2.0, 0.0) == pytest.approx(math.sqrt(2 * 2.0 * 0.5))
    with pytest.raises(ValueError):
        AnticipationParams(margin_m=-0.1)


def test_config_anticipation_section_defaults_and_bad_values(tmp_path) -> None:
    from testkit import assert_config_error

    from apfnav.config import ExperimentConfig

    cfg = ExperimentConfig.model_validate({"nav": {"max_accel_m_s2": 0.7}})
    p = cfg.anticipation_params()
    assert p.walker_speed_m_s == 1.5 and p.decel_m_s2 == 0.7
    assert p.lane.threshold == cfg.anticipation.lane.threshold
    for text, line, key in [
        ("anticipation:\n  margin_m: -0.2\n", 2, "anticipation.margin_m"),
        ("anticipation:\n  lane:\n    threshold: 2\n", 3, "anticipation.lane.threshold"),
        ("anticipation:\n  walker_sped_m_s: 1\n", 2, "anticipation.walker_sped_m_s"),
    ]:
        assert_config_error(tmp_path, text, line, key)


def test_kinect_flanks_do_not_pin_the_limit_in_a_walled_room() -> None:
    # A 57 deg view down a room whose far wall returns at 3 m in every column:
    # the unseen flanks reach the robot's own body, but walker centres there
    # would have to stand within R of the robot (ignored) or would block rays
    # of the view (body rule); the limit comes from the shadow behind the 3 m
    # returns: d >= 3 - R - (half a cell + sampling), far above the flank scale.
    shape = (120, 160)
    occ = np.zeros(shape, bool)
    bearings = np.linspace(-math.radians(28.5), math.radians(28.5), 160)
    ph = PhantomWalkers(shape, RES, AnticipationParams())
    for k in range(30):  # one second standing still: phantoms regrow at 1.5 m/s
        vis = visible_free_mask(shape, RES, (0, 0), (1.0, 3.0), 0.0, bearings,
                                np.full(160, 3.0), 0.8, 4.0, math.radians(57))
        ph.update(k / 30, vis, occ)
    grid = GridMap(occ, RES)
    lim = occlusion_speed_limit(np.array([[1.0, 3.0], [5.0, 3.0]]), ph.P, grid, 0.18, 0.25)
    assert lim.distance_m >= 3.0 - 0.43 - RES
    # without the body rule the flank (cells just outside the view) is within R
    ph0 = PhantomWalkers(shape, RES, AnticipationParams(walker_radius_m=0.0))
    ph0.update(0.0, vis, occ)
    lim0 = occlusion_speed_limit(np.array([[1.0, 3.0], [5.0, 3.0]]), ph0.P, grid, 0.18, 0.25)
    assert lim0.distance_m < 0.5


def test_disc_on_lane_is_the_disc_touching_a_lane_cell() -> None:
    from apfnav.nav.anticipation import disc_on_lane
    grid = GridMap(np.zeros((60, 60), bool), RES)
    flow = np.zeros(grid.shape)
    # a lane along y = 1.5 m: the cell row whose centres lie at y = 1.525 m
    row = int(grid.world_to_cell(np.array([0.0, 1.51]))[1])
    flow[row, :] = 1.0
    lane_y = float(grid.cell_to_world(np.array([0, row]))[1])
    assert lane_y == pytest.approx(1.525)
    for dy, radius, touches in ((0.40, 0.45, True), (0.40, 0.39, False),
                                (-0.30, 0.31, True), (-0.30, 0.29, False)):
        xy = (1.0, lane_y + dy)
        assert disc_on_lane(flow, grid, xy, radius, 0.2) is touches
    # below the threshold it is no lane; no flow, no lane
    assert not disc_on_lane(flow * 0.1, grid, (1.0, lane_y), 0.5, 0.2)
    assert not disc_on_lane(None, grid, (1.0, lane_y), 0.5, 0.2)
    # a disc wholly outside the grid touches nothing
    assert not disc_on_lane(flow, grid, (-5.0, lane_y), 0.5, 0.2)
    with pytest.raises(ValueError):
        disc_on_lane(np.zeros((3, 3)), grid, (1.0, 1.0), 0.5, 0.2)
