"""Flank looks: turn the camera to open unseen floor from which a walker could reach the path.

A 57 degree camera never sees a walker on a constant-bearing collision course
from 50-90 degrees off the heading: the bearing does not change, so the walker
stays outside the view until contact. The door-and-corner looks of
:mod:`apfnav.nav.looking` only target unseen space next to mapped obstacles; this
rule covers the open floor beside the path.

**Hazard** (:func:`find_flank_target`). Let ``D`` be the disc of radius ``R``
(robot + walker radius) swept by the path over its first ``ahead_m`` of arc.
A cell of the phantom set ``P`` (:mod:`apfnav.nav.anticipation`) is a hazard
when

* its *geodesic* distance to ``D`` through cells that are not occupied is at
  most ``reach_m``: a walker there reaches the path within ``reach_m / v_h``
  seconds (about 1.3 s at 2.0 m and 1.5 m/s). The distance is the octagonal
  metric of alternating 4- and 8-neighbour grid steps (up to 11 % below the
  Euclidean one, the conservative side, and never more than a cell above),
  so unseen rooms behind a wall are as far as their door, not as the wall's
  thickness;
* it lies on open floor, at least ``open_m`` from every mapped obstacle (unseen
  space near walls, doors and furniture is the door looks' rule; without the
  cut, the slivers between a corridor's walls and the view's edges call for a
  look every metre),
* it lies at least ``deep_m`` inside ``P`` (room for a walker), outside the
  camera's view (``|bearing| > hfov / 2 - fov_margin``), farther than
  ``ignore_m`` from the robot and not more than ``behind_m`` behind it along
  its direction of travel.

The look is aimed where the view would hold most of the near hazard: of the
bearings every 5 degrees, the one whose view (``hfov / 2 - fov_margin`` either
side) holds the largest sum of ``1 / (0.2 m + d)`` over hazard cells, ``d`` the
cell's geodesic distance to ``D``. With ``aim="cover"`` the look turns to that
bearing; with ``aim="edge"`` (the default) only far enough to bring the nearest
hazard cell of that view ``edge_in_deg`` inside the view's edge (smaller turns:
less time and less odometry drift per look). The target point lies on the aim
bearing at the range of the nearest hazard cell in that view, and ``arc_m`` is
the arc of the path sample nearest to that cell. The session runs the
same stop-turn-hold state machine as the door looks
(:class:`apfnav.nav.looking.LookBehaviour`) with its own, shorter freshness:
after a look clears the flank, ``P`` only grows back from what is still unseen
(shadows behind obstacles and people, space behind the robot does not spread),
so in an open room a survey at the start and a look at each standing person
the path passes are what the rule asks for. With ``drive_m_s > 0`` the robot
keeps rolling during a flank look, at ``drive_m_s cos(e)`` with ``e`` the angle
between its heading and the direction of travel (0 beyond 90 degrees): it moves
where the camera looks.

Pure NumPy / SciPy; cells follow :mod:`apfnav.nav.grid`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from apfnav.nav.anticipation import polyline_samples, samples_window
from apfnav.nav.grid import GridMap, world_to_cell
from apfnav.nav.looking import LookParams, LookTarget
from apfnav.robot.odometry import wrap_angle
from scipy.ndimage import distance_transform_edt

AIMS = ("cover", "edge")
"""Where a flank look turns the camera (:attr:`FlankParams.aim`)."""


@dataclass(frozen=True)
class FlankParams:
    """Parameters of the flank looks (m, s, deg). See the module docstring.

    ``fresh_s``, ``fresh_radius_m``, ``min_interval_s`` and ``min_travel_m`` are the
    gates of the look state machine that runs the flank looks
    (:meth:`look_params`).
    """

    reach_m: float = 2.0
    ahead_m: float = 1.5
    deep_m: float = 0.25
    open_m: float = 1.0
    fov_margin_deg: float = 5.0
    behind_m: float = 0.0
    fresh_s: float = 2.0
    fresh_radius_m: float = 1.0
    min_interval_s: float = 1.0
    min_travel_m: float = 0.3
    drive_m_s: float = 0.25
    """Speed kept along the heading during a flank look (0: stop and turn)."""
    aim: str = "edge"
    """``cover``: turn to the bearing whose view holds most near hazard; ``edge``: the
    smallest turn that brings the nearest hazard of that side ``edge_in_deg`` inside
    the view."""
    edge_in_deg: float = 10.0

    def __post_init__(self) -> None:
        for name in ("reach_m", "ahead_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.aim not in AIMS:
            raise ValueError(f"aim must be one of {AIMS}, got {self.aim!r}")
        for name in ("deep_m", "open_m", "fov_margin_deg", "behind_m", "fresh_s", "fresh_radius_m",
                     "min_interval_s", "min_travel_m", "drive_m_s", "edge_in_deg"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")

    def look_params(self, base: LookParams) -> LookParams:
        """``base`` (the door looks' turn rate, hold and limits) with this rule's gates."""
        import dataclasses
        return dataclasses.replace(base, fresh_s=self.fresh_s,
                                   fresh_radius_m=self.fresh_radius_m,
                                   min_interval_s=self.min_interval_s,
                                   min_travel_m=self.min_travel_m,
                                   pass_radius_m=0.0, pair_s=0.0)


def geodesic_distance(sources: np.ndarray, passable: np.ndarray, resolution_m: float,
                      max_m: float) -> np.ndarray:
    """(rows, cols) float: grid-geodesic distance (m) from ``sources`` through ``passable``.

    Alternating 4- and 8-neighbour unit steps (the octagonal metric: in open space
    at least 0.89 times the Euclidean distance and at most one cell more than it),
    each of ``resolution_m``;
    ``inf`` beyond ``max_m`` or where unreachable. Sources count as distance 0
    whether passable or not; the front only moves through passable cells.
    """
    src = np.asarray(sources, bool)
    ok = np.asarray(passable, bool)
    dist = np.full(src.shape, np.inf)
    dist[src] = 0.0
    front = src.copy()
    reached = src.copy()
    n = int(math.floor(max_m / resolution_m + 1e-9))
    for k in range(1, n + 1):
        g = front.copy()
        g[1:] |= front[:-1]
        g[:-1] |= front[1:]
        g[:, 1:] |= front[:, :-1]
        g[:, :-1] |= front[:, 1:]
        if k % 2 == 0:  # every other step also takes the diagonals
            g[1:, 1:] |= front[:-1, :-1]
            g[1:, :-1] |= front[:-1, 1:]
            g[:-1, 1:] |= front[1:, :-1]
            g[:-1, :-1] |= front[1:, 1:]
        new = g & ok & ~reached
        if not new.any():
            break
        dist[new] = k * resolution_m
        reached |= new
        front = new
    return dist


def find_flank_target(path_ahead_xy: np.ndarray, P: np.ndarray, grid: GridMap,
                      robot_xy: np.ndarray, yaw_rad: float, hfov_rad: float, R_m: float,
                      ignore_m: float, params: FlankParams | None = None, *,
                      obstacles: np.ndarray | None = None,
                      travel_dir: np.ndarray | None = None) -> LookTarget | None:
    """The flank hazard nearest to the path ahead (module docstring), or ``None``.

    Parameters
    ----------
    path_ahead_xy: (K, 2) world polyline from the robot onward (m).
    P: (rows, cols) bool phantom cells.
    grid: geometry of ``P``.
    robot_xy, yaw_rad: the robot's position (m) and heading (rad).
    hfov_rad: the camera's horizontal field of view.
    R_m: robot radius + walker radius (m).
    ignore_m: phantom cells this close to the robot are not targets (m).
    obstacles: optional (rows, cols) bool occupancy: the geodesic distance does not
        pass through it.
    travel_dir: optional (2,) direction of travel (``behind_m`` rule).
    """
    p = params or FlankParams()
    path = np.asarray(path_ahead_xy, float).reshape(-1, 2)
    Pm = np.asarray(P, bool)
    if len(path) < 2 or not Pm.any():
        return None
    res = grid.resolution_m
    arc, samples = polyline_samples(path, res, p.ahead_m)
    k = int(math.ceil(p.deep_m / res)) + 1
    win = samples_window(samples, grid, R_m + p.reach_m + res + k * res)
    if win is None:
        return None
    r0, r1, c0, c1 = win
    sub = Pm[r0:r1, c0:c1]
    if not sub.any():
        return None
    passable = (np.ones(sub.shape, bool) if obstacles is None
                else ~np.asarray(obstacles, bool)[r0:r1, c0:c1])
    # geodesic distance from the samples; the disc D is what lies within R of them
    cl = world_to_cell(samples, grid.rows, res, grid.origin_m) - np.array([c0, r0])
    src = np.zeros(sub.shape, bool)
    inside = ((cl[:, 0] >= 0) & (cl[:, 0] < sub.shape[1]) & (cl[:, 1] >= 0)
              & (cl[:, 1] < sub.shape[0]))
    src[cl[inside, 1], cl[inside, 0]] = True
    dist = geodesic_distance(src, passable | src, res, R_m + p.reach_m)
    hazard = sub & np.isfinite(dist)
    if p.deep_m > 0 and hazard.any():
        # at least deep_m inside P; the window border counts as inside (conservative)
        padded = np.pad(sub, k, mode="edge")
        deep = distance_transform_edt(padded)[k:-k, k:-k] * res >= p.deep_m
        hazard &= deep
    if p.open_m > 0 and obstacles is not None and hazard.any():
        occ = np.asarray(obstacles, bool)
        m = int(math.ceil(p.open_m / res)) + 1
        R0, R1 = max(r0 - m, 0), min(r1 + m, grid.rows)
        C0, C1 = max(c0 - m, 0), min(c1 + m, grid.cols)
        big = occ[R0:R1, C0:C1]
        if big.any():
            clear = distance_transform_edt(~big)[r0 - R0:r1 - R0, c0 - C0:c1 - C0] * res
            hazard &= clear >= p.open_m
    if not hazard.any():
        return None
    rr, cc = np.nonzero(hazard)
    xy = grid.cell_to_world(np.stack([cc + c0, rr + r0], axis=1))
    dgeo = np.maximum(dist[rr, cc] - R_m, 0.0)
    d = xy - np.asarray(robot_xy, float)
    drob = np.hypot(d[:, 0], d[:, 1])
    rel = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - yaw_rad)
    half = hfov_rad / 2.0 - math.radians(p.fov_margin_deg)
    keep = (np.abs(rel) > half) & (drob > ignore_m)
    if travel_dir is not None:
        t = np.asarray(travel_dir, float)
        n = float(np.hypot(*t))
        if n > 0:
            keep &= (d @ (t / n)) >= -p.behind_m
    if not keep.any():
        return None
    xy, dgeo, rel = xy[keep], dgeo[keep], rel[keep]
    # aim where the view would hold most of the near hazard: weight 1 / (0.2 m + d),
    # summed in 5-degree bins of relative bearing, then over each candidate's view
    step = math.radians(5.0)
    nb = 72
    b = np.floor((rel + math.pi) / step).astype(np.int64) % nb
    wsum = np.bincount(b, weights=1.0 / (0.2 + dgeo), minlength=nb)
    centres = -math.pi + step * (np.arange(nb) + 0.5)
    cover = np.abs(wrap_angle(centres[None, :] - centres[:, None])) <= half
    best = int(np.argmax(cover @ wsum))
    aim_rel = float(centres[best])
    sel = np.abs(wrap_angle(rel - aim_rel)) <= half + step / 2
    j = int(np.argmin(np.where(sel, dgeo, np.inf)))
    if p.aim == "edge":
        # the smallest turn that puts cell j edge_in_deg inside the view's edge
        inside = max(hfov_rad / 2.0 - math.radians(p.edge_in_deg), 0.0)
        rj = float(rel[j])
        aim_rel = rj - math.copysign(min(inside, abs(rj)), rj)
    aim = yaw_rad + aim_rel
    rng = float(drob[keep][j])
    # the target point on the aim bearing, at the range of the nearest hazard in view
    point = (float(robot_xy[0] + rng * math.cos(aim)), float(robot_xy[1] + rng * math.sin(aim)))
    i = int(np.argmin(np.hypot(*(samples - xy[j]).T)))
    return LookTarget(point, float(arc[i]), float(wrap_angle(aim)))
