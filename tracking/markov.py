"""Markov-chain predictor of where a tracked obstacle will be, and when it enters a set of cells.

States are the cells of a prediction grid (``cell_m``, e.g. 0.25 m) placed like
:class:`apfnav.nav.grid.GridMap` (``(col, row)``, row 0 at the top, ``origin_m`` =
lower-left corner); a step is ``step_s`` seconds. A mover may only stay or move
to one of its 8 neighbours per step (the 3x3 stencil), so the transition matrix
has at most 9 entries per row and ``cell_m / step_s`` bounds the representable
speed (``max_speed_m_s``; faster transitions are clipped to one cell per axis).

Learning (:meth:`MarkovPredictor.learn`, incremental): each confirmed track's
history is resampled every ``step_s`` by linear interpolation and every
consecutive pair of cells adds one count to the track's own table and to the
global (all movers) table.

Transition row of cell ``s`` for track ``k`` (the mixing rule): the posterior
mean of a Dirichlet over the 9 neighbours,

    w_s(j) = C_k[s, j] + G_s(j) + alpha V_k(j) + eps,     P_k[s, j] = w_s(j) / sum_j w_s(j),

* ``C_k``: the track's own counts, full weight;
* ``G_s = global_weight * C_g[s]`` scaled down so that its total is at most
  ``global_max_pseudo`` pseudo-counts: other movers inform, never overrule;
* ``V_k``: the Kalman-velocity prior, the exact one-step cell transition of a
  constant-velocity point (displacement ``a = v step / cell`` per axis moves
  with probability ``|a|`` one cell toward ``sign a`` and stays with ``1 - |a|``,
  axes independent), averaged over the unscented sigma points of the velocity
  covariance; ``alpha = prior_strength`` pseudo-counts, so it dominates where
  counts are thin (a straight mover entering new cells: close to constant velocity);
* ``eps = smoothing`` per neighbour: Dirichlet smoothing within the 3x3 stencil;
* neighbours outside the grid or ``blocked`` get zero weight.

Prediction: the start distribution splits the track position bilinearly over
the four nearest cell centres (its mean is the track position exactly), then
``pi <- P^T pi`` by sparse mat-vec on the window of cells reachable within the
horizon (at most one cell per step), so the cost does not depend on the grid
size. A track outside the grid (by more than half a cell) predicts all zeros; one
within half a cell of the border starts at the border cell centres (clamped).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from apfnav.nav.grid import GridMap
from apfnav.tracking import collision as _collision
from apfnav.tracking.chain import (
    _stencil_structure,
    stencil_to_transpose,
    stencil_valid,
)
from apfnav.tracking.collision import CollisionPrediction
from apfnav.tracking.flow import FlowGrid, grid_shape
from apfnav.tracking.tracker import Track, max_position_variance


@dataclass
class PredictionWindow:
    """Occupancy prediction on a sub-window of the predictor grid.

    Attributes
    ----------
    row0, col0: grid cell of the window's top-left corner.
    probs: (steps + 1, wr, wc) occupancy probabilities, step n at ``n * step_s`` s ahead.
    step_s: step length (s).
    """

    row0: int
    col0: int
    probs: np.ndarray
    step_s: float

    @property
    def steps(self) -> int:
        return self.probs.shape[0] - 1


def _axis_weights(a: float) -> tuple[float, float, float]:
    """Weights of offsets (-1, 0, +1) for a per-step displacement ``a`` (cells), clipped to 1."""
    a = min(max(a, -1.0), 1.0)
    return (max(-a, 0.0), 1.0 - abs(a), max(a, 0.0))


def velocity_stencil(velocity_m_s: np.ndarray, velocity_cov: np.ndarray | None,
                     step_s: float, cell_m: float) -> np.ndarray:
    """(9,) prior transition stencil of a constant-velocity point (see module docstring).

    Averaged over the unscented sigma points ``v``, ``v +- sqrt(3) L e_i`` (kappa = 1,
    weights 1/3 and 1/6; ``L`` the Cholesky factor of ``velocity_cov``). Scalar
    code: it runs once per track and prediction.
    """
    vx, vy = (float(c) for c in np.asarray(velocity_m_s, dtype=float).reshape(2))
    if not (math.isfinite(vx) and math.isfinite(vy)):
        vx = vy = 0.0  # an unknown velocity predicts "stay" (spread by the covariance)
    pts = [(vx, vy, 1.0)]
    if velocity_cov is not None:
        C = np.asarray(velocity_cov, dtype=float)
        a, b, c = float(C[0, 0]), float(C[0, 1]), float(C[1, 1])
        if math.isfinite(a + b + c) and a > 0 and c > 0 and a * c - b * b > 0:
            # closed-form 2x2 Cholesky: L = [[l11, 0], [l21, l22]]
            l11 = math.sqrt(a)
            l21 = b / l11
            l22 = math.sqrt(max(c - l21 * l21, 0.0))
            k = math.sqrt(3.0)
            pts = [(vx, vy, 1 / 3),
                   (vx + k * l11, vy + k * l21, 1 / 6), (vx - k * l11, vy - k * l21, 1 / 6),
                   (vx, vy + k * l22, 1 / 6), (vx, vy - k * l22, 1 / 6)]
    g = step_s / cell_m
    st = [0.0] * 9
    for px, py, w in pts:
        wc = _axis_weights(px * g)   # world +x = +col
        wr = _axis_weights(-py * g)  # world +y = -row
        for i in range(3):
            if wr[i] == 0.0:
                continue
            for j in range(3):
                st[3 * i + j] += w * wr[i] * wc[j]
    return np.array(st)


class _Counts:
    """Sparse transition counts: keys ``cell * 9 + k`` -> count."""

    def __init__(self) -> None:
        self.keys = np.zeros(0, dtype=np.int64)
        self.vals = np.zeros(0)

    def add(self, keys: np.ndarray, cols: int) -> None:
        if len(keys) == 0:
            return
        allk = np.concatenate([self.keys, keys])
        allv = np.concatenate([self.vals, np.ones(len(keys))])
        self.keys, inv = np.unique(allk, return_inverse=True)
        self.vals = np.bincount(inv, weights=allv)
        cell, self.k = np.divmod(self.keys, 9)
        self.r, self.c = np.divmod(cell, cols)

    @property
    def total(self) -> float:
        return float(self.vals.sum())


class MarkovPredictor:
    """Per-track + global first-order Markov chains over grid cells (the ``markov`` model).

    Parameters
    ----------
    bounds_m: (xmin, ymin, xmax, ymax) of the prediction grid (m).
    cell_m: cell edge (m).
    step_s: time step of the chain (s).
    smoothing: Dirichlet pseudo-count per stencil neighbour.
    prior_strength: pseudo-counts of the Kalman-velocity prior (alpha).
    global_weight: weight of the global counts; their total is capped at
        ``global_max_pseudo`` pseudo-counts per row.
    max_speed_m_s: fastest mover to represent; requires ``cell_m / step_s >= max_speed_m_s``.
    blocked: optional (rows, cols) bool, cells a mover cannot enter (walls).
    window_quantile, window_extra_s: the conflict window of :meth:`predict_collision`
        (:func:`apfnav.tracking.collision.conflict_window`).

    This is the ``markov`` model of :func:`apfnav.tracking.predictors.make_predictor`
    and implements :class:`apfnav.tracking.predictors.Predictor`.

    Raises
    ------
    ValueError: empty or inverted bounds; a grid of fewer than 3 x 3 cells
        (``cell_m`` too coarse for the bounds); a step too long for
        ``max_speed_m_s`` at this ``cell_m``.
    """

    def __init__(self, bounds_m: tuple[float, float, float, float], cell_m: float = 0.25,
                 step_s: float = 0.25, smoothing: float = 0.005, prior_strength: float = 3.0,
                 global_weight: float = 0.25, global_max_pseudo: float = 2.0,
                 max_speed_m_s: float = 1.0, blocked: np.ndarray | None = None,
                 window_quantile: float = 0.1, window_extra_s: float = 2.0) -> None:
        xmin, ymin, xmax, ymax = (float(b) for b in bounds_m)
        if not (np.isfinite([xmin, ymin, xmax, ymax]).all() and xmax > xmin and ymax > ymin):
            raise ValueError(f"bounds_m must be finite (xmin, ymin, xmax, ymax) with max > min, "
                             f"got {bounds_m!r}")
        _collision._check_window_args(0.0, window_quantile, window_extra_s)
        self.window_quantile, self.window_extra_s = float(window_quantile), float(window_extra_s)
        for name, v in (("cell_m", cell_m), ("step_s", step_s),
                        ("max_speed_m_s", max_speed_m_s)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        for name, v in (("smoothing", smoothing), ("prior_strength", prior_strength),
                        ("global_weight", global_weight),
                        ("global_max_pseudo", global_max_pseudo)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v!r}")
        if smoothing + prior_strength <= 0:
            raise ValueError("smoothing + prior_strength must be > 0")
        if cell_m / step_s < max_speed_m_s - 1e-12:
            raise ValueError(f"step_s={step_s} too long for cell_m={cell_m}: a mover at "
                             f"max_speed_m_s={max_speed_m_s} would skip cells "
                             f"(need cell_m / step_s >= max_speed_m_s)")
        rows, cols = grid_shape(bounds_m, cell_m)
        self.cell_m, self.step_s = float(cell_m), float(step_s)
        self.smoothing, self.prior_strength = float(smoothing), float(prior_strength)
        self.global_weight, self.global_max_pseudo = float(global_weight), float(global_max_pseudo)
        self.max_speed_m_s = float(max_speed_m_s)
        self.rows, self.cols = rows, cols
        blk = np.zeros((rows, cols), dtype=bool) if blocked is None else np.asarray(blocked, bool)
        if blk.shape != (rows, cols):
            raise ValueError(f"blocked must have shape {(rows, cols)}, got {blk.shape}")
        self.grid = GridMap(blk.copy(), cell_m, (xmin, ymin))
        self._valid = stencil_valid(rows, cols, blk)
        self._global = np.zeros((rows, cols, 9))
        self._global_mix = np.zeros((rows, cols, 9))  # G_s of the mixing rule, kept current
        self._centres = self.grid.cell_to_world(
            np.stack(np.meshgrid(np.arange(cols), np.arange(rows)), axis=-1))
        self._tracks: dict[int, _Counts] = {}
        self._learned: dict[int, tuple[float, int, int]] = {}  # id -> (t, row, col) last sample

    name = "markov"

    # ------------------------------------------------------------------ predictor interface
    def predict_collision(self, robot_times_s: np.ndarray, robot_xy_m: np.ndarray,
                          robot_radius_m: float, tracks: Iterable[Track],
                          threshold: float = 0.3, horizon_s: float = 3.0,
                          clearance_m: float = 0.0) -> CollisionPrediction | None:
        """Earliest predicted collision with its conflict window:
        :func:`apfnav.tracking.collision.predict_collision` on this chain."""
        return _collision.predict_collision(
            robot_times_s, robot_xy_m, robot_radius_m, tracks, self, threshold=threshold,
            horizon_s=horizon_s, clearance_m=clearance_m,
            window_quantile=self.window_quantile, window_extra_s=self.window_extra_s)

    def flow_grid(self) -> FlowGrid:
        """Per-cell traffic the global chain has seen (:class:`FlowGrid`)."""
        return FlowGrid(self._global.sum(axis=2), self.cell_m,
                        (float(self.grid.origin_m[0]), float(self.grid.origin_m[1])), self.step_s)

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        return self.rows, self.cols

    def cell_centres(self) -> np.ndarray:
        """(rows, cols, 2) world (x, y) of every cell centre (m); read-only view."""
        v = self._centres.view()
        v.flags.writeable = False
        return v

    def _frac_rc(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fractional (row, col) of world points in cell-centre units."""
        p = np.asarray(xy, dtype=float)
        fc = (p[..., 0] - self.grid.origin_m[0]) / self.cell_m - 0.5
        fr = self.rows - 0.5 - (p[..., 1] - self.grid.origin_m[1]) / self.cell_m
        return fr, fc

    # ------------------------------------------------------------------ learning
    def learn(self, tracks: Iterable[Track]) -> None:
        """Add the transitions of every confirmed track's history since the last call.

        Histories are resampled at ``t_last + k step_s`` by linear interpolation;
        pairs with an end outside the grid are skipped; jumps of more than one
        cell per axis are clipped to one.
        """
        for tr in tracks:
            if not tr.confirmed or len(tr.history) < 2:
                continue
            t_prev, r_prev, c_prev = self._learned.get(tr.id, (None, -1, -1))
            h = tr.history
            if t_prev is None:
                t0, x0, y0 = h[0]
                fr, fc = self._frac_rc(np.array([x0, y0]))
                t_prev, r_prev, c_prev = t0, int(round(float(fr))), int(round(float(fc)))
            if h[-1][0] < t_prev + self.step_s:
                self._learned[tr.id] = (t_prev, r_prev, c_prev)
                continue
            i = max(bisect.bisect_left(h, (t_prev,)) - 1, 0)
            tail = np.asarray(h[i:], dtype=float)
            n = int(math.floor((tail[-1, 0] - t_prev) / self.step_s + 1e-9))
            ts = t_prev + self.step_s * np.arange(1, n + 1)
            x = np.interp(ts, tail[:, 0], tail[:, 1])
            y = np.interp(ts, tail[:, 0], tail[:, 2])
            fr, fc = self._frac_rc(np.stack([x, y], axis=1))
            rr = np.concatenate([[r_prev], np.round(fr).astype(np.int64)])
            cc = np.concatenate([[c_prev], np.round(fc).astype(np.int64)])
            self._add_pairs(tr.id, rr, cc)
            self._learned[tr.id] = (float(ts[-1]), int(rr[-1]), int(cc[-1]))

    def _add_pairs(self, track_id: int, rr: np.ndarray, cc: np.ndarray) -> None:
        r0, c0, r1, c1 = rr[:-1], cc[:-1], rr[1:], cc[1:]
        inside = ((r0 >= 0) & (r0 < self.rows) & (c0 >= 0) & (c0 < self.cols)
                  & (r1 >= 0) & (r1 < self.rows) & (c1 >= 0) & (c1 < self.cols))
        r0, c0 = r0[inside], c0[inside]
        dr = np.clip(r1[inside] - r0, -1, 1)
        dc = np.clip(c1[inside] - c0, -1, 1)
        k = (dr + 1) * 3 + (dc + 1)
        np.add.at(self._global, (r0, c0, k), 1.0)
        if len(r0):
            g = self.global_weight * self._global[r0, c0]
            tot = g.sum(axis=-1, keepdims=True)
            scale = np.where(tot > self.global_max_pseudo,
                             self.global_max_pseudo / np.maximum(tot, 1e-300), 1.0)
            self._global_mix[r0, c0] = g * scale
        self._tracks.setdefault(track_id, _Counts()).add((r0 * self.cols + c0) * 9 + k,
                                                         self.cols)

    def forget(self, track_id: int) -> None:
        """Drop a track's own counts (its contribution to the global table stays)."""
        self._tracks.pop(track_id, None)
        self._learned.pop(track_id, None)

    def counts(self, track_id: int | None = None) -> np.ndarray:
        """(rows, cols, 9) transition counts: global, or of one track."""
        if track_id is None:
            return self._global.copy()
        out = np.zeros(self.rows * self.cols * 9)
        c = self._tracks.get(track_id)
        if c is not None:
            out[c.keys] = c.vals
        return out.reshape(self.rows, self.cols, 9)

    # ------------------------------------------------------------------ model
    def _weights(self, track: Track | None, r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
        """Row-normalised (wr, wc, 9) stencil for the window rows r0:r1, cols c0:c1."""
        W = self._global_mix[r0:r1, c0:c1] + self.smoothing
        if track is not None:
            c = self._tracks.get(track.id)
            if c is not None and len(c.keys):
                m = (c.r >= r0) & (c.r < r1) & (c.c >= c0) & (c.c < c1)
                W[c.r[m] - r0, c.c[m] - c0, c.k[m]] += c.vals[m]  # keys are unique
            if self.prior_strength > 0:
                V = velocity_stencil(track.velocity, track.velocity_covariance,
                                     self.step_s, self.cell_m)
                W += self.prior_strength * V
        else:
            W[..., 4] += self.prior_strength  # no track: the prior says "stay"
        W *= self._valid[r0:r1, c0:c1]
        W /= W.sum(axis=-1, keepdims=True)
        return W

    def transition_matrix(self, track: Track | None = None):
        """Sparse (N, N) row-stochastic ``P`` over the whole grid, N = rows * cols.

        States are flattened row-major (``s = row * cols + col``). With
        ``track=None`` the global counts with a "stay" prior.
        """
        W = self._weights(track, 0, self.rows, 0, self.cols)
        return stencil_to_transpose(W).T.tocsr()

    def _start(self, track: Track) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Start distribution of the track: rows (K,), cols (K,), weights (K,) summing to 1.

        A well-localised track (largest position standard deviation ``sigma <=
        cell_m / 2``) splits its position bilinearly over the four nearest cell
        centres (the mean is the position exactly). An uncertain one (a coasting
        track, see :class:`apfnav.tracking.tracker.TrackerParams`) starts from its
        Gaussian ``N(position, position_covariance)`` evaluated at the cell centres
        within ``3 sigma`` (per axis) and normalised, so the prediction spreads with
        the covariance. Cells outside the grid are dropped (mass renormalised).
        """
        fr, fc = self._frac_rc(track.position)
        fr, fc = float(fr), float(fc)
        if not (-1.0 <= fr <= self.rows and -1.0 <= fc <= self.cols) or not np.isfinite(fr + fc):
            return None
        fr = min(max(fr, 0.0), self.rows - 1.0)
        fc = min(max(fc, 0.0), self.cols - 1.0)
        var = max_position_variance(track.P)
        sd = math.sqrt(var) if math.isfinite(var) and var > 0 else 0.0
        S = np.asarray(track.position_covariance, dtype=float)
        if sd > 0.5 * self.cell_m and np.linalg.det(S) > 0:
            k = int(math.ceil(3.0 * sd / self.cell_m))
            rr = np.arange(max(0, int(round(fr)) - k), min(self.rows, int(round(fr)) + k + 1))
            cc = np.arange(max(0, int(round(fc)) - k), min(self.cols, int(round(fc)) + k + 1))
            R, C = np.meshgrid(rr, cc, indexing="ij")
            d = self._centres[R, C] - np.array([track.x[0], track.x[2]])
            Si = np.linalg.inv(S)
            m2 = np.einsum("...i,ij,...j->...", d, Si, d)
            w = np.exp(-0.5 * m2)
            if w.sum() > 0:
                w /= w.sum()
                nz = w > 0
                return R[nz], C[nz], w[nz]
        r0, c0 = min(int(math.floor(fr)), self.rows - 2), min(int(math.floor(fc)), self.cols - 2)
        ar, ac = fr - r0, fc - c0
        rows = np.array([r0, r0, r0 + 1, r0 + 1])
        cols = np.array([c0, c0 + 1, c0, c0 + 1])
        w = np.array([(1 - ar) * (1 - ac), (1 - ar) * ac, ar * (1 - ac), ar * ac])
        return rows, cols, w

    def start_reach_cells(self, track: Track) -> int:
        """Chebyshev distance (cells, >= 1) from the track's position to its farthest
        start cell (see :meth:`_start`); 1 for the bilinear split."""
        start = self._start(track)
        if start is None:
            return 1
        fr, fc = self._frac_rc(track.position)
        return max(1, int(math.ceil(max(np.max(np.abs(start[0] - float(fr))),
                                        np.max(np.abs(start[1] - float(fc)))))))

    def steps_for(self, horizon_s: float) -> int:
        """Number of chain steps covering ``horizon_s`` (ceil); ValueError if negative."""
        if not (np.isfinite(horizon_s) and horizon_s >= 0):
            raise ValueError(f"horizon_s must be finite and >= 0, got {horizon_s!r}")
        return int(math.ceil(horizon_s / self.step_s - 1e-9))

    def _window_chain(self, track: Track, steps: int):
        start = self._start(track)
        if start is None:
            return None
        rows, cols, w = start
        r0, r1 = max(0, rows.min() - steps), min(self.rows, rows.max() + steps + 1)
        c0, c1 = max(0, cols.min() - steps), min(self.cols, cols.max() + steps + 1)
        W = self._weights(track, r0, r1, c0, c1)
        PT = stencil_to_transpose(W)
        pi0 = np.zeros((r1 - r0) * (c1 - c0))
        np.add.at(pi0, (rows - r0) * (c1 - c0) + (cols - c0), w)
        return r0, r1, c0, c1, PT, pi0

    def predict_window(self, track: Track, horizon_s: float) -> PredictionWindow:
        """Occupancy over the reachable window (cheap form of :meth:`predict`)."""
        steps = self.steps_for(horizon_s)
        chain = self._window_chain(track, steps)
        if chain is None:
            return PredictionWindow(0, 0, np.zeros((steps + 1, 0, 0)), self.step_s)
        r0, r1, c0, c1, PT, pi = chain
        out = np.empty((steps + 1, r1 - r0, c1 - c0))
        out[0] = pi.reshape(r1 - r0, c1 - c0)
        for n in range(steps):
            pi = PT @ pi
            out[n + 1] = pi.reshape(r1 - r0, c1 - c0)
        return PredictionWindow(int(r0), int(c0), out, self.step_s)

    def predict_windows(self, tracks: Iterable[Track], horizon_s: float
                        ) -> list[PredictionWindow]:
        """:meth:`predict_window` for many tracks in one block-diagonal sparse chain.

        The per-track windows are stacked into one ``scipy.sparse`` CSR matrix
        (block diagonal, the blocks never interact), so the ``steps`` mat-vecs
        are done once for all tracks; results equal :meth:`predict_window`.
        """
        steps = self.steps_for(horizon_s)
        tracks = list(tracks)
        blocks, data, idx, ptr, pis = [], [], [], [], []
        off = 0
        for tr in tracks:
            start = self._start(tr)
            if start is None:
                blocks.append(None)
                continue
            rows, cols, w = start
            r0, r1 = max(0, rows.min() - steps), min(self.rows, rows.max() + steps + 1)
            c0, c1 = max(0, cols.min() - steps), min(self.cols, cols.max() + steps + 1)
            W = self._weights(tr, r0, r1, c0, c1)
            indices, indptr, gather, valid = _stencil_structure(r1 - r0, c1 - c0)
            n = (r1 - r0) * (c1 - c0)
            data.append(W.reshape(-1)[gather] * valid)
            idx.append(indices + off)
            ptr.append(indptr[:-1] + 9 * off)
            pi0 = np.zeros(n)
            np.add.at(pi0, (rows - r0) * (c1 - c0) + (cols - c0), w)
            pis.append(pi0)
            blocks.append((int(r0), int(r1), int(c0), int(c1), off, n))
            off += n
        out_probs = np.empty((steps + 1, off))
        if off:
            PT = sp.csr_matrix((np.concatenate(data), np.concatenate(idx),
                                np.concatenate(ptr + [np.array([9 * off], dtype=np.int32)])),
                               shape=(off, off))
            out_probs[0] = np.concatenate(pis)
            for k in range(steps):
                out_probs[k + 1] = PT @ out_probs[k]
        res = []
        for b in blocks:
            if b is None:
                res.append(PredictionWindow(0, 0, np.zeros((steps + 1, 0, 0)), self.step_s))
                continue
            r0, r1, c0, c1, o, n = b
            res.append(PredictionWindow(r0, c0, out_probs[:, o:o + n].reshape(
                steps + 1, r1 - r0, c1 - c0), self.step_s))
        return res

    def predict(self, track: Track, horizon_s: float) -> np.ndarray:
        """(steps + 1, rows, cols) occupancy probabilities, step n at ``n step_s`` ahead.

        ``steps = ceil(horizon_s / step_s)``; ``horizon_s = 0`` gives the start
        distribution only. Each slice sums to one (zero for a track outside the grid).
        """
        win = self.predict_window(track, horizon_s)
        out = np.zeros((win.steps + 1, self.rows, self.cols))
        wr, wc = win.probs.shape[1:]
        out[:, win.row0:win.row0 + wr, win.col0:win.col0 + wc] = win.probs
        return out

    def window_mean_xy(self, win: PredictionWindow) -> np.ndarray:
        """(steps + 1, 2) mean predicted position (m) of a window prediction (NaN if empty)."""
        wr, wc = win.probs.shape[1:]
        if wr == 0:
            return np.full((win.steps + 1, 2), np.nan)
        xy = self.cell_centres()[win.row0:win.row0 + wr, win.col0:win.col0 + wc]
        mass = win.probs.sum(axis=(1, 2))
        mx = np.einsum("nij,ij->n", win.probs, xy[..., 0]) / mass
        my = np.einsum("nij,ij->n", win.probs, xy[..., 1]) / mass
        return np.stack([mx, my], axis=1)

    def first_entry(self, track: Track, target_cells: np.ndarray,
                    horizon_steps: int) -> tuple[np.ndarray, float]:
        """First-entry pmf of the track into a set of cells, and the expected entry time.

        Parameters
        ----------
        track: the mover.
        target_cells: (rows, cols) bool set, or (horizon_steps + 1, rows, cols) for a
            set that changes with time (the robot's swept cells at each step).
        horizon_steps: steps to look ahead (>= 0).

        Returns
        -------
        pmf: (horizon_steps + 1,) probability of first entry at step n
            (taboo recursion,
            :func:`apfnav.tracking.chain.first_entry_pmf`; step 0 = already inside).
        expected_time_s: ``E[T | T <= horizon] * step_s``, conditional on entering
            within the horizon; ``inf`` when the entry probability is zero.
        """
        pmf, exp_t, _ = self.first_entry_where(track, target_cells, horizon_steps)
        return pmf, exp_t

    def first_entry_where(self, track: Track, target_cells: np.ndarray,
                          horizon_steps: int) -> tuple[np.ndarray, float, np.ndarray]:
        """:meth:`first_entry` plus the expected entry point (2,) in m (NaN if no entry).

        The entry point is the mean of the cell centres weighted by the mass that
        enters there (over all steps), i.e. ``E[X_T | T <= horizon]``.
        """
        pmf, entry = self.first_entry_distribution(track, target_cells, horizon_steps)
        total = pmf.sum()
        if total > 0:
            exp_t = float(np.arange(len(pmf)) @ pmf / total * self.step_s)
            where = np.tensordot(entry, self._centres, axes=([0, 1], [0, 1])) / entry.sum()
        else:
            exp_t, where = math.inf, np.full(2, np.nan)
        return pmf, exp_t, where

    def first_entry_distribution(self, track: Track, target_cells: np.ndarray,
                                 horizon_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """First-entry pmf (horizon_steps + 1,) and where the mass enters (rows, cols).

        ``entry[r, c]`` is the probability that the first entry (within the
        horizon) happens in cell (c, r); it sums to ``pmf.sum()``. See
        :meth:`first_entry` for ``target_cells``.
        """
        if int(horizon_steps) != horizon_steps or horizon_steps < 0:
            raise ValueError(f"horizon_steps must be an integer >= 0, got {horizon_steps!r}")
        steps = int(horizon_steps)
        A = np.asarray(target_cells, dtype=bool)
        if A.shape == (self.rows, self.cols):
            A = np.broadcast_to(A, (steps + 1, self.rows, self.cols))
        if A.shape != (steps + 1, self.rows, self.cols):
            raise ValueError(f"target_cells must have shape {(self.rows, self.cols)} or "
                             f"{(steps + 1, self.rows, self.cols)}, got {np.shape(target_cells)}")
        pmf = np.zeros(steps + 1)
        entry = np.zeros((self.rows, self.cols))
        chain = self._window_chain(track, steps)
        if chain is not None:
            r0, r1, c0, c1, PT, q = chain
            Aw = A[:, r0:r1, c0:c1].reshape(steps + 1, -1)
            entered = np.where(Aw[0], q, 0.0)
            pmf[0] = entered.sum()
            q[Aw[0]] = 0.0
            for n in range(1, steps + 1):
                q = PT @ q
                a = Aw[n]
                pmf[n] = q[a].sum()
                entered[a] += q[a]
                q[a] = 0.0
            entry[r0:r1, c0:c1] = entered.reshape(r1 - r0, c1 - c0)
        return pmf, entry

