"""Constant-velocity predictor: the peer of the Markov chain (the ``cv`` model).

Each track moves on at its Kalman velocity; its position at time ``t`` ahead is
Gaussian, ``N(mu(t), Sigma(t))`` with

    mu(t_n) = p + v t_n,    P_0 = P,    P_n = F P_{n-1} F^T + Q,    Sigma(t_n) = [P_n]_pos,

with ``F = F(step_s)``, ``Q = Q(step_s)`` the tracker's constant-velocity
model (:mod:`apfnav.tracking.tracker`) at the predictor's step and
``cv_process_noise_m_s2`` (default 0.3 m/s^2: a position standard deviation of
about 0.45 m after 3 s, so a walker who keeps going still reaches the 0.3
collision probability within the default 3 s lead time), ``P`` the track's
full 4x4 covariance. A coasting track (inflated ``P``, see
:class:`apfnav.tracking.tracker.TrackerParams`) therefore predicts a wider cloud.

Collision probability at step ``n`` (``t_n = n step_s``): the probability that
the mover's centre lies in the disc of radius ``r = robot_radius_m +
track.radius_m`` around the robot's planned position,

    P_n = integral over the disc of N(x; mu, Sigma) dx
        = int_{cx - r}^{cx + r} phi(x; 0, l1) [Phi((cy + h(x)) / s2) - Phi((cy - h(x)) / s2)] dx,

in the principal axes of ``Sigma`` (eigenvalues ``l1, l2 = s2^2``; ``(cx, cy)``
the disc centre relative to ``mu``; ``h(x) = sqrt(r^2 - (x - cx)^2)``), by
64-point Gauss-Legendre quadrature on the part of the chord range within 8
standard deviations (:func:`disc_probability`). The earliest step with
``P_n >= threshold`` is the predicted collision, ``point_m = mu(t_n)``, the same
semantics as the Markov :func:`apfnav.tracking.collision.predict_collision`
(probability of the mover's centre inside the collision disc at that step).

Conflict window: the state ``N(x, P)`` is represented by the 3^4 = 81 nodes of
the tensor Gauss-Hermite rule (nodes ``0, +-sqrt(3)`` per whitened axis, weights
``2/3, 1/6, 1/6``); each node moves in a straight line, its entry and exit
times of the conflict disc are the roots of ``|p + v t - c| = R``. ``t_in`` is
the weighted ``q``-quantile of entry times of the nodes that enter within the
window horizon, ``t_out`` the ``1 - q`` quantile of their exit times (``inf``
past the horizon): the same definition as the Markov window (quantiles of
first entry and of leaving), with the process noise ``Q`` left out of the
window (it is in ``P_n``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from apfnav.tracking.collision import CollisionPrediction, _check_window_args, check_rollout
from apfnav.tracking.flow import FlowGrid, grid_shape
from apfnav.tracking.tracker import Track, cv_process_noise, cv_transition
from scipy.special import ndtr

_GL_X, _GL_W = np.polynomial.legendre.leggauss(64)
_GH_Z = np.array([0.0, math.sqrt(3.0), -math.sqrt(3.0)])
_GH_W = np.array([2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0])


def disc_probability(mu_m: np.ndarray, cov_m2: np.ndarray, centre_m: np.ndarray,
                     radius_m: float) -> np.ndarray:
    """(T,) probability that ``X ~ N(mu, cov)`` lies in the disc ``|x - centre| <= radius``.

    Parameters
    ----------
    mu_m: (T, 2) means (m). cov_m2: (T, 2, 2) covariances (m^2). centre_m: (T, 2) (m).
    radius_m: disc radius (m, >= 0).

    See the module docstring for the quadrature. A (near-)singular covariance is
    floored at 1e-12 m^2 per axis (the point-mass limit).
    """
    mu = np.asarray(mu_m, dtype=float).reshape(-1, 2)
    S = np.asarray(cov_m2, dtype=float).reshape(-1, 2, 2)
    c = np.asarray(centre_m, dtype=float).reshape(-1, 2)
    lam, U = np.linalg.eigh(0.5 * (S + np.swapaxes(S, 1, 2)))
    lam = np.maximum(lam, 1e-12)
    d = np.einsum("tji,tj->ti", U, c - mu)  # disc centre in the principal axes
    sx, sy = np.sqrt(lam[:, 0]), np.sqrt(lam[:, 1])
    r = float(radius_m)
    lo = np.maximum(d[:, 0] - r, -8.0 * sx)
    hi = np.minimum(d[:, 0] + r, 8.0 * sx)
    out = np.zeros(len(mu))
    ok = hi > lo
    if not ok.any():
        return out
    a, b = lo[ok, None], hi[ok, None]
    x = 0.5 * (b - a) * _GL_X[None, :] + 0.5 * (b + a)
    h = np.sqrt(np.maximum(r * r - (x - d[ok, 0:1]) ** 2, 0.0))
    s2 = sy[ok, None]
    inner = ndtr((d[ok, 1:2] + h) / s2) - ndtr((d[ok, 1:2] - h) / s2)
    pdf = np.exp(-0.5 * (x / sx[ok, None]) ** 2) / (math.sqrt(2 * math.pi) * sx[ok, None])
    out[ok] = 0.5 * (b - a)[:, 0] * (pdf * inner * _GL_W[None, :]).sum(axis=1)
    return np.clip(out, 0.0, 1.0)


def _hermite_nodes(x: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(81, 4) Gauss-Hermite nodes of N(x, P) and their (81,) weights (sum 1)."""
    Pj = 0.5 * (P + P.T)
    lam, V = np.linalg.eigh(Pj)
    L = V * np.sqrt(np.maximum(lam, 0.0))[None, :]
    grids = np.meshgrid(*([np.arange(3)] * 4), indexing="ij")
    idx = np.stack([g.ravel() for g in grids], axis=1)
    Z = _GH_Z[idx]
    W = np.prod(_GH_W[idx], axis=1)
    return x[None, :] + Z @ L.T, W


def _weighted_quantile(v: np.ndarray, w: np.ndarray, q: float) -> float:
    order = np.argsort(v, kind="stable")
    cw = np.cumsum(w[order]) / w.sum()
    return float(v[order][min(int(np.searchsorted(cw, q - 1e-12)), len(v) - 1)])


def cv_conflict_window(track: Track, point_m: np.ndarray, radius_m: float, horizon_s: float,
                       quantile: float = 0.1) -> tuple[float, float]:
    """``(t_in, t_out)`` (s) of the track in the disc of ``radius_m`` around ``point_m``
    under constant velocity (module docstring); ``(inf, inf)`` if no node enters."""
    nodes, w = _hermite_nodes(np.asarray(track.x, dtype=float), np.asarray(track.P, dtype=float))
    p = nodes[:, [0, 2]] - np.asarray(point_m, dtype=float).reshape(1, 2)
    v = nodes[:, [1, 3]]
    a = (v * v).sum(axis=1)
    b = 2.0 * (p * v).sum(axis=1)
    c = (p * p).sum(axis=1) - radius_m**2
    disc = b * b - 4 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        t1 = np.where(a > 0, (-b - sq) / (2 * a), np.where(c <= 0, -np.inf, np.inf))
        t2 = np.where(a > 0, (-b + sq) / (2 * a), np.where(c <= 0, np.inf, -np.inf))
    t1 = np.where((a > 0) & (disc < 0), np.inf, t1)
    t2 = np.where((a > 0) & (disc < 0), -np.inf, t2)
    enter = np.maximum(t1, 0.0)
    hits = (t2 >= 0) & (enter <= horizon_s)
    if not hits.any():
        return math.inf, math.inf
    t_in = _weighted_quantile(enter[hits], w[hits], quantile)
    t_out = _weighted_quantile(t2[hits], w[hits], 1.0 - quantile)
    return t_in, (t_out if t_out <= horizon_s else math.inf)


class ConstantVelocityPredictor:
    """The ``cv`` model (module docstring); implements
    :class:`apfnav.tracking.predictors.Predictor`. It learns nothing.

    Parameters
    ----------
    bounds_m: (xmin, ymin, xmax, ymax) (m), for the (empty) counts and flow grid.
    cell_m: cell edge of that grid (m).
    step_s: time resolution of the collision check (s).
    cv_process_noise_m_s2: white-acceleration standard deviation of the prediction (m/s^2).
    window_quantile, window_extra_s: the conflict window (as for the Markov model).
    """

    name = "cv"

    def __init__(self, bounds_m: tuple[float, float, float, float], cell_m: float = 0.25,
                 step_s: float = 0.25, cv_process_noise_m_s2: float = 0.3,
                 window_quantile: float = 0.1, window_extra_s: float = 2.0) -> None:
        self.rows, self.cols = grid_shape(bounds_m, cell_m)
        for name, v in (("step_s", step_s), ("cv_process_noise_m_s2", cv_process_noise_m_s2)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        _check_window_args(0.0, window_quantile, window_extra_s)
        self.bounds_m = tuple(float(b) for b in bounds_m)
        self.cell_m, self.step_s = float(cell_m), float(step_s)
        self.cv_process_noise_m_s2 = float(cv_process_noise_m_s2)
        self.window_quantile, self.window_extra_s = float(window_quantile), float(window_extra_s)

    def learn(self, tracks: Iterable[Track]) -> None:
        """Nothing to learn."""

    def forget(self, track_id: int) -> None:
        """Nothing to forget."""

    def counts(self, track_id: int | None = None) -> np.ndarray:
        """(rows, cols, 9) zeros (no transition counts)."""
        return np.zeros((self.rows, self.cols, 9))

    def flow_grid(self) -> FlowGrid:
        """Zero traffic on the prediction grid."""
        return FlowGrid(np.zeros((self.rows, self.cols)), self.cell_m,
                        (self.bounds_m[0], self.bounds_m[1]), self.step_s)

    def position_distribution(self, track: Track, steps: int
                              ) -> tuple[np.ndarray, np.ndarray]:
        """Mean (steps + 1, 2) (m) and covariance (steps + 1, 2, 2) (m^2) of the position
        at ``n step_s``, n = 0..steps (module docstring)."""
        x = np.asarray(track.x, dtype=float)
        P = np.asarray(track.P, dtype=float).copy()
        F = cv_transition(self.step_s)
        Q = cv_process_noise(self.step_s, self.cv_process_noise_m_s2)
        tn = np.arange(steps + 1) * self.step_s
        mu = np.stack([x[0] + x[1] * tn, x[2] + x[3] * tn], axis=1)
        S = np.empty((steps + 1, 2, 2))
        ix = np.ix_([0, 2], [0, 2])
        for n in range(steps + 1):
            if n:
                P = F @ P @ F.T + Q
            S[n] = P[ix]
        return mu, S

    def predict_collision(self, robot_times_s: np.ndarray, robot_xy_m: np.ndarray,
                          robot_radius_m: float, tracks: Iterable[Track],
                          threshold: float = 0.3, horizon_s: float = 3.0,
                          clearance_m: float = 0.0) -> CollisionPrediction | None:
        """Earliest step whose disc probability reaches ``threshold`` (module docstring),
        over confirmed tracks, with its conflict window; arguments as
        :func:`apfnav.tracking.collision.predict_collision`."""
        t, xy = check_rollout(robot_times_s, robot_xy_m, threshold, robot_radius_m)
        _check_window_args(clearance_m, self.window_quantile, self.window_extra_s)
        if not (np.isfinite(horizon_s) and horizon_s >= 0):
            raise ValueError(f"horizon_s must be finite and >= 0, got {horizon_s!r}")
        steps = int(math.ceil(horizon_s / self.step_s - 1e-9))
        tn = np.arange(steps + 1) * self.step_s
        rob = np.stack([np.interp(tn, t, xy[:, 0]), np.interp(tn, t, xy[:, 1])], axis=1)
        best: CollisionPrediction | None = None
        best_track: Track | None = None
        for tr in tracks:
            if not tr.confirmed or not np.all(np.isfinite(tr.x)):
                continue
            mu, S = self.position_distribution(tr, steps)
            prob = disc_probability(mu, S, rob, robot_radius_m + tr.radius_m)
            hit = np.nonzero(prob >= threshold)[0]
            if len(hit) == 0:
                continue
            n = int(hit[0])
            cand = CollisionPrediction(float(tn[n]), mu[n].copy(), tr.id, float(prob[n]),
                                       rob[n].copy(), model=self.name)
            if (best is None or cand.time_s < best.time_s - 1e-12
                    or (abs(cand.time_s - best.time_s) <= 1e-12
                        and cand.probability > best.probability)):
                best, best_track = cand, tr
        if best is not None and best_track is not None:
            best.window_s = cv_conflict_window(
                best_track, best.point_m, robot_radius_m + best_track.radius_m + clearance_m,
                horizon_s + self.window_extra_s, self.window_quantile)
        return best
