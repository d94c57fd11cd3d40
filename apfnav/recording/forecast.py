"""What the session's motion predictor forecasts for the moving tracks, for drawing.

``/predictions`` (the recorder) and the live view draw this, computed by the same
predictor object the avoidance stage queries (``tracking.prediction.model``), over the
same horizon (``tracking.prediction.horizon_s``) and the same tracks (the moving ones):

* ``markov`` (:class:`~apfnav.tracking.markov.MarkovPredictor`): the chain's occupancy
  distribution ``pi_n`` over the reachable window at every step ``n step_s``
  (:meth:`~apfnav.tracking.markov.MarkovPredictor.predict_windows`, the windows
  :func:`~apfnav.tracking.collision.predict_collision` thresholds): its mean position
  ``sum_c pi_n(c) centre(c)`` (:meth:`~apfnav.tracking.markov.MarkovPredictor.window_mean_xy`)
  at every step and, at the drawn steps (every ``cells_every_s``), the cells holding
  probability ``>= p_min`` with their probabilities;
* ``cv`` (:class:`~apfnav.tracking.cv.ConstantVelocityPredictor`): the Gaussian's mean and
  covariance at every step
  (:meth:`~apfnav.tracking.cv.ConstantVelocityPredictor.position_distribution`);
* ``none`` (or any other predictor): nothing, since it predicts nothing.

Predicting here reads the predictor and changes nothing in it (no counts, no cache), so
drawing never changes what the robot does. Pure NumPy; no PyBullet, no protobuf.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from apfnav.tracking.cv import ConstantVelocityPredictor
from apfnav.tracking.markov import MarkovPredictor
from apfnav.tracking.tracker import Track

P_MIN = 0.02
"""Cells with a smaller occupancy probability are not drawn."""
CELLS_EVERY_S = 1.0
"""Occupancy cells are drawn at the chain steps every this many seconds ahead (s)."""


@dataclass(frozen=True)
class Forecast:
    """One track's forecast.

    track_id : the track.
    model : the predictor's name (``markov``, ``cv``), or how the path was made
        (``constant velocity (log)`` for a recording converted from a log).
    times_s : (T,) seconds ahead, ``0, step_s, ...``.
    mean_xy_m : (T, 2) predicted mean position (m).
    cov_m2 : (T, 2, 2) position covariance (m^2) of a Gaussian forecast, else ``None``.
    cell_m : edge of the occupancy cells (m; 0 without cells).
    cells_t_s : (K,) time ahead of each drawn cell (s).
    cells_xy_m : (K, 2) cell centres (m).
    cells_p : (K,) occupancy probability of each cell at its time.
    """

    track_id: int
    model: str
    times_s: np.ndarray
    mean_xy_m: np.ndarray
    cov_m2: np.ndarray | None = None
    cell_m: float = 0.0
    cells_t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cells_xy_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    cells_p: np.ndarray = field(default_factory=lambda: np.zeros(0))


def drawn_steps(step_s: float, steps: int, every_s: float) -> np.ndarray:
    """Indices ``n >= 1`` of the chain steps drawn as cells: every ``round(every_s /
    step_s)`` steps (at least every step), up to ``steps``."""
    k = max(1, int(round(every_s / step_s)))
    return np.arange(k, steps + 1, k)


def markov_forecasts(predictor: MarkovPredictor, tracks: Sequence[Track], horizon_s: float,
                     *, cells_every_s: float = CELLS_EVERY_S, p_min: float = P_MIN
                     ) -> list[Forecast]:
    """The Markov chain's forecast of each track (module docstring); tracks outside the
    predictor's grid (no distribution) are left out."""
    out = []
    windows = predictor.predict_windows(tracks, horizon_s)
    centres = predictor.cell_centres()
    for tr, win in zip(tracks, windows, strict=True):
        wr, wc = win.probs.shape[1:]
        if wr == 0:
            continue
        times = np.arange(win.steps + 1) * win.step_s
        mean = predictor.window_mean_xy(win)
        xy = centres[win.row0:win.row0 + wr, win.col0:win.col0 + wc].reshape(-1, 2)
        ct, cxy, cp = [], [], []
        for n in drawn_steps(win.step_s, win.steps, cells_every_s):
            p = win.probs[n].reshape(-1)
            keep = np.flatnonzero(p >= p_min)
            ct.append(np.full(len(keep), times[n]))
            cxy.append(xy[keep])
            cp.append(p[keep])
        out.append(Forecast(int(tr.id), predictor.name, times, mean, None, predictor.cell_m,
                            np.concatenate(ct) if ct else np.zeros(0),
                            np.concatenate(cxy) if cxy else np.zeros((0, 2)),
                            np.concatenate(cp) if cp else np.zeros(0)))
    return out


def cv_forecasts(predictor: ConstantVelocityPredictor, tracks: Sequence[Track],
                 horizon_s: float) -> list[Forecast]:
    """The constant-velocity Gaussian of each track: mean and covariance every step."""
    steps = int(math.ceil(horizon_s / predictor.step_s - 1e-9))
    times = np.arange(steps + 1) * predictor.step_s
    out = []
    for tr in tracks:
        mu, cov = predictor.position_distribution(tr, steps)
        out.append(Forecast(int(tr.id), predictor.name, times, mu, cov))
    return out


def forecasts(predictor: object, tracks: Iterable[Track], horizon_s: float, *,
              cells_every_s: float = CELLS_EVERY_S, p_min: float = P_MIN) -> list[Forecast]:
    """What ``predictor`` forecasts for ``tracks`` over ``horizon_s`` (s); ``[]`` for a
    predictor that predicts no positions (``none``)."""
    tracks = list(tracks)
    if not tracks:
        return []
    if isinstance(predictor, MarkovPredictor):
        return markov_forecasts(predictor, tracks, horizon_s, cells_every_s=cells_every_s,
                                p_min=p_min)
    if isinstance(predictor, ConstantVelocityPredictor):
        return cv_forecasts(predictor, tracks, horizon_s)
    return []


def path_forecast(track_id: int, times_s: np.ndarray, xy_m: np.ndarray, model: str
                  ) -> Forecast:
    """A forecast that is only a path (``times_s`` (T,), ``xy_m`` (T, 2)), e.g. the
    constant-velocity extrapolation of a logged track."""
    return Forecast(int(track_id), model, np.asarray(times_s, float),
                    np.asarray(xy_m, float).reshape(-1, 2))


def ellipse_xy(mean_xy_m: Sequence[float], cov_m2: np.ndarray, n_sigma: float = 2.0,
               n: int = 24) -> np.ndarray:
    """(n, 2) points of the ``n_sigma`` ellipse ``(x - mu)^T S^-1 (x - mu) = n_sigma^2``
    (``mu + n_sigma L (cos a, sin a)`` with ``L = V sqrt(W)`` from ``S = V W V^T``, so
    ``L L^T = S``; a singular ``S`` gives a flat ellipse)."""
    S = np.asarray(cov_m2, dtype=float).reshape(2, 2)
    w, V = np.linalg.eigh(0.5 * (S + S.T))
    L = V * np.sqrt(np.clip(w, 0.0, None))
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.asarray(mean_xy_m, float) + n_sigma * (np.stack([np.cos(a), np.sin(a)], 1) @ L.T)
