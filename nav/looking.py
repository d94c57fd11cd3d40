"""Look before crossing: turn the camera to unseen space that borders the path ahead.

A 57 degree camera sees nothing of its flanks. Where unseen space (the phantom
set ``P`` of :mod:`apfnav.nav.anticipation`) comes within ``reach_m`` of the path
ahead -- a doorway, a corner, the open side of a room -- a walker could step onto
the path from there before the camera would see it. A careful driver looks
first. :class:`LookBehaviour` does that:

1. **Hazard** (:func:`find_look_target`): among the path samples within
   ``ahead_m`` of the robot (arc length), the first one whose disc of radius
   ``R + reach_m`` (``R`` = robot + walker radius) holds a ``P`` cell that lies
   *outside* the camera's current field of view (``|bearing| > hfov / 2 -
   fov_margin``) and farther than ``ignore_m`` from the robot. The target is the
   nearest such cell to that sample. Cells in view that are still in ``P``
   (shadows behind obstacles) are left to the occlusion speed limit: turning
   does not show them. Only cells within ``edge_m`` of a mapped obstacle count
   (``obstacles``: the door jambs, corners and furniture edges walkers step out
   from; open floor at the flanks would call for a look every metre), and none
   more than ``behind_m`` behind the robot along its direction of travel.
   With ``obstacles`` the reach is **geodesic**: a walker in the cell must be able
   to get onto the path sample's disc within ``R + reach_m`` of travel around the
   mapped obstacles (grown by one cell, so a diagonal one-cell wall does not leak).
   Unseen space behind a continuous wall -- a room beside a corridor wall, seen
   only through the wall -- is then no hazard: nobody can emerge from it there;
   the cells inside a doorway or an opening, around a wall end or corner and
   beside furniture are. The target is the hazard cell the walker would come
   from (the first to reach the sample along that geodesic).
   **Openings only** (``occluded_only``, with ``obstacles``): only hazard cells
   within ``opening_m`` (through ``P``) of unseen space *hidden* from the robot --
   the straight line from the robot to the cell crosses a mapped obstacle -- make a
   path sample a hazard (the target is then still the first-arriving hazard cell):
   the hidden space behind a door jamb, a wall end, a corner or furniture, and the
   mouth in front of it. A walker there would not be seen until it stepped out, and
   a look shows the mouth it would step out of. Unseen floor in
   plain line of sight of the robot (the far side of the room it is in, the open
   floor beside it) is no opening: the robot sees it as its heading comes round, and
   the flank looks (:mod:`apfnav.nav.flank`, off by default) are the rule for open
   floor. So a path that runs along walls with no opening draws no look, nor does a
   room's interior on the way to its goal.
2. **Look**: stop (``v = 0``) and turn on the spot towards the target at
   ``omega_rad_s`` until the bearing error is below ``aligned_deg``, hold still
   for ``hold_s`` (so at least one depth frame clears what it sees), then hand
   control back. A look is abandoned after ``max_look_s``.
3. **Freshness**: a look at a point makes every hazard within ``fresh_radius_m``
   of it "looked at" for ``fresh_s``, so the robot does not look at the same
   doorway over and over while ``P`` grows back from a room it cannot see into;
   looks start at most every ``min_interval_s`` and ``min_travel_m`` of travel,
   only at unseen space at least ``deep_m`` inside ``P`` (room for a walker, not
   a sliver beside a wall), and never while ``busy`` (avoidance is handling a
   seen walker, or the session has a track that is not judged static --
   tentative, young or moving -- within ``busy_track_m``: the camera stays on it).
   **Once per pass** (``pass_radius_m`` > 0): a looked-at point also stays looked
   at, for up to ``pass_s``, until the robot has once been farther than
   ``pass_radius_m`` from it -- the opening is not looked at again while the robot
   is still passing it, however long that takes (``fresh_s`` alone let the door
   draw a second look when the pass took longer than ``fresh_s``).
4. **Both sides in one stop** (``pair_s`` > 0; off by default, it added looks
   rather than merging them): a new target that appears within
   ``pair_s`` of the end of a finished look (the other side of a corridor crossing,
   the second jamb of a door, now the first side is seen) is looked at at once,
   without the ``min_interval_s`` and ``min_travel_m`` gates: one stop and one turn
   from one side to the other, instead of a second stop a little later, in the
   crossing, and a turn back to the path between them. At most one such follow-up
   per look.
5. **Not in a lane** (``lane_hold``, on by default): no look starts, and a running
   one is dropped, while the robot's disc (robot + walker radius) touches a lane
   the predictor has learned walkers use (:func:`apfnav.nav.anticipation.disc_on_lane`;
   the session applies it through ``busy``). Standing still to turn inside a
   walker's lane, with the camera turned away from where the walker comes from, is
   waiting in its lane: the robot drives on out of the lane (at the occlusion
   speed limit) and looks from outside it.

The rule is a heuristic, not a guarantee: a walker at top speed from deep inside
an unseen room can still reach the path while the robot crosses the doorway.
What it buys is that a walker approaching a doorway or a blind flank is seen,
tracked and predicted before the robot is on its line. Pure NumPy / SciPy; the
grid follows :mod:`apfnav.nav.grid`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from apfnav.nav.anticipation import polyline_samples, samples_window
from apfnav.nav.costmap import dilate
from apfnav.nav.grid import GridMap
from apfnav.robot.odometry import wrap_angle
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class LookParams:
    """Parameters of :class:`LookBehaviour` (m, s, deg). See the module docstring."""

    reach_m: float = 1.2
    ahead_m: float = 1.5
    fov_margin_deg: float = 5.0
    aligned_deg: float = 8.0
    omega_rad_s: float = 1.2
    hold_s: float = 0.35
    max_look_s: float = 4.0
    fresh_s: float = 6.0
    fresh_radius_m: float = 1.0
    min_interval_s: float = 1.0
    ignore_m: float = 0.6
    behind_m: float = 0.3
    edge_m: float = 0.5
    deep_m: float = 0.25
    min_travel_m: float = 1.5
    busy_track_m: float = 6.0
    occluded_only: bool = False
    opening_m: float = 0.5
    pass_radius_m: float = 3.0
    pass_s: float = 30.0
    pair_s: float = 0.0
    lane_hold: bool = True

    def __post_init__(self) -> None:
        for name in ("reach_m", "ahead_m", "omega_rad_s", "max_look_s", "aligned_deg"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("fov_margin_deg", "hold_s", "fresh_s", "fresh_radius_m",
                     "min_interval_s", "ignore_m", "behind_m", "edge_m", "deep_m",
                     "min_travel_m", "busy_track_m", "pass_radius_m", "pass_s", "pair_s",
                     "opening_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class LookTarget:
    """A hazard: the unseen cell ``point_m`` near the path sample at arc ``arc_m``."""

    point_m: tuple[float, float]
    arc_m: float
    bearing_rad: float
    """World bearing from the robot to ``point_m``."""


def find_look_target(path_ahead_xy: np.ndarray, P: np.ndarray, grid: GridMap,
                     robot_xy: np.ndarray, yaw_rad: float, hfov_rad: float, R_m: float,
                     params: LookParams | None = None, *,
                     obstacles: np.ndarray | None = None,
                     travel_dir: np.ndarray | None = None) -> LookTarget | None:
    """The first hazard along the path ahead (module docstring, rule 1), or ``None``.

    Parameters
    ----------
    path_ahead_xy: (K, 2) world polyline from the robot onward (m).
    P: (rows, cols) bool phantom cells.
    grid: geometry of ``P``.
    robot_xy, yaw_rad: the robot's position (m) and heading (rad); the camera looks
        along the heading.
    hfov_rad: the camera's horizontal field of view.
    R_m: robot radius + walker radius (m).
    obstacles: optional (rows, cols) bool occupancy (the session passes the costmap's
        occupied cells): only ``P`` cells within ``edge_m`` of one can be targets -- door
        jambs, corners, furniture, the edges unseen walkers step out from.
    travel_dir: optional (2,) direction of travel: cells more than ``behind_m``
        behind the robot along it are not targets.
    """
    p = params or LookParams()
    path = np.asarray(path_ahead_xy, float).reshape(-1, 2)
    Pm = np.asarray(P, bool)
    if len(path) < 2 or not Pm.any():
        return None
    res = grid.resolution_m
    arc, samples = polyline_samples(path, res, p.ahead_m)
    reach = R_m + p.reach_m
    win = samples_window(samples, grid, reach + res)
    if win is None:
        return None
    r0, r1, c0, c1 = win
    # the deep and edge rules look this much beyond the window: computed on the grown
    # window they give, inside it, what they give on the whole grid
    k = int(math.ceil(max(p.deep_m, p.edge_m) / res)) + 1
    R0, R1 = max(r0 - k, 0), min(r1 + k, grid.rows)
    C0, C1 = max(c0 - k, 0), min(c1 + k, grid.cols)
    inner = (slice(r0 - R0, r1 - R0), slice(c0 - C0, c1 - C0))
    hazard = Pm[R0:R1, C0:C1]
    if p.deep_m > 0:
        # only unseen space wide enough to hide a walker: at least deep_m inside P
        if (~hazard).any():
            deep = distance_transform_edt(hazard) * res >= p.deep_m
        elif (~Pm).any():  # the nearest cell outside P is beyond the grown window
            deep = np.ones_like(hazard)
        else:  # no cell outside P at all: what the whole-grid transform answers
            deep = (distance_transform_edt(Pm) * res >= p.deep_m)[R0:R1, C0:C1]
        hazard = hazard & deep
    occ = None
    if obstacles is not None:
        occ = np.asarray(obstacles, bool)[R0:R1, C0:C1]
        hazard = hazard & dilate(occ, p.edge_m / res)
    rr, cc = np.nonzero(hazard[inner])
    xy = grid.cell_to_world(np.stack([cc + c0, rr + r0], axis=1))
    if len(xy) == 0:
        return None
    d = xy - np.asarray(robot_xy, float)
    dist = np.hypot(d[:, 0], d[:, 1])
    bearing = np.arctan2(d[:, 1], d[:, 0])
    out_of_view = np.abs(wrap_angle(bearing - yaw_rad)) > (
        hfov_rad / 2.0 - math.radians(p.fov_margin_deg))
    keep = out_of_view & (dist > p.ignore_m)
    if travel_dir is not None:
        t = np.asarray(travel_dir, float)
        n = float(np.hypot(*t))
        if n > 0:
            keep &= (d @ (t / n)) >= -p.behind_m
    if not keep.any():
        return None
    xy, bearing = xy[keep], bearing[keep]
    if occ is not None:
        hidden = None
        if p.occluded_only:
            hidden = _near_hidden(Pm[R0:R1, C0:C1], occ, grid, (R0, C0), robot_xy,
                                  p.opening_m)[rr[keep] + (r0 - R0), cc[keep] + (c0 - C0)]
            if not hidden.any():
                return None
        return _geodesic_target(samples, arc, xy, bearing, rr[keep] + (r0 - R0),
                                cc[keep] + (c0 - C0), occ, grid, (R0, C0), reach,
                                sources=hidden)
    tree = cKDTree(xy)
    dd, idx = tree.query(samples, k=1, distance_upper_bound=reach + 1e-9)
    hit = np.isfinite(dd)
    if not hit.any():
        return None
    i = int(np.argmax(hit))
    j = int(idx[i])
    return LookTarget((float(xy[j, 0]), float(xy[j, 1])), float(arc[i]), float(bearing[j]))


def _geodesic_target(samples: np.ndarray, arc: np.ndarray, xy: np.ndarray,
                     bearing: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                     occ: np.ndarray, grid: GridMap, corner: tuple[int, int],
                     reach_m: float, *, sources: np.ndarray | None = None
                     ) -> LookTarget | None:
    """Rule 1 with the geodesic reach (module docstring).

    The hazard cells ``xy`` (K, 2) (at ``rows``, ``cols`` of the window ``occ``, whose
    top-left cell is ``corner`` = (row, col) of the grid) spread over the free cells
    of the window (not ``occ`` grown by one cell, 4-neighbourhood) one cell per step,
    alternating the 8- and the 4-neighbourhood (an octagonal metric, within about
    8 % of the Euclidean one), for ``floor(reach_m / res)`` steps. The first path
    sample they reach is the hazard; spreading back from it the same way, the target
    is the hazard cell it reaches first (the walker's way out; ties: the nearest)
    among those also within ``reach_m`` of it in a straight line. ``sources`` (K,)
    bool: only these cells make a sample a hazard (the hidden ones, module docstring,
    "openings only"); the target is still chosen among all of them.
    """
    res = grid.resolution_m
    free = ~dilate(occ, 1.0)
    src = np.zeros(occ.shape, bool)
    src[rows, cols] = True
    free |= src
    if sources is not None:
        src = np.zeros(occ.shape, bool)
        src[rows[sources], cols[sources]] = True
    n = int(math.floor(reach_m / res + 1e-9))
    cells = grid.world_to_cell(samples)
    sr, sc = cells[:, 1] - corner[0], cells[:, 0] - corner[1]
    inside = np.flatnonzero((sr >= 0) & (sr < occ.shape[0]) & (sc >= 0) & (sc < occ.shape[1]))
    reached = _spread(src, free, n)
    hit = inside[reached[sr[inside], sc[inside]]]
    for i in hit:  # the first sample reached by a cell also in straight-line reach
        seed = np.zeros(occ.shape, bool)
        seed[sr[i], sc[i]] = True
        steps = _spread(seed, free, n, arrival=True)[rows, cols]
        d = np.hypot(xy[:, 0] - samples[i, 0], xy[:, 1] - samples[i, 1])
        ok = np.flatnonzero((steps >= 0) & (d <= reach_m + 1e-9))
        if len(ok):
            j = int(ok[np.lexsort((d[ok], steps[ok]))[0]])
            return LookTarget((float(xy[j, 0]), float(xy[j, 1])), float(arc[i]),
                              float(bearing[j]))
    return None


def _near_hidden(P: np.ndarray, occ: np.ndarray, grid: GridMap, corner: tuple[int, int],
                 robot_xy: np.ndarray, opening_m: float) -> np.ndarray:
    """(rows, cols) bool on the window: the ``P`` cells hidden from the robot
    (:func:`hidden_from`) grown through ``P`` by ``opening_m`` -- the unseen space
    behind the mapped obstacles and the mouth in front of it (module docstring,
    "openings only")."""
    pr, pc = np.nonzero(P)
    hid = np.zeros(P.shape, bool)
    if len(pr) == 0:
        return hid
    xy = grid.cell_to_world(np.stack([pc + corner[1], pr + corner[0]], axis=1))
    hid[pr, pc] = hidden_from(xy, np.asarray(robot_xy, float), occ, grid, corner)
    n = int(math.floor(opening_m / grid.resolution_m + 1e-9))
    return _spread(hid, P, n) if n > 0 and hid.any() else hid


def hidden_from(points_xy: np.ndarray, view_xy: np.ndarray, occ: np.ndarray, grid: GridMap,
                corner: tuple[int, int] = (0, 0), bin_deg: float = 0.25) -> np.ndarray:
    """(K,) bool: each of ``points_xy`` (K, 2, m) is hidden from ``view_xy`` (2,) by an
    occupied cell of ``occ`` (a window of ``grid`` whose top-left cell is ``corner`` =
    (row, col); cells outside it count as free).

    A polar shadow test, one pass over the cells: each occupied cell, taken as its
    circumscribed disc (radius ``resolution / sqrt 2``, so diagonal neighbours leave no
    gap), covers the bearings ``theta +- asin(r / d)`` seen from ``view_xy`` (``d``: its
    centre's distance), in bins of ``bin_deg``; a point is hidden when an occupied cell
    covering its bearing bin is nearer than it by more than half a cell (a point beside
    a wall, not behind it, is not). Cost O(cells + covered bins).
    """
    a = np.asarray(points_xy, float).reshape(-1, 2)
    b = np.asarray(view_xy, float).reshape(2)
    out = np.zeros(len(a), bool)
    orr, occ_c = np.nonzero(np.asarray(occ, bool))
    if len(a) == 0 or len(orr) == 0:
        return out
    res = grid.resolution_m
    oxy = grid.cell_to_world(np.stack([occ_c + corner[1], orr + corner[0]], axis=1)) - b
    od = np.hypot(oxy[:, 0], oxy[:, 1])
    rad = res / math.sqrt(2.0)
    ot = np.arctan2(oxy[:, 1], oxy[:, 0])
    half = np.where(od > rad, np.arcsin(np.minimum(rad / np.maximum(od, 1e-12), 1.0)), math.pi)
    nb = int(math.ceil(360.0 / bin_deg))
    w = 2.0 * math.pi / nb
    lo = np.floor((ot - half) / w).astype(np.int64)
    hi = np.floor((ot + half) / w).astype(np.int64)
    n = np.minimum(hi - lo + 1, nb)
    idx = np.repeat(lo, n) + (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n))
    near = np.full(nb, np.inf)
    np.minimum.at(near, idx % nb, np.repeat(od, n))
    pd = a - b
    dist = np.hypot(pd[:, 0], pd[:, 1])
    pb = np.floor(np.arctan2(pd[:, 1], pd[:, 0]) / w).astype(np.int64) % nb
    return dist > near[pb] + 0.5 * res


def _spread(mask: np.ndarray, free: np.ndarray, steps: int, *, arrival: bool = False
            ) -> np.ndarray:
    """``mask`` grown ``steps`` times over ``free`` (geodesic), alternating the 3x3
    square (odd steps, from the first) and the 4-neighbour cross: the reached cells,
    or with ``arrival`` the (rows, cols) int step at which each was reached (-1: not)."""
    out = mask & free
    when = np.where(out, 0, -1) if arrival else None
    for k in range(steps):
        v = out.copy()
        v[1:] |= out[:-1]
        v[:-1] |= out[1:]
        base = v if k % 2 == 0 else out
        h = base.copy()
        h[:, 1:] |= base[:, :-1]
        h[:, :-1] |= base[:, 1:]
        nxt = (h | v) & free
        if np.array_equal(nxt, out):
            break
        if when is not None:
            when[nxt & ~out] = k + 1
        out = nxt
    return when if when is not None else out


@dataclass
class LookStats:
    """Counters for ``summary.json``."""

    looks: int = 0
    """Looks started."""
    abandoned: int = 0
    """Looks that ran out of ``max_look_s``."""
    ticks: int = 0
    """Control ticks spent looking."""
    pairs: int = 0
    """Looks started as the follow-up of a pair (rule 4), included in ``looks``."""
    lane_holds: int = 0
    """Control ticks on which a look was held because the robot stood in a learned
    walker lane (``lane_hold``)."""
    events: list[dict] = field(default_factory=list)
    """One record per look started: ``t_s``, ``point_m``, ``arc_m`` (first 100)."""


@dataclass
class _Look:
    target: LookTarget
    start_s: float
    aligned_s: float | None = None


@dataclass
class LookBehaviour:
    """The look-before-crossing state machine (module docstring, rules 2-3).

    ``update(...)`` returns the twist ``(v_m_s, omega_rad_s)`` while a look runs and
    ``None`` otherwise.
    """

    params: LookParams = field(default_factory=LookParams)
    stats: LookStats = field(default_factory=LookStats)
    _look: _Look | None = None
    _looked: list[list] = field(default_factory=list)
    """[t_s, x_m, y_m, left] of finished looks; ``left``: the robot has since been
    farther than ``pass_radius_m`` from the point (the pass is over)."""
    _last_start_s: float = -math.inf
    _last_xy: np.ndarray | None = None
    _end_s: float = -math.inf
    """When the last look finished aligned (not abandoned, not dropped)."""
    _paired: bool = False
    """The running look, or the last one, is the follow-up of a pair."""

    @property
    def active(self) -> bool:
        return self._look is not None

    def _passing(self, robot_xy: np.ndarray) -> None:
        """Mark the looks whose pass is over (module docstring, rule 3)."""
        r = self.params.pass_radius_m
        for lk in self._looked:
            if not lk[3] and math.hypot(robot_xy[0] - lk[1], robot_xy[1] - lk[2]) > r:
                lk[3] = True

    def _fresh(self, t_s: float, point: tuple[float, float]) -> bool:
        p = self.params

        def live(lk: list) -> bool:
            age = t_s - lk[0]
            return age <= p.fresh_s or (p.pass_radius_m > 0 and not lk[3] and age <= p.pass_s)

        self._looked = [lk for lk in self._looked if live(lk)]
        return any(math.hypot(point[0] - lk[1], point[1] - lk[2]) <= p.fresh_radius_m
                   for lk in self._looked)

    def update(self, t_s: float, robot_xy: np.ndarray, yaw_rad: float,
               target: LookTarget | None, *, busy: bool = False
               ) -> tuple[float, float] | None:
        """Advance one control tick.

        Parameters
        ----------
        t_s: session time (s).
        robot_xy, yaw_rad: believed pose.
        target: this tick's hazard (:func:`find_look_target`), or ``None``.
        busy: avoidance is engaged with a seen walker: no new look starts and a
            running one is dropped.
        """
        p = self.params
        lk = self._look
        if lk is not None and busy:
            self._finish(t_s, abandoned=False)
            self._end_s = -math.inf  # dropped, not finished: nothing to pair with
            return None
        if lk is None:
            self._passing(robot_xy)
            travelled = (math.inf if self._last_xy is None
                         else float(np.hypot(*(np.asarray(robot_xy) - self._last_xy))))
            pair = (p.pair_s > 0 and not self._paired and t_s - self._end_s <= p.pair_s)
            gated = (t_s - self._last_start_s < p.min_interval_s
                     or travelled < p.min_travel_m)
            if (busy or target is None or (gated and not pair)
                    or self._fresh(t_s, target.point_m)):
                return None
            self._paired = pair
            self.stats.pairs += pair
            lk = self._look = _Look(target, t_s)
            self._last_start_s = t_s
            self._last_xy = np.asarray(robot_xy, float).copy()
            self.stats.looks += 1
            if len(self.stats.events) < 100:
                self.stats.events.append({"t_s": round(t_s, 3),
                                          "point_m": [round(c, 3) for c in target.point_m],
                                          "arc_m": round(target.arc_m, 3)})
        self.stats.ticks += 1
        tx, ty = lk.target.point_m
        err = float(wrap_angle(math.atan2(ty - robot_xy[1], tx - robot_xy[0]) - yaw_rad))
        if abs(err) <= math.radians(p.aligned_deg):
            if lk.aligned_s is None:
                lk.aligned_s = t_s
            if t_s - lk.aligned_s >= p.hold_s:
                self._finish(t_s, abandoned=False)
                return None
            return (0.0, 0.0)
        if t_s - lk.start_s > p.max_look_s:
            self._finish(t_s, abandoned=True)
            return None
        lk.aligned_s = None
        # proportional turn, saturated, never below a crawl so it converges
        omega = math.copysign(min(p.omega_rad_s, max(2.0 * abs(err), 0.3)), err)
        return (0.0, omega)

    def _finish(self, t_s: float, *, abandoned: bool) -> None:
        lk = self._look
        if lk is None:
            return
        self._looked.append([t_s, *lk.target.point_m, False])
        if abandoned:
            self.stats.abandoned += 1
        elif lk.aligned_s is not None:
            self._end_s = t_s
        self._look = None
