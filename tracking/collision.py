"""Collision and intrusion prediction: the robot's planned trajectory against predicted movers.

* :func:`predict_collision`: for every confirmed track, the Markov occupancy
  prediction at each step ``n`` (time ``n step_s`` from now) is summed over the
  cells of the collision disc around the robot's planned position at that
  time; the earliest step whose probability reaches ``threshold`` is the
  predicted collision (earliest over tracks).
  Tracks that cannot reach the robot within the horizon (mass moves at most
  one cell per step) are skipped before predicting; the result is unchanged.
  The result carries the mover's *conflict window* ``window_s = (t_in, t_out)``
  (:func:`conflict_window`, below).
* :func:`predict_intrusions`: when, where and with what probability each mover
  first enters the robot's planned path (first-entry / taboo probabilities,
  interpolated between two rasters against grid aliasing);
* :func:`path_cells`, :func:`path_distance`: the cells of a path swept by a
  disc (a target set for :meth:`MarkovPredictor.first_entry`), centre-to-path distances;
* :func:`cv_time_to_collision`: the constant-velocity disc time to collision
  (the velocity-obstacle / RVO cone test solved for time), the baseline.

Conflict window (:func:`conflict_window`). The conflict disc is the disc of
radius ``R = robot_radius_m + track.radius_m + clearance_m`` around the predicted
collision point (the disc :func:`apfnav.nav.avoidance.decide` reasons about).
With ``f_n`` the first-entry pmf of the track's chain into the disc's cells
(taboo recursion), ``E_n = sum_{m <= n} f_m`` the probability of having entered
by step ``n``, ``o_n`` the probability of being inside at step ``n`` and
``p = E_N`` the probability of entering within the window horizon ``N``:

    t_in  = step_s min{n : E_n / p >= q}
    t_out = step_s min{n : (E'_n - o'_n) / p' >= 1 - q}     (inf if not reached)

``E'_n - o'_n`` is the probability of having entered and being outside again
(left); primes mark the exit raster (:func:`conflict_window`: leaving a cell set
happens at the centre of the first cell outside, so leaving is measured on the
disc shrunk by half a cell, entering on the disc widened by half a cell).
``q = window_quantile`` (default 0.1): the window spans from the time by which a
tenth of the entering mass has entered to the time by which nine tenths of it
have left, so a wider (slower, more uncertain) prediction gives a wider
window. ``t_out = inf`` means the mover may still be inside at the end of
``horizon_s + window_extra_s`` (a standing or slow mover). For a point moving
straight at speed ``v`` through the centre, ``q = 0.5`` gives
``t_c -+ R / v`` (``t_c``: time at the centre), up to the chain's step.

Rasterisation rule. A cell belongs to a disc of radius ``r`` around ``c`` when
its centre is within ``r + cell_m / 2`` of ``c``. Predicted occupancy splits a
position bilinearly between cell centres, so the chain enters a set when the
mover reaches the centre of the set's first cell; widening by half a cell makes
that centre lie, on average, on the true boundary (no systematic early/late bias).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from apfnav.tracking.tracker import Track

if TYPE_CHECKING:  # markov.py imports this module (MarkovPredictor.predict_collision)
    from apfnav.tracking.markov import MarkovPredictor


@dataclass
class IntrusionPrediction:
    """Predicted first entry of a mover into the robot's path.

    Attributes
    ----------
    track_id: the mover's track id.
    time_s: expected first-entry time from now, conditional on entry within the horizon (s).
    probability: probability of entering within the horizon.
    point_m: (2,) expected entry point (m).
    pmf: (steps + 1,) first-entry probability per chain step.
    """

    track_id: int
    time_s: float
    probability: float
    point_m: np.ndarray
    pmf: np.ndarray


@dataclass
class CollisionPrediction:
    """Predicted collision, as a predictor returns it.

    Attributes
    ----------
    time_s: time from now (s).
    point_m: (2,) expected obstacle position inside the collision disc at that time (m).
    track_id: the obstacle's track id.
    probability: collision probability at that step.
    robot_xy_m: (2,) the robot's planned position at that time (m).
    window_s: ``(t_in, t_out)`` (s from now), the mover's occupancy window of the
        conflict disc around ``point_m`` (see the module docstring); ``t_out`` may be
        ``inf``. ``None`` when the predictor has none (the ``none`` model).
    model: name of the predictor that made it (``markov``, ``cv``).

    How it differs from :class:`apfnav.nav.avoidance.MoverIntrusion` (nav
    cannot import tracking, so the session converts one into the other): this
    one names the *track* (``track_id``; the session looks up its radius and
    velocity) and keeps numpy arrays and the robot's planned position; nav's is
    frozen, carries the mover's ``mover_radius_m`` and ``mover_velocity_m_s``
    itself (no tracker needed) and plain tuples. ``time_s``, ``point_m``,
    ``probability`` and ``window_s`` mean the same in both; pass ``window_s``
    through unchanged.
    """

    time_s: float
    point_m: np.ndarray
    track_id: int
    probability: float
    robot_xy_m: np.ndarray | None = None
    window_s: tuple[float, float] | None = None
    model: str = "markov"


def cv_time_to_collision(p_rel: np.ndarray, v_rel: np.ndarray, radius_sum_m: float) -> float:
    """Time (s) until two discs moving at constant velocity touch.

    Smallest ``t >= 0`` with ``|p + v t| = R``: ``t = (-b - sqrt(b^2 - 4ac)) / 2a``,
    ``a = v.v``, ``b = 2 p.v``, ``c = p.p - R^2`` (the velocity-obstacle cone test,
    van den Berg et al., RVO 2008). ``0`` if already overlapping, ``inf`` if they
    never touch.

    Parameters
    ----------
    p_rel: (2,) obstacle position minus robot position (m).
    v_rel: (2,) obstacle velocity minus robot velocity (m/s).
    radius_sum_m: sum of the two radii (m, >= 0).
    """
    if not (np.isfinite(radius_sum_m) and radius_sum_m >= 0):
        raise ValueError(f"radius_sum_m must be >= 0, got {radius_sum_m!r}")
    p = np.asarray(p_rel, dtype=float).reshape(2)
    v = np.asarray(v_rel, dtype=float).reshape(2)
    c = float(p @ p - radius_sum_m**2)
    if c <= 0:
        return 0.0
    a = float(v @ v)
    b = 2.0 * float(p @ v)
    disc = b * b - 4 * a * c
    if a <= 0 or b >= 0 or disc < 0:
        return math.inf
    return (-b - math.sqrt(disc)) / (2 * a)


def _disc_mask(centres_xy: np.ndarray, points_xy: np.ndarray, radius_m: float,
               cell_m: float) -> np.ndarray:
    """(T, rows, cols) cells whose centre is within radius + cell/2 of point t.

    The centres form a grid (x varies by column, y by row), so the squared
    distance is the separable sum ``dx(col)^2 + dy(row)^2``.
    """
    dx = centres_xy[0, :, 0][None, :] - points_xy[:, 0:1]  # (T, cols)
    dy = centres_xy[:, 0, 1][None, :] - points_xy[:, 1:2]  # (T, rows)
    return (dy[:, :, None] ** 2 + dx[:, None, :] ** 2) <= (radius_m + 0.5 * cell_m) ** 2


def path_distance(predictor: MarkovPredictor, path_xy_m: np.ndarray) -> np.ndarray:
    """(rows, cols) distance (m) from every cell centre to the polyline ``path_xy_m`` (K, 2)."""
    P = np.asarray(path_xy_m, dtype=float)
    if P.ndim != 2 or P.shape[1] != 2 or len(P) < 1 or not np.all(np.isfinite(P)):
        raise ValueError(f"path_xy_m must be a finite (K, 2) array with K >= 1, got {P.shape}")
    C = predictor.cell_centres().reshape(-1, 2)
    best = np.full(len(C), np.inf)
    segs = [(P[0], P[0])] if len(P) == 1 else list(zip(P[:-1], P[1:], strict=True))
    for a, b in segs:
        ab = b - a
        L2 = float(ab @ ab)
        t = np.zeros(len(C)) if L2 == 0 else np.clip((C - a) @ ab / L2, 0.0, 1.0)
        q = a + t[:, None] * ab
        best = np.minimum(best, ((C - q) ** 2).sum(axis=1))
    return np.sqrt(best).reshape(predictor.rows, predictor.cols)


def path_cells(predictor: MarkovPredictor, path_xy_m: np.ndarray, radius_m: float) -> np.ndarray:
    """(rows, cols) bool cells swept by a disc of ``radius_m`` along a polyline.

    A cell is in the set when its centre is within ``radius_m + cell_m / 2``
    of a segment of ``path_xy_m`` (K, 2) (see the rasterisation rule above).
    """
    if not (np.isfinite(radius_m) and radius_m >= 0):
        raise ValueError(f"radius_m must be >= 0, got {radius_m!r}")
    return path_distance(predictor, path_xy_m) <= radius_m + 0.5 * predictor.cell_m


def check_rollout(robot_times_s: np.ndarray, robot_xy_m: np.ndarray, threshold: float,
                  robot_radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The checked arguments of a collision query: ``(times (T,), xy (T, 2))``.

    Raises ValueError for bad shapes, non-finite or non-increasing times, a
    threshold outside (0, 1] or a negative robot radius.
    """
    t = np.asarray(robot_times_s, dtype=float).reshape(-1)
    xy = np.asarray(robot_xy_m, dtype=float)
    if xy.shape != (len(t), 2) or len(t) < 1:
        raise ValueError(f"robot_xy_m must have shape ({len(t)}, 2) matching robot_times_s, "
                         f"got {xy.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(xy))):
        raise ValueError("robot_times_s and robot_xy_m must be finite")
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        raise ValueError("robot_times_s must be strictly increasing")
    if not 0.0 < threshold <= 1.0:
        raise ValueError(f"threshold must be in (0, 1], got {threshold!r}")
    if not (np.isfinite(robot_radius_m) and robot_radius_m >= 0):
        raise ValueError(f"robot_radius_m must be >= 0, got {robot_radius_m!r}")
    return t, xy


def predict_collision(robot_times_s: np.ndarray, robot_xy_m: np.ndarray, robot_radius_m: float,
                      tracks: Iterable[Track], predictor: MarkovPredictor,
                      threshold: float = 0.3, horizon_s: float = 3.0,
                      confirmed_only: bool = True, prune: bool = True,
                      clearance_m: float = 0.0, window_quantile: float = 0.1,
                      window_extra_s: float = 2.0) -> CollisionPrediction | None:
    """Earliest predicted collision of the planned robot trajectory with any tracked mover.

    Parameters
    ----------
    robot_times_s: (T,) increasing times from now (s) of the planned trajectory.
    robot_xy_m: (T, 2) planned robot positions (m); held at the last point after
        ``robot_times_s[-1]`` and at the first before ``robot_times_s[0]``.
    robot_radius_m: robot radius (m); the collision disc radius is
        ``robot_radius_m + track.radius_m``.
    tracks: the current tracks (states at "now").
    predictor: the :class:`MarkovPredictor` (its step is the time resolution).
    threshold: collision probability that counts as a collision, in (0, 1].
    horizon_s: look-ahead (s), ``>= 0``; 0 checks the present only.
    confirmed_only: ignore tentative tracks.
    prune: skip tracks that cannot reach the robot within the horizon (exact; only
        ``False`` to measure the cost of predicting every track).
    clearance_m: added to the conflict disc's radius for the window (m, >= 0).
    window_quantile: ``q`` of the conflict window, in (0, 0.5].
    window_extra_s: the window is computed over ``horizon_s + window_extra_s`` (s, >= 0),
        so a conflict near the horizon still gets a finite ``t_out``.

    Returns
    -------
    The earliest :class:`CollisionPrediction` (ties: the higher probability), with its
    conflict window (:func:`conflict_window`), or ``None``.

    Raises
    ------
    ValueError: bad shapes, non-increasing times, threshold outside (0, 1], or a
        grid too coarse for the obstacle (``cell_m`` larger than the collision
        disc's diameter ``2 (robot_radius_m + track.radius_m)``).
    """
    t, xy = check_rollout(robot_times_s, robot_xy_m, threshold, robot_radius_m)
    _check_window_args(clearance_m, window_quantile, window_extra_s)
    steps = predictor.steps_for(horizon_s)
    tn = np.arange(steps + 1) * predictor.step_s
    rob = np.stack([np.interp(tn, t, xy[:, 0]), np.interp(tn, t, xy[:, 1])], axis=1)
    centres = predictor.cell_centres()
    best: CollisionPrediction | None = None
    todo = []
    for tr in tracks:
        if confirmed_only and not tr.confirmed:
            continue
        r_sum = robot_radius_m + tr.radius_m
        if predictor.cell_m > 2.0 * r_sum:
            raise ValueError(f"cell_m={predictor.cell_m} too coarse for the obstacle: the "
                             f"collision disc of track {tr.id} has diameter {2 * r_sum:.3f} m")
        # exact pruning: the 3x3 stencil moves mass at most one cell per step
        # (Chebyshev), starting within start_reach_cells of the track position
        cheb = np.max(np.abs(rob - tr.position[None, :]), axis=1)
        k0 = predictor.start_reach_cells(tr)
        reach = (np.arange(steps + 1) + k0) * predictor.cell_m + r_sum + 0.5 * predictor.cell_m
        if prune and not np.any(cheb <= reach):
            continue
        todo.append(tr)
    best_track: Track | None = None
    for tr, win in zip(todo, predictor.predict_windows(todo, horizon_s), strict=True):
        r_sum = robot_radius_m + tr.radius_m
        wr, wc = win.probs.shape[1:]
        if wr == 0:
            continue
        C = centres[win.row0:win.row0 + wr, win.col0:win.col0 + wc]
        mask = _disc_mask(C, rob, r_sum, predictor.cell_m)
        inside = win.probs * mask
        prob = inside.sum(axis=(1, 2))
        hit = np.nonzero(prob >= threshold)[0]
        if len(hit) == 0:
            continue
        n = int(hit[0])
        w = inside[n] / prob[n]
        point = np.array([(w * C[..., 0]).sum(), (w * C[..., 1]).sum()])
        cand = CollisionPrediction(float(tn[n]), point, tr.id, float(min(prob[n], 1.0)),
                                   rob[n].copy())
        if (best is None or cand.time_s < best.time_s - 1e-12
                or (abs(cand.time_s - best.time_s) <= 1e-12
                    and cand.probability > best.probability)):
            best, best_track = cand, tr
    if best is not None and best_track is not None:
        R = robot_radius_m + best_track.radius_m + clearance_m
        best.window_s = conflict_window(predictor, best_track, best.point_m, R,
                                        horizon_s + window_extra_s, window_quantile)
    return best


def _check_window_args(clearance_m: float, window_quantile: float, window_extra_s: float
                       ) -> None:
    if not (np.isfinite(clearance_m) and clearance_m >= 0):
        raise ValueError(f"clearance_m must be >= 0, got {clearance_m!r}")
    if not 0.0 < window_quantile <= 0.5:
        raise ValueError(f"window_quantile must be in (0, 0.5], got {window_quantile!r}")
    if not (np.isfinite(window_extra_s) and window_extra_s >= 0):
        raise ValueError(f"window_extra_s must be >= 0, got {window_extra_s!r}")


def window_from_entry(pmf_in: np.ndarray, pmf_out: np.ndarray, inside_out: np.ndarray,
                      step_s: float, quantile: float) -> tuple[float, float]:
    """``(t_in, t_out)`` (s) from first-entry pmfs and the inside probability per step.

    ``pmf_in``: (N + 1,) ``f_n`` of the entry raster; ``pmf_out``, ``inside_out``:
    ``f_n`` and ``o_n`` of the exit raster (module docstring). ``(inf, inf)`` when the
    entry probability is zero.
    """
    E = np.cumsum(np.asarray(pmf_in, dtype=float))
    p = float(E[-1])
    if not p > 0:
        return math.inf, math.inf
    t_in = float(np.argmax(E / p >= quantile - 1e-12)) * step_s
    Eo = np.cumsum(np.asarray(pmf_out, dtype=float))
    po = float(Eo[-1])
    if not po > 0:
        return t_in, math.inf
    left = (Eo - np.minimum(np.asarray(inside_out, dtype=float), Eo)) / po
    ok = np.nonzero(left >= 1.0 - quantile - 1e-12)[0]
    t_out = float(ok[0]) * step_s if len(ok) else math.inf
    return t_in, max(t_out, t_in)


def conflict_window(predictor: MarkovPredictor, track: Track, point_m: np.ndarray,
                    radius_m: float, horizon_s: float, quantile: float = 0.1
                    ) -> tuple[float, float]:
    """The track's occupancy window ``(t_in, t_out)`` (s from now) of the disc of
    ``radius_m`` around ``point_m`` (module docstring, "Conflict window").

    Rasters (the chain enters a set when the mover reaches the centre of its first
    cell, and leaves it when it reaches the centre of the first cell outside):
    entry into ``{d <= R + cell/2}`` (unbiased, the rasterisation rule), leaving
    ``{d <= R - cell/2}`` (its first outside cell centre lies at ``R`` on average;
    the entry raster when that set is empty). ``d`` is the centre-to-point distance.
    """
    steps = predictor.steps_for(horizon_s)
    centres = predictor.cell_centres()
    c = np.asarray(point_m, dtype=float).reshape(2)
    d = np.hypot(centres[..., 0] - c[0], centres[..., 1] - c[1])
    A_in = d <= radius_m + 0.5 * predictor.cell_m
    A_out = d <= radius_m - 0.5 * predictor.cell_m
    if not A_out.any():
        A_out = A_in
    pmf_in, _ = predictor.first_entry_distribution(track, A_in, steps)
    pmf_out, _ = predictor.first_entry_distribution(track, A_out, steps)
    win = predictor.predict_window(track, horizon_s)
    wr, wc = win.probs.shape[1:]
    inside = (win.probs * A_out[win.row0:win.row0 + wr, win.col0:win.col0 + wc]).sum(axis=(1, 2))
    return window_from_entry(pmf_in, pmf_out, inside, predictor.step_s, quantile)


def predict_intrusions(path_xy_m: np.ndarray, robot_radius_m: float, tracks: Iterable[Track],
                       predictor: MarkovPredictor, horizon_s: float = 4.0,
                       min_probability: float = 0.05, confirmed_only: bool = True,
                       interpolate: bool = True) -> list[IntrusionPrediction]:
    """When and where each mover first enters the robot's path (the paper's T_{y,n}).

    The region is the set of points within ``r = robot_radius_m + track.radius_m``
    of the polyline; the first-entry pmf is the taboo recursion of
    :meth:`MarkovPredictor.first_entry_where`.

    Grid aliasing: the bilinear chain enters a cell set when the mover reaches
    the centre of its first cell, so a hard raster is early or late by up to
    half a cell. With ``interpolate`` the entry time is interpolated between two
    rasters, ``A_in = {d <= r}`` and ``A_out = {d <= r + cell}`` (``d`` the
    centre-to-path distance), at the mass-weighted entry distances
    ``d_in <= r < d_out``: ``T(r) = T_in + (T_out - T_in) (r - d_in) / (d_out - d_in)``
    (exact for a straight approach at constant speed). Without it,
    :func:`path_cells` (``d <= r + cell / 2``) is used: unbiased on average.
    Tracks entering with probability below ``min_probability`` within
    ``horizon_s`` are left out (probability and pmf are those of ``A_in``).

    Returns
    -------
    list of :class:`IntrusionPrediction`, earliest expected entry first.
    """
    if not 0.0 <= min_probability <= 1.0:
        raise ValueError(f"min_probability must be in [0, 1], got {min_probability!r}")
    if not (np.isfinite(robot_radius_m) and robot_radius_m >= 0):
        raise ValueError(f"robot_radius_m must be >= 0, got {robot_radius_m!r}")
    steps = predictor.steps_for(horizon_s)
    dist = path_distance(predictor, path_xy_m)
    cell = predictor.cell_m
    out = []
    for tr in tracks:
        if confirmed_only and not tr.confirmed:
            continue
        r = robot_radius_m + tr.radius_m
        if not interpolate:
            pmf, t_s, where = predictor.first_entry_where(tr, dist <= r + 0.5 * cell, steps)
        else:
            pmf, e_in = predictor.first_entry_distribution(tr, dist <= r, steps)
            pmf_out, e_out = predictor.first_entry_distribution(tr, dist <= r + cell, steps)
            n = np.arange(steps + 1) * predictor.step_s
            p_in, p_out = pmf.sum(), pmf_out.sum()
            t_s, where = math.inf, np.full(2, np.nan)
            if p_in > 0:
                t_s = float(n @ pmf / p_in)
                where = np.tensordot(e_in, predictor.cell_centres(), axes=([0, 1], [0, 1])) / p_in
            if p_in > 0 and p_out > 0:
                t_out = float(n @ pmf_out / p_out)
                d_in = float((e_in * dist).sum() / p_in)
                d_out = float((e_out * dist).sum() / p_out)
                if d_out - d_in > 1e-6:
                    frac = min(max((r - d_in) / (d_out - d_in), 0.0), 1.0)
                    t_s = t_s + (t_out - t_s) * frac
        prob = float(pmf.sum())
        if prob > 0 and prob >= min_probability:
            out.append(IntrusionPrediction(tr.id, float(t_s), prob, where, pmf))
    out.sort(key=lambda x: x.time_s)
    return out
