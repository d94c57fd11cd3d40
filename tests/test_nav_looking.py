"""Look before crossing: the hazard search, the look state machine, the 'behind' growth
rule of the phantom set and the floor-cleared blind range."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.nav.anticipation import AnticipationParams, PhantomWalkers
from apfnav.nav.grid import GridMap
from apfnav.nav.looking import LookBehaviour, LookParams, find_look_target
from apfnav.nav.visibility import visible_free_mask

RES = 0.05
HFOV = math.radians(57.0)
R = 0.43  # robot 0.18 + walker 0.25


def cells_in(shape: tuple[int, int], box: tuple[float, float, float, float]) -> np.ndarray:
    """Cells (grid origin (0, 0)) whose centre lies in the box (xmin, ymin, xmax, ymax)."""
    rows, cols = shape
    x = (np.arange(cols) + 0.5) * RES
    y = (rows - np.arange(rows) - 0.5) * RES
    return (((y >= box[1]) & (y <= box[3]))[:, None]
            & ((x >= box[0]) & (x <= box[2]))[None, :])


def straight_path(x0: float, y: float, length: float) -> np.ndarray:
    return np.array([[x0, y], [x0 + length, y]])


# --------------------------------------------------------------------------- hazard

def test_unseen_doorway_on_the_flank_is_the_target() -> None:
    shape = (100, 160)  # 8 m x 5 m
    grid = GridMap(np.zeros(shape, bool), RES)
    robot = np.array([2.0, 1.5])
    # unseen space only in a 1 m square around (3.0, 3.0): 1.5 m to the left, 1 m ahead
    P = cells_in(shape, (2.5, 2.5, 3.5, 3.5))
    t = find_look_target(straight_path(2.0, 1.5, 4.0), P, grid, robot, 0.0, HFOV, R,
                         LookParams(deep_m=0.0))
    assert t is not None
    # first path sample whose R + reach disc (1.63 m) touches the square's nearest
    # corner (2.5, 2.5), 1.0 m above the path: x = 2.5 - sqrt(1.63^2 - 1.0^2)
    x_touch = 2.5 - math.sqrt((R + LookParams().reach_m) ** 2 - 1.0 ** 2)
    assert t.arc_m == pytest.approx(max(x_touch - 2.0, 0.0), abs=RES)
    assert t.point_m[1] == pytest.approx(2.5, abs=RES)
    assert math.degrees(t.bearing_rad) > 28.5  # out of view: that is why it is a target


def test_a_sliver_too_thin_to_hide_a_walker_is_no_target() -> None:
    shape = (100, 160)
    grid = GridMap(np.zeros(shape, bool), RES)
    robot = np.array([2.0, 1.5])
    path = straight_path(2.0, 1.5, 4.0)
    sliver = cells_in(shape, (2.5, 2.6, 4.5, 2.9))  # 0.3 m wide strip, 1.1-1.4 m aside
    assert find_look_target(path, sliver, grid, robot, 0.0, HFOV, R,
                            LookParams(deep_m=0.0)) is not None
    assert find_look_target(path, sliver, grid, robot, 0.0, HFOV, R,
                            LookParams(deep_m=0.25)) is None
    # a 1 m wide region at the same place is deep enough
    room = cells_in(shape, (2.5, 2.6, 4.5, 3.6))
    t = find_look_target(path, room, grid, robot, 0.0, HFOV, R, LookParams(deep_m=0.25))
    assert t is not None and t.point_m[1] >= 2.6 + 0.25 - RES


def test_no_target_when_the_unseen_space_is_in_view_far_or_absent() -> None:
    shape = (100, 160)
    grid = GridMap(np.zeros(shape, bool), RES)
    robot = np.array([2.0, 1.5])
    path = straight_path(2.0, 1.5, 4.0)
    # a shadow straight ahead, inside the camera's view: turning would not show it
    ahead = cells_in(shape, (3.5, 1.3, 3.8, 1.7))
    assert find_look_target(path, ahead, grid, robot, 0.0, HFOV, R) is None
    # the same square as in the doorway test, but 2.5 m to the side: beyond reach
    far = cells_in(shape, (2.5, 4.2, 3.5, 4.9))
    assert find_look_target(path, far, grid, robot, 0.0, HFOV, R) is None
    assert find_look_target(path, np.zeros(shape, bool), grid, robot, 0.0, HFOV, R) is None
    # the doorway square, but the robot already faces it (45 degrees left)
    door = cells_in(shape, (2.5, 2.5, 3.5, 3.5))
    facing = math.atan2(1.5, 1.0)
    assert find_look_target(path, door, grid, robot, facing, HFOV, R) is None


def corridor(door: tuple[float, float] | None) -> tuple[np.ndarray, np.ndarray]:
    """An 8 m x 5 m floor: a 1.2 m corridor (y 2.0-3.2) between 0.2 m walls, rooms
    beyond both walls, with an optional door (x from, x to) in the upper wall.
    Returns (obstacles, P): P = every free cell outside the corridor (the rooms, never
    seen) -- the corridor itself has been seen."""
    shape = (100, 160)
    occ = cells_in(shape, (0.0, 1.8, 8.0, 2.0)) | cells_in(shape, (0.0, 3.2, 8.0, 3.4))
    if door is not None:
        occ &= ~cells_in(shape, (door[0], 3.2, door[1], 3.4))
    inside = cells_in(shape, (0.0, 2.0, 8.0, 3.2))
    return occ, ~occ & ~inside


def test_continuous_corridor_walls_give_no_look_target() -> None:
    occ, P = corridor(None)
    grid = GridMap(np.zeros(P.shape, bool), RES)
    robot, path = np.array([2.0, 2.6]), straight_path(2.0, 2.6, 4.0)
    # the rooms beside the walls are unseen, out of view and within reach of the path
    # in a straight line: without the obstacles' geometry they would be the target ...
    assert find_look_target(path, P, grid, robot, 0.0, HFOV, R) is not None
    # ... but nobody can step out of them through a continuous wall
    assert find_look_target(path, P, grid, robot, 0.0, HFOV, R, obstacles=occ) is None


def test_a_door_in_the_corridor_wall_is_the_look_target() -> None:
    occ, P = corridor((3.0, 3.9))
    grid = GridMap(np.zeros(P.shape, bool), RES)
    robot, path = np.array([2.0, 2.6]), straight_path(2.0, 2.6, 4.0)
    t = find_look_target(path, P, grid, robot, 0.0, HFOV, R, obstacles=occ)
    assert t is not None
    # the target is in the doorway: between the jambs, at least deep_m (centre to
    # centre, less a cell) beyond the corridor's edge at y = 3.2, at most just inside
    # the room
    deep = LookParams().deep_m
    assert 3.0 - RES <= t.point_m[0] <= 3.9 + RES
    assert 3.2 + deep - RES <= t.point_m[1] <= 3.4 + 0.6
    # the path sample it threatens is within R + reach of it, and no earlier sample is:
    # the first sample whose disc reaches the nearest door cell that is deep enough,
    # (3.0, 3.2 + deep - RES), in a straight line, or later
    reach = R + LookParams().reach_m
    d = np.hypot(t.point_m[0] - (2.0 + t.arc_m), t.point_m[1] - 2.6)
    assert d <= reach + 1e-9
    x_touch = 3.0 - math.sqrt(reach ** 2 - (3.2 + deep - RES - 2.6) ** 2)
    assert t.arc_m >= x_touch - 2.0 - RES
    assert math.degrees(abs(t.bearing_rad)) > 28.5


def test_the_room_behind_a_wall_end_is_a_target_around_the_corner() -> None:
    # the upper wall stops at x = 3.5: beyond its end the room opens onto the corridor
    occ, P = corridor((3.5, 8.0))
    grid = GridMap(np.zeros(P.shape, bool), RES)
    t = find_look_target(straight_path(2.0, 2.6, 4.0), P, grid, np.array([2.0, 2.6]), 0.0,
                         HFOV, R, obstacles=occ)
    assert t is not None and t.point_m[0] >= 3.5 - RES and t.point_m[1] > 3.2


def test_a_diagonal_one_cell_wall_does_not_leak() -> None:
    # unseen space beyond a wall one cell thick running at 45 degrees: a king's move
    # would slip between its cells; the obstacles are grown by a cell first
    shape = (100, 160)
    rr, cc = np.mgrid[0:shape[0], 0:shape[1]]
    occ = (rr + cc == 100)  # cells on the anti-diagonal r + c = 100
    P = (rr + cc < 100)  # everything above-left of it (the upper left of the grid)
    grid = GridMap(np.zeros(shape, bool), RES)
    # a path just below-right of the wall, running along it, 0.6 m from it
    c0 = np.array([(60 + 0.5) * RES, (shape[0] - 60 - 0.5) * RES])  # cell (r 60, c 60)
    along = np.array([1.0, 1.0]) / math.sqrt(2.0)  # up-right in the world: along the wall
    path = np.array([c0 - along, c0 + along])
    t_open = find_look_target(path, P, grid, c0, float(np.arctan2(*along[::-1])), HFOV, R)
    assert t_open is not None  # in a straight line the unseen side is in reach
    assert find_look_target(path, P, grid, c0, float(np.arctan2(*along[::-1])), HFOV, R,
                            obstacles=occ) is None


# --------------------------------------------------------------------------- behaviour

def drive(look: LookBehaviour, target, t0: float, yaw: float, dt: float = 1 / 30,
          steps: int = 400, busy: bool = False):
    """Integrate the look's turn on a robot at (0, 0); returns (twists, final yaw, t)."""
    out = []
    t = t0
    for _ in range(steps):
        tw = look.update(t, np.zeros(2), yaw, target, busy=busy)
        if tw is None:
            break
        out.append(tw)
        yaw += tw[1] * dt
        t += dt
    return out, yaw, t


def left_room_target(params: LookParams | None = None):
    """The look target of a 4 m path along y = 0 with an unseen 0.5 m room up on
    its left (grid 100 x 90 cells from (-1, -3) m)."""
    return find_look_target(straight_path(0.0, 0.0, 4.0),
                            np.pad(np.ones((10, 10), bool), ((20, 70), (20, 60))),
                            GridMap(np.zeros((100, 90), bool), RES, origin_m=(-1.0, -3.0)),
                            np.zeros(2), 0.0, HFOV, R, params)


def test_look_turns_to_the_target_holds_then_hands_back() -> None:
    p = LookParams(min_travel_m=0.0, pass_radius_m=0.0)  # fresh_s alone
    target = left_room_target(p)
    assert target is not None
    look = LookBehaviour(p)
    twists, yaw, t = drive(look, target, 0.0, 0.0)
    assert twists and all(v == 0.0 for v, _ in twists)  # it never drives while looking
    assert all(w > 0 for _, w in twists if w != 0.0)  # the target is on the left
    assert abs(yaw - target.bearing_rad) <= math.radians(p.aligned_deg) + 1e-9
    held = sum(1 for v, w in twists if w == 0.0)
    assert held * (1 / 30) == pytest.approx(p.hold_s, abs=2 / 30)
    assert look.stats.looks == 1 and not look.active
    # the same place is fresh: no second look until fresh_s has passed
    assert look.update(t + 2.0, np.zeros(2), 0.0, target) is None
    assert look.update(t + p.fresh_s + 0.1, np.zeros(2), 0.0, target) is not None
    assert look.stats.looks == 2
    assert [e["point_m"] for e in look.stats.events] == [[round(c, 3) for c in target.point_m]] * 2


def test_no_new_look_before_the_robot_has_travelled_min_travel() -> None:
    target = left_room_target(LookParams(deep_m=0.0))
    look = LookBehaviour(LookParams(min_travel_m=1.5, fresh_s=0.0, pass_radius_m=0.0))
    _, _, t = drive(look, target, 0.0, 0.0)
    assert look.stats.looks == 1
    assert look.update(t + 5.0, np.array([1.0, 0.0]), 0.0, target) is None  # 1.0 m only
    assert look.update(t + 5.0, np.array([1.6, 0.0]), 0.0, target) is not None
    assert look.stats.looks == 2


def test_look_yields_to_avoidance_and_gives_up_after_max_time() -> None:
    target = left_room_target()
    look = LookBehaviour(LookParams(max_look_s=0.5))
    assert look.update(0.0, np.zeros(2), 0.0, target, busy=True) is None
    assert look.stats.looks == 0
    # a robot that cannot turn: the look is abandoned after max_look_s
    for i in range(40):
        tw = look.update(i / 30, np.zeros(2), 0.0, target)
        if tw is None:
            break
    assert look.stats.abandoned == 1 and not look.active


# --------------------------------------------------------------------------- growth

def test_phantoms_behind_the_robot_do_not_spread() -> None:
    shape = (40, 200)  # 10 m x 2 m corridor, all free
    occ = np.zeros(shape, bool)
    params = AnticipationParams(walker_radius_m=0.0, behind_m=0.3)
    seen = cells_in(shape, (4.0, 0.0, 6.0, 2.0))  # a 2 m stretch seen around the robot
    robot, heading = np.array([5.0, 1.0]), np.array([1.0, 0.0])
    fronts = {}
    for rule in (False, True):
        ph = PhantomWalkers(shape, RES, params, origin_m=(0.0, 0.0))
        ph.update(0.0, seen, occ)
        ph.update(0.2, np.zeros(shape, bool), occ,
                  (robot, heading) if rule else None)  # 0.3 m of growth
        clear_cols = np.flatnonzero(~ph.P.any(axis=0))
        fronts[rule] = (clear_cols[0] * RES, (clear_cols[-1] + 1) * RES)
    # without the rule both edges close in by 0.3 m; with it only the one ahead
    assert fronts[False] == pytest.approx((4.3, 5.7), abs=1e-9)
    assert fronts[True] == pytest.approx((4.0, 5.7), abs=1e-9)


def test_floor_seen_beyond_the_blind_range_clears_it() -> None:
    shape = (80, 80)
    bearings = np.linspace(-HFOV / 2, HFOV / 2, 100)
    no_return = np.full(100, np.nan)
    kw = dict(range_min_m=0.8, range_max_m=1.5, hfov_rad=HFOV)
    near = cells_in(shape, (2.1, 1.95, 2.5, 2.05))  # straight ahead, within 0.5 m
    m0 = visible_free_mask(shape, RES, (0, 0), (2.0, 2.0), 0.0, bearings, no_return, **kw)
    m1 = visible_free_mask(shape, RES, (0, 0), (2.0, 2.0), 0.0, bearings, no_return,
                           blind_clear=np.ones(100, bool), **kw)
    assert not (m0 & near).any()  # no return, no floor: the blind range is unknown
    assert (m1 & near).sum() == near.sum()  # the floor was seen through it
    with pytest.raises(ValueError, match="blind_clear"):
        visible_free_mask(shape, RES, (0, 0), (2.0, 2.0), 0.0, bearings, no_return,
                          blind_clear=np.ones(3, bool), **kw)


# --------------------------------------------------------------- openings, passes, pairs

def test_hidden_from_is_the_straight_line_crossing_an_obstacle() -> None:
    from apfnav.nav.looking import hidden_from
    shape = (100, 160)
    grid = GridMap(np.zeros(shape, bool), RES)
    wall = cells_in(shape, (3.0, 0.0, 3.05, 3.0))  # one cell thick, x = 3.0, y 0-3 m
    view = np.array([2.0, 1.0])
    pts = np.array([[4.0, 1.0],    # straight across the wall
                    [3.2, 4.0],    # over its top end: the line is at y = 3.5 at x = 3
                    [2.5, 2.5],    # on the same side
                    [3.8, 2.9]])   # across, near its end: crosses x = 3 at y = 2.05
    np.testing.assert_array_equal(hidden_from(pts, view, wall, grid), [True, False, False,
                                                                       True])
    # a diagonal wall one cell thick blocks the line that would slip between its cells
    rr, cc = np.mgrid[0:shape[0], 0:shape[1]]
    diag = (rr + cc == 100)
    a = grid.cell_to_world(np.array([[55, 40]])).reshape(2)  # col 55, row 40: r + c < 100
    b = grid.cell_to_world(np.array([[61, 44]])).reshape(2)  # r + c > 100
    assert hidden_from(a[None], b, diag, grid)[0]


def room_wall() -> tuple[np.ndarray, np.ndarray]:
    """A room's back wall (y 3.4-3.6 m, x 0-8 m) and the unseen strip in front of it
    (y 2.6-3.4 m): open floor in plain line of sight of a path along y = 1.8 m."""
    shape = (100, 160)
    return cells_in(shape, (0.0, 3.4, 8.0, 3.6)), cells_in(shape, (0.0, 2.6, 8.0, 3.35))


def test_unseen_floor_in_line_of_sight_is_no_opening() -> None:
    occ, P = room_wall()
    grid = GridMap(np.zeros(P.shape, bool), RES)
    robot, path = np.array([2.0, 1.8]), straight_path(2.0, 1.8, 4.0)
    # near a mapped obstacle, out of view, in reach: the rule without the openings test
    # asks for a look ...
    t = find_look_target(path, P, grid, robot, 0.0, HFOV, R, LookParams(occluded_only=False),
                         obstacles=occ)
    assert t is not None
    # ... but a walker there would be in plain sight of the path: no opening, no look
    assert find_look_target(path, P, grid, robot, 0.0, HFOV, R, LookParams(occluded_only=True),
                            obstacles=occ) is None


def test_a_door_is_still_an_opening_and_its_target_is_in_the_doorway() -> None:
    occ, P = corridor((3.0, 3.9))
    grid = GridMap(np.zeros(P.shape, bool), RES)
    robot, path = np.array([2.0, 2.6]), straight_path(2.0, 2.6, 4.0)
    t_all = find_look_target(path, P, grid, robot, 0.0, HFOV, R,
                             LookParams(occluded_only=False), obstacles=occ)
    t = find_look_target(path, P, grid, robot, 0.0, HFOV, R, LookParams(occluded_only=True),
                         obstacles=occ)
    assert t is not None and t_all is not None
    # the room beside the door is hidden from the corridor by the jambs: the first
    # threatened sample is the same or a later one, the target still in the doorway
    assert t.arc_m >= t_all.arc_m - 1e-9
    assert 3.0 - RES <= t.point_m[0] <= 3.9 + RES and t.point_m[1] >= 3.2


def test_an_opening_is_not_looked_at_again_while_the_robot_is_passing_it() -> None:
    p = LookParams(min_travel_m=0.0, min_interval_s=0.0, fresh_s=2.0, pass_radius_m=3.0,
                   pass_s=30.0, pair_s=0.0)
    target = left_room_target(p)
    assert target is not None
    look = LookBehaviour(p)
    _, _, t = drive(look, target, 0.0, 0.0)
    assert look.stats.looks == 1
    tx, ty = target.point_m
    # past fresh_s, but still within pass_radius_m of the point: the same pass
    assert look.update(t + 10.0, np.array([tx + 2.9, ty]), 0.0, target) is None
    # once the robot has been farther than pass_radius_m, fresh_s alone applies again
    assert look.update(t + 11.0, np.array([tx + 3.1, ty]), 0.0, None) is None  # leaves
    assert look.update(t + 12.0, np.array([tx + 1.0, ty]), 0.0, target) is not None
    assert look.stats.looks == 2
    # the pass freshness lasts pass_s at most
    look2 = LookBehaviour(p)
    _, _, t2 = drive(look2, target, 0.0, 0.0)
    assert look2.update(t2 + 29.0, np.zeros(2), 0.0, target) is None
    assert look2.update(t2 + 31.0, np.zeros(2), 0.0, target) is not None


def test_both_sides_are_looked_at_in_one_stop() -> None:
    p = LookParams(min_travel_m=1.5, min_interval_s=1.0, pair_s=0.25)
    grid = GridMap(np.zeros((100, 90), bool), RES, origin_m=(-1.0, -3.0))
    path = straight_path(0.0, 0.0, 4.0)
    left = find_look_target(path, np.pad(np.ones((10, 10), bool), ((20, 70), (20, 60))),
                            grid, np.zeros(2), 0.0, HFOV, R, p)
    right = find_look_target(path, np.pad(np.ones((10, 10), bool), ((50, 40), (20, 60))),
                             grid, np.zeros(2), 0.0, HFOV, R, p)
    assert left is not None and right is not None
    assert left.bearing_rad > 0 > right.bearing_rad
    look = LookBehaviour(p)
    tw, yaw, t = drive(look, left, 0.0, 0.0)
    assert look.stats.looks == 1
    # right after the left look: the right side at once, though the robot has not moved
    tw2, yaw2, t2 = drive(look, right, t, yaw)
    assert tw2 and all(w < 0 for _, w in tw2 if w != 0.0)
    assert abs(yaw2 - right.bearing_rad) <= math.radians(p.aligned_deg) + 1e-9
    assert (look.stats.looks, look.stats.pairs) == (2, 1)
    # at most one follow-up per look: a third target at once is gated again
    other = find_look_target(path, np.pad(np.ones((10, 10), bool), ((20, 70), (70, 10))),
                             grid, np.zeros(2), yaw2, HFOV, R, p)
    assert other is not None
    assert look.update(t2, np.zeros(2), yaw2, other) is None
    # and a target that comes later than pair_s waits for the gates
    look3 = LookBehaviour(p)
    _, yaw3, t3 = drive(look3, left, 0.0, 0.0)
    assert look3.update(t3 + 0.5, np.zeros(2), yaw3, right) is None
