"""Flank looks (apfnav.nav.flank): the geodesic reach and the hazard's geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.nav.flank import FlankParams, find_flank_target, geodesic_distance
from apfnav.nav.grid import GridMap
from apfnav.nav.looking import LookParams
from apfnav.nav.visibility import visible_free_mask

RES = 0.05
HFOV = math.radians(57.0)
R = 0.43  # robot 0.18 + walker 0.25


def room(cols: int = 160, rows: int = 120) -> np.ndarray:
    occ = np.zeros((rows, cols), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return occ


def cell_y(rows: int) -> np.ndarray:
    return (rows - np.arange(rows) - 0.5) * RES


def unseen_but_view(occ: np.ndarray, xy, yaw: float) -> np.ndarray:
    """P after one frame in an empty room: every free cell not in the view."""
    b = np.linspace(-HFOV / 2, HFOV / 2, 80)
    vis = visible_free_mask(occ.shape, RES, (0.0, 0.0), xy, yaw, b, np.full(80, np.nan),
                            0.8, 4.0, HFOV)
    return ~occ & ~vis


def target(P, occ, xy=(1.0, 3.0), yaw=0.0, path=((1.0, 3.0), (7.0, 3.0)), **kw):
    kw.setdefault("aim", "cover")  # the geometry of the hazard; the edge aim is tested apart
    return find_flank_target(np.array(path), P, GridMap(occ, RES), np.array(xy), yaw, HFOV,
                             R, 0.58, FlankParams(**kw), obstacles=occ,
                             travel_dir=np.array([math.cos(yaw), math.sin(yaw)]))


def test_geodesic_distance_is_exact_along_the_axes_and_octagonal_on_diagonals():
    src = np.zeros((61, 61), bool)
    src[30, 30] = True
    d = geodesic_distance(src, np.ones_like(src), RES, 5.0)
    assert d[30, 30] == 0.0
    assert d[30, 50] == pytest.approx(20 * RES) and d[10, 30] == pytest.approx(20 * RES)
    rr, cc = np.nonzero(np.isfinite(d))
    eu = np.hypot(rr - 30, cc - 30) * RES
    g = d[rr, cc]
    assert np.all(g <= eu + RES + 1e-9) and np.all(g >= 0.89 * eu - 1e-9)
    far = eu > 1.0
    assert np.all(g[far] <= eu[far] + 1e-9)


def test_geodesic_distance_goes_round_a_wall_not_through_it():
    src = np.zeros((50, 50), bool)
    src[25, 5] = True
    ok = np.ones((50, 50), bool)
    ok[:40, 20] = False  # a wall at column 20 from the top down to row 39
    d = geodesic_distance(src, ok, RES, 5.0)
    # through the gap below row 39: at least the Euclidean detour via (39.5, 20)
    detour = (math.hypot(39.5 - 25, 20 - 5) + math.hypot(39.5 - 25, 30 - 20)) * RES
    assert d[25, 30] >= 0.89 * detour
    assert d[25, 30] > 25 * RES + 0.5  # far more than straight through
    assert math.isinf(geodesic_distance(src, ok, RES, 1.0)[25, 30])


def test_an_open_room_seen_only_ahead_asks_for_a_look_at_a_flank():
    occ = room()
    tg = target(unseen_but_view(occ, (1.0, 3.0), 0.0), occ)
    assert tg is not None
    # the look turns well past the view's edge, to one flank
    assert math.radians(40) <= abs(tg.bearing_rad) <= math.radians(120)
    assert 0.0 <= tg.arc_m <= 1.5


def test_the_look_turns_to_the_side_that_is_unseen():
    occ = room()
    P = unseen_but_view(occ, (1.0, 3.0), 0.0)
    P[cell_y(P.shape[0]) > 3.0, :] = False  # the left was seen: only the right is unseen
    tg = target(P, occ)
    assert tg is not None and tg.bearing_rad < -math.radians(40)
    P = unseen_but_view(occ, (1.0, 3.0), 0.0)
    P[cell_y(P.shape[0]) < 3.0, :] = False
    tg = target(P, occ)
    assert tg is not None and tg.bearing_rad > math.radians(40)


def test_no_look_when_only_space_behind_is_unseen():
    occ = room()
    P = unseen_but_view(occ, (1.0, 3.0), 0.0)
    xs = (np.arange(P.shape[1]) + 0.5) * RES
    P[:, xs > 1.0 - 0.3] = False  # everything ahead of 0.3 m behind the robot was seen
    assert target(P, occ) is None


def test_unseen_floor_beyond_the_reach_is_no_hazard():
    occ = room()
    P = np.zeros_like(occ)
    ys = cell_y(P.shape[0])
    P[ys < 0.9, :] = True  # a strip 2.1 m right of the path (path y = 3.0)
    P &= ~occ
    # nearest unseen floor: 3.0 - 0.9 = 2.1 m from the path, 1.67 m from its disc
    assert target(P, occ, reach_m=1.5, open_m=0.0) is None
    assert target(P, occ, reach_m=2.0, open_m=0.0) is not None


def test_the_slivers_beside_a_corridor_robot_are_no_open_floor():
    # a 2 m corridor (y 2.0-4.0) in the room: walls along both sides
    occ = room()
    ys = cell_y(occ.shape[0])
    occ[np.abs(ys - 1.95) < 0.03, :] = True
    occ[np.abs(ys - 4.05) < 0.03, :] = True
    P = unseen_but_view(occ, (1.0, 3.0), 0.0)
    P[(ys < 2.0) | (ys > 4.0), :] = False  # only the corridor matters here
    assert target(P, occ, open_m=0.0) is not None  # the unseen strips beside the robot
    assert target(P, occ) is None  # all within 1 m of a wall: the door looks' business


def test_a_room_behind_a_wall_is_as_far_as_its_door():
    # a corridor y 2.4-3.6 with a solid wall at y = 3.6 and an unseen room north of it
    occ = room()
    ys = cell_y(occ.shape[0])
    wall_row = int(np.argmin(np.abs(ys - 3.65)))
    occ[wall_row, :] = True
    P = np.zeros_like(occ)
    P[: wall_row, :] = True
    P &= ~occ
    # 0.6 m away through the wall, unreachable
    assert target(P, occ, reach_m=2.0, open_m=0.0) is None
    # a 1 m door at x 2.0-3.0, 1-2 m ahead of the robot: the look goes to it
    xs = (np.arange(occ.shape[1]) + 0.5) * RES
    occ[wall_row, (xs > 2.0) & (xs < 3.0)] = False
    tg = target(P, occ, reach_m=2.0, open_m=0.0)
    assert tg is not None and tg.bearing_rad > math.radians(30)


def test_the_flank_gates_are_the_look_machines_gates():
    fl = FlankParams(fresh_s=2.5, min_travel_m=0.4, min_interval_s=0.7)
    lp = fl.look_params(LookParams())
    assert (lp.fresh_s, lp.min_travel_m, lp.min_interval_s) == (2.5, 0.4, 0.7)
    assert lp.omega_rad_s == LookParams().omega_rad_s
    with pytest.raises(ValueError):
        FlankParams(reach_m=0.0)


def test_edge_aim_turns_only_far_enough_to_bring_the_nearest_hazard_into_view():
    occ = room()
    P = unseen_but_view(occ, (1.0, 3.0), 0.0)
    P[cell_y(P.shape[0]) > 3.0, :] = False  # only the right is unseen
    cover = target(P, occ)
    edge = target(P, occ, aim="edge", edge_in_deg=10.0)
    assert cover is not None and edge is not None
    assert edge.bearing_rad < 0 and abs(edge.bearing_rad) < abs(cover.bearing_rad)
    # the hazard the turn is for lies 10 deg inside the new view's right edge, and it
    # was outside the old view (beyond its edge less the 5 deg margin)
    rj = edge.bearing_rad - (HFOV / 2 - math.radians(10.0))
    assert rj < -(HFOV / 2 - math.radians(5.0))
    ys, xs = np.nonzero(P)
    bearings = np.arctan2(cell_y(P.shape[0])[ys] - 3.0, (xs + 0.5) * RES - 1.0)
    assert np.min(np.abs(bearings - rj)) < math.radians(3.0)  # a real P cell's bearing


def test_an_unknown_aim_is_refused():
    with pytest.raises(ValueError, match="aim"):
        FlankParams(aim="sideways")
