"""Anticipation: a speed limit that lets the robot stop before any unseen walker.

Phantom walkers
---------------
``P`` (rows, cols) bool holds the cells where the centre of a walker the sensor
has not seen could be. It starts as every cell not statically occupied
(walkers could be anywhere unseen). Each :meth:`PhantomWalkers.update`:

1. **grows** ``P`` at the top human speed ``v_h`` (``walker_speed_m_s``, 1.5 m/s)
   over the elapsed time: ``n = ceil(debt)`` one-cell dilations, ``debt`` the
   accumulated ``v_h dt / res`` minus the cells already grown (so the long-run
   rate is exactly ``v_h`` and a front is never behind the true one). Each
   dilation uses the 3x3 square and is masked by the free cells (geodesic: no
   growth through walls thicker than one cell per step); the square over-reaches
   diagonally by up to sqrt(2), the conservative side.
2. **clears** every cell observed free this frame
   (:func:`apfnav.nav.visibility.visible_free_mask`) and, with
   ``walker_radius_m > 0``, every cell within ``walker_radius_m - res / 2`` of
   one (centre to centre): a walker centred there would have blocked the rays
   through its body, so those cells were seen free only because no one stands
   there.

3. optionally (``behind``), cells more than ``behind_m`` behind the robot along
   its direction of travel stay in ``P`` but do not spread: walkers from behind
   overtake a robot they can see.

With ``walker_fit`` (default) the free cells above are the cells a walker's
*centre* can occupy: farther than ``walker_radius_m - res / 2`` from every
static obstacle cell. ``P`` then does not creep along a wall through the sliver
between the camera's view and the wall, nor through gaps narrower than a
walker; a 0.8 m doorway still lets it through.

This one rule covers occlusion edges (shadows behind obstacles), the blind
flanks of the 57 degree view and the 0.8 m blind range.

Occlusion speed limit
---------------------
Along the path ahead (arc length ``s`` from the robot), ``d`` is the first
``s`` at which the disc of radius ``R = r_robot + r_walker`` around the path
point touches a ``P`` cell (the centre-to-cell-centre distance <= ``R``),
sampled every half cell. ``P`` cells within ``ignore_radius_m`` of the robot
(default ``R + 0.15``, a walker within 0.15 m of the robot's surface) are
ignored: a walker there is already in contact range,
which the safety layer and the walker's own care handle; without the cut the
robot's unseen flanks, which reach its own body, would pin the limit at 0.

The allowed speed is the largest ``v`` whose stopping distance fits in the
free arc: ``v t_r + v^2 / (2 a) <= max(d - margin, 0)``, i.e.

    v_max = a * (-t_r + sqrt(t_r^2 + 2 max(d - margin, 0) / a))

with ``t_r = reaction_s`` and ``a = decel_m_s2``; ``inf`` when nothing is
touched along the given path.

Learned flow (lanes)
--------------------
``flow`` (rows, cols) float is the learned walker flow per cell (e.g. visits of
the Markov chain's global transitions, normalised to [0, 1]). Lane cells are
``flow >= lane.threshold``; where the path disc first touches a lane cell that
is also in ``P`` (a lane nobody can currently see), at ``d_lane``, the stricter
limit ``v_lane = v_max(d_lane, margin + lane.margin_m)`` applies: people are
*expected* to emerge there, so the robot keeps ``lane.margin_m`` more room. The
result is ``min(v_occ, v_lane)`` with its source.

:func:`disc_on_lane` tells whether the robot itself stands in a lane (its disc of
robot + walker radius touches a lane cell): the look stage starts no look there,
since a robot that stops to turn inside a walker's lane is walked into.

Pure NumPy / SciPy; cells follow :mod:`apfnav.nav.grid`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from apfnav.nav.costmap import dilate
from apfnav.nav.grid import GridMap, world_to_cell
from scipy.spatial import cKDTree


def _grow_square(mask: np.ndarray) -> np.ndarray:
    """One binary dilation of a (rows, cols) bool mask by the 3x3 square (separable ORs)."""
    v = mask.copy()
    v[1:] |= mask[:-1]
    v[:-1] |= mask[1:]
    out = v.copy()
    out[:, 1:] |= v[:, :-1]
    out[:, :-1] |= v[:, 1:]
    return out


@dataclass(frozen=True)
class LaneParams:
    """Learned walker lanes (see "Learned flow" in the module docstring).

    threshold: flow at or above which a cell is a lane cell.
    margin_m: extra margin before an unseen lane crossing (m).
    """

    threshold: float = 0.2
    margin_m: float = 0.3

    def __post_init__(self) -> None:
        if not self.margin_m >= 0:
            raise ValueError(f"margin_m must be >= 0, got {self.margin_m!r}")


@dataclass(frozen=True)
class AnticipationParams:
    """Parameters of the phantom-walker speed limit (m, s). See the module docstring.

    Attributes
    ----------
    walker_speed_m_s: top human speed ``v_h`` at which unseen space spreads.
    walker_radius_m: walker radius for the body rule of the update and ``R``.
    decel_m_s2: the robot's braking deceleration ``a``.
    reaction_s: reaction time ``t_r`` (control period plus latency).
    margin_m: room kept short of the touching point.
    ignore_radius_m: ``P`` this close to the robot is ignored (``None``: ``R + 0.15``).
    lane: the learned-lane rule (:class:`LaneParams`).
    behind_m: with ``update(..., behind=...)``, phantoms this far behind the robot
        do not spread.
    walker_fit: ``P`` holds walker centres only: cells farther than
        ``walker_radius_m - res / 2`` from every static obstacle cell, so it neither
        hugs walls nor leaks through gaps narrower than a walker.
    look_unseen_s: looks (:mod:`apfnav.nav.looking`, :mod:`apfnav.nav.flank`) only
        go to ``P`` cells not observed for at least this long
        (:meth:`PhantomWalkers.stale`).
    """

    walker_speed_m_s: float = 1.5
    walker_radius_m: float = 0.25
    decel_m_s2: float = 1.0
    reaction_s: float = 0.1
    margin_m: float = 0.1
    ignore_radius_m: float | None = None
    lane: LaneParams = field(default_factory=LaneParams)
    behind_m: float = 0.3
    walker_fit: bool = True
    look_unseen_s: float = 4.0

    def __post_init__(self) -> None:
        for name in ("walker_speed_m_s", "decel_m_s2"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("walker_radius_m", "reaction_s", "margin_m",
                     "behind_m", "look_unseen_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if self.ignore_radius_m is not None and self.ignore_radius_m < 0:
            raise ValueError(f"ignore_radius_m must be >= 0, got {self.ignore_radius_m!r}")


def stopping_speed(free_m: float, decel_m_s2: float, reaction_s: float) -> float:
    """Largest ``v`` with ``v t_r + v^2 / (2 a) <= max(free_m, 0)`` (m/s).

    ``v = a (-t_r + sqrt(t_r^2 + 2 max(free, 0) / a))``; ``inf`` for ``free_m = inf``.
    """
    if math.isinf(free_m):
        return math.inf
    f = max(float(free_m), 0.0)
    a, t = float(decel_m_s2), float(reaction_s)
    return a * (-t + math.sqrt(t * t + 2.0 * f / a))


class PhantomWalkers:
    """The set ``P`` of cells where an unseen walker could be (module docstring).

    Parameters
    ----------
    shape: (rows, cols) of the grid.
    resolution_m: cell edge (m).
    params: :class:`AnticipationParams` (``walker_speed_m_s``, ``walker_radius_m``).
    origin_m: world position of the grid's lower-left corner; needed for the
        ``behind`` rule of :meth:`update`.

    Attributes
    ----------
    P: (rows, cols) bool, ``None`` before the first update.
    """

    def __init__(self, shape: tuple[int, int], resolution_m: float,
                 params: AnticipationParams | None = None,
                 origin_m: tuple[float, float] | None = None) -> None:
        self.shape = (int(shape[0]), int(shape[1]))
        self.resolution_m = float(resolution_m)
        self.params = params or AnticipationParams()
        self.P: np.ndarray | None = None
        self._t_s: float | None = None
        self._debt_cells = 0.0
        self._grid: tuple[np.ndarray, np.ndarray] | None = None
        if origin_m is not None:
            rows, cols = self.shape
            res = self.resolution_m
            self._grid = (origin_m[0] + (np.arange(cols) + 0.5) * res,
                          origin_m[1] + (rows - np.arange(rows) - 0.5) * res)
        r_body = self.params.walker_radius_m - 0.5 * self.resolution_m
        self._body_cells = r_body / self.resolution_m if r_body > 0 else 0.0
        self._fit: tuple[np.ndarray, np.ndarray] | None = None
        """(static_occupied, centre cells) of the last update: recomputed on change."""
        self.last_seen_s = np.full(self.shape, -np.inf)
        """(rows, cols) time each cell was last observed free (s; ``-inf``: never)."""

    def stale(self, t_s: float, min_unseen_s: float) -> np.ndarray:
        """(rows, cols) bool: ``P`` cells not observed free for at least ``min_unseen_s``.

        Space that grew back into ``P`` while the camera looked elsewhere for a
        moment is in ``P`` (a walker could be there) but is no reason for the next
        look: without the cut each look lets unseen space flow back along a
        corridor beside the robot, which called for the next look.
        """
        if self.P is None:
            return np.zeros(self.shape, bool)
        return self.P & (float(t_s) - self.last_seen_s >= min_unseen_s)

    def _centres(self, occ: np.ndarray) -> np.ndarray:
        """(rows, cols) bool: the cells a walker's centre can occupy (``walker_fit``)."""
        if not (self.params.walker_fit and self._body_cells >= 1.0):
            return ~occ
        if self._fit is None or not np.array_equal(self._fit[0], occ):
            self._fit = (occ.copy(), ~dilate(occ, self._body_cells))
        return self._fit[1]

    def update(self, t_s: float, visible_free: np.ndarray,
               static_occupied: np.ndarray,
               behind: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Grow ``P`` for the time since the last call, then clear what was seen free.

        Parameters
        ----------
        t_s: time of the frame (s).
        visible_free: (rows, cols) bool, cells observed free this frame.
        static_occupied: (rows, cols) bool, cells no walker can enter (the static
            map, not the sensed costmap: sensed cells include the walkers themselves).
        behind: optional ``(xy_m, direction)``: the robot's position and its direction
            of travel. ``P`` cells more than ``params.behind_m`` behind the line
            through ``xy_m`` across ``direction`` do not spread (they stay in ``P``):
            a walker coming from behind overtakes a robot it can see, so it is not
            the unseen walker this rule guards against, and without the cut the
            space behind the robot would flood its blind flanks every frame.

        Returns
        -------
        np.ndarray
            ``P`` after the update (the attribute itself, do not modify).
        """
        vis = np.asarray(visible_free, bool)
        occ = np.asarray(static_occupied, bool)
        if vis.shape != self.shape or occ.shape != self.shape:
            raise ValueError(f"masks must have shape {self.shape}, got {vis.shape}, "
                             f"{occ.shape}")
        free = self._centres(occ)
        if self.P is None:
            self.P = free.copy()
        else:
            dt = max(float(t_s) - float(self._t_s), 0.0)
            self._debt_cells += self.params.walker_speed_m_s * dt / self.resolution_m
            n = int(math.ceil(self._debt_cells - 1e-9))
            if behind is not None and n > 0:
                src = self.P & ~self._behind_mask(*behind)
                for _ in range(n):
                    src = _grow_square(src) & free
                self.P = self.P | src
            else:
                for _ in range(max(n, 0)):
                    self.P = _grow_square(self.P) & free
            self._debt_cells -= max(n, 0)
            self.P &= free
        self._t_s = float(t_s)
        self.last_seen_s[vis] = float(t_s)
        if self._body_cells >= 1.0 and vis.any():
            # dilate only the window around the seen cells (the field-of-view sector)
            rows = np.flatnonzero(vis.any(axis=1))
            cols = np.flatnonzero(vis.any(axis=0))
            pad = int(math.ceil(self._body_cells)) + 1
            r0, r1 = max(rows[0] - pad, 0), min(rows[-1] + pad + 1, self.shape[0])
            c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + pad + 1, self.shape[1])
            self.P[r0:r1, c0:c1] &= ~dilate(vis[r0:r1, c0:c1], self._body_cells)
        else:
            self.P &= ~vis
        return self.P


    def _behind_mask(self, xy_m: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """(rows, cols) bool: cell centres more than ``behind_m`` behind ``xy_m``."""
        d = np.asarray(direction, float)
        n = float(np.hypot(*d))
        if self._grid is None or n <= 0:
            return np.zeros(self.shape, bool)
        d = d / n
        xc, yc = self._grid
        along = (xc[None, :] - float(xy_m[0])) * d[0] + (yc[:, None] - float(xy_m[1])) * d[1]
        return along < -self.params.behind_m


@dataclass(frozen=True)
class SpeedLimit:
    """An anticipation speed limit.

    Attributes
    ----------
    v_max_m_s: allowed speed (``inf`` = no limit).
    distance_m: arc length ``d`` to the touching point (``inf`` if none).
    point_m: world (x, y) of the path point where the disc touches, or ``None``.
    source: ``'none'``, ``'occlusion'`` or ``'lane'``.
    """

    v_max_m_s: float
    distance_m: float = math.inf
    point_m: tuple[float, float] | None = None
    source: Literal["none", "occlusion", "lane"] = "none"

    def to_dict(self) -> dict[str, object]:
        """JSON-able record for ``log.jsonl`` (``inf`` becomes ``None``)."""
        def fin(x: float) -> float | None:
            return None if not math.isfinite(x) else round(float(x), 4)
        return {"v_max_m_s": fin(self.v_max_m_s), "distance_m": fin(self.distance_m),
                "point_m": None if self.point_m is None else [round(c, 4) for c in self.point_m],
                "source": self.source}


def polyline_samples(path_m: np.ndarray, step_m: float, length_m: float = math.inf, *,
                     include_end: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step_m`` of arc length along a (K, 2) polyline, up to ``length_m``.

    Returns ``(arc_m, xy_m)``: (N,) arc lengths from the first vertex and (N, 2)
    points. With ``include_end`` the end (of the path or of ``length_m``) is added
    when the steps stop short of it; the first vertex is always a sample.
    """
    path = np.asarray(path_m, float).reshape(-1, 2)
    seg = np.diff(path, axis=0)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])
    end = min(float(cum[-1]), float(length_m))
    arc = np.arange(0.0, end + 1e-12, step_m)
    if include_end and (len(arc) == 0 or arc[-1] < end):
        arc = np.append(arc, end)
    elif len(arc) == 0:
        arc = np.array([0.0])
    xy = np.stack([np.interp(arc, cum, path[:, 0]), np.interp(arc, cum, path[:, 1])], axis=1)
    return arc, xy


def samples_window(samples: np.ndarray, grid: GridMap, pad_m: float
                   ) -> tuple[int, int, int, int] | None:
    """``(r0, r1, c0, c1)``: the cells of the bounding box of (K, 2) world ``samples``
    grown by ``pad_m`` (m), clipped to the grid; ``None`` when that is empty. Every
    cell centre within ``pad_m - res`` of a sample lies inside."""
    res = grid.resolution_m
    lo = samples.min(axis=0) - pad_m
    hi = samples.max(axis=0) + pad_m
    cl = world_to_cell(np.array([[lo[0], hi[1]], [hi[0], lo[1]]]), grid.rows, res,
                       grid.origin_m)
    c0, r0 = max(int(cl[0, 0]), 0), max(int(cl[0, 1]), 0)
    c1, r1 = min(int(cl[1, 0]) + 1, grid.cols), min(int(cl[1, 1]) + 1, grid.rows)
    if c0 >= c1 or r0 >= r1:
        return None
    return r0, r1, c0, c1


def window_cells_xy(mask_window: np.ndarray, grid: GridMap, r0: int, c0: int) -> np.ndarray:
    """(N, 2) world centres of the True cells of ``mask_window``, the window of the
    grid whose top-left cell is ``(r0, c0)``."""
    rr, cc = np.nonzero(mask_window)
    return grid.cell_to_world(np.stack([cc + c0, rr + r0], axis=1))


def _first_touch(samples: np.ndarray, mask: np.ndarray, grid: GridMap,
                 radius_m: float, ignore_xy: np.ndarray, ignore_m: float) -> int | None:
    """Index of the first sample whose ``radius_m`` disc touches a ``mask`` cell."""
    win = samples_window(samples, grid, radius_m + grid.resolution_m)
    if win is None:
        return None
    r0, r1, c0, c1 = win
    xy = window_cells_xy(mask[r0:r1, c0:c1], grid, r0, c0)
    if len(xy) == 0:
        return None
    if ignore_m > 0:
        xy = xy[np.hypot(xy[:, 0] - ignore_xy[0], xy[:, 1] - ignore_xy[1]) > ignore_m]
        if len(xy) == 0:
            return None
    d, _ = cKDTree(xy).query(samples, k=1, distance_upper_bound=radius_m + 1e-9)
    hit = np.isfinite(d)
    if not hit.any():
        return None
    return int(np.argmax(hit))


def disc_on_lane(flow: np.ndarray | None, grid: GridMap, xy_m, radius_m: float,
                 threshold: float) -> bool:
    """Whether a disc of ``radius_m`` (m) centred at ``xy_m`` (m) touches a lane cell.

    Parameters
    ----------
    flow: (rows, cols) float learned flow in [0, 1] on ``grid``, or ``None`` (no lanes).
    grid: geometry of ``flow``.
    xy_m: disc centre (m).
    radius_m: disc radius (m); a cell counts when its centre lies within it.
    threshold: flow at or above which a cell is a lane cell (``lane.threshold``).
    """
    if flow is None:
        return False
    f = np.asarray(flow, float)
    if f.shape != grid.shape:
        raise ValueError(f"flow has shape {f.shape}, grid has {grid.shape}")
    x = np.asarray(xy_m, float).reshape(1, 2)
    win = samples_window(x, grid, radius_m + grid.resolution_m)
    if win is None:
        return False
    r0, r1, c0, c1 = win
    centres = window_cells_xy(f[r0:r1, c0:c1] >= threshold, grid, r0, c0)
    return bool((np.hypot(*(centres - x[0]).T) <= radius_m).any())


def occlusion_speed_limit(path_ahead_xy: np.ndarray, P: np.ndarray, grid: GridMap,
                          robot_radius_m: float, walker_radius_m: float,
                          params: AnticipationParams | None = None,
                          flow: np.ndarray | None = None) -> SpeedLimit:
    """Speed limit from phantom walkers (and unseen lanes) along the path ahead.

    Parameters
    ----------
    path_ahead_xy: (K, 2) world polyline from the robot's position onward (m).
    P: (rows, cols) bool phantom cells (:attr:`PhantomWalkers.P`).
    grid: the grid geometry (``resolution_m``, ``origin_m``, shape of ``P``).
    robot_radius_m, walker_radius_m: the discs; ``R`` is their sum.
    params: decel, reaction, margins (:class:`AnticipationParams`).
    flow: optional (rows, cols) float learned flow; see the module docstring.

    Returns
    -------
    SpeedLimit
        The smaller of the occlusion and lane limits (module docstring formula).
    """
    p = params or AnticipationParams()
    path = np.asarray(path_ahead_xy, float).reshape(-1, 2)
    Pm = np.asarray(P, bool)
    if Pm.shape != grid.shape:
        raise ValueError(f"P has shape {Pm.shape}, grid has {grid.shape}")
    if len(path) == 0:
        return SpeedLimit(math.inf)
    R = float(robot_radius_m) + float(walker_radius_m)
    ignore = p.ignore_radius_m if p.ignore_radius_m is not None else R + 0.15
    # samples every half cell along the polyline, with their arc length
    arc, samples = polyline_samples(path, grid.resolution_m / 2.0, include_end=True)
    best = SpeedLimit(math.inf)
    i = _first_touch(samples, Pm, grid, R, path[0], ignore)
    if i is not None:
        d = float(arc[i])
        best = SpeedLimit(stopping_speed(d - p.margin_m, p.decel_m_s2, p.reaction_s), d,
                          (float(samples[i, 0]), float(samples[i, 1])), "occlusion")
    if flow is not None:
        f = np.asarray(flow, float)
        if f.shape != grid.shape:
            raise ValueError(f"flow has shape {f.shape}, grid has {grid.shape}")
        j = _first_touch(samples, Pm & (f >= p.lane.threshold), grid, R, path[0], ignore)
        if j is not None:
            d = float(arc[j])
            v = stopping_speed(d - p.margin_m - p.lane.margin_m, p.decel_m_s2, p.reaction_s)
            if v < best.v_max_m_s:
                best = SpeedLimit(v, d, (float(samples[j, 0]), float(samples[j, 1])), "lane")
    return best
