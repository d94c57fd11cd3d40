"""One predictor interface and a registry: ``tracking.prediction.model``.

* :class:`Predictor`: the protocol the session uses (learn, forget, counts,
  the earliest-collision query with its conflict window, the learned flow);
* ``markov``: :class:`apfnav.tracking.markov.MarkovPredictor` (learned chains);
* ``cv``: :class:`apfnav.tracking.cv.ConstantVelocityPredictor` (the peer);
* ``none``: :class:`NullPredictor`, predicts nothing (the safety layer alone).

``make_predictor(name, **kwargs)`` builds one by name; an unknown name raises
:class:`ValueError` listing the names. With a config,
``make_predictor(cfg.tracking.prediction.model, **cfg.predictor_kwargs())``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Protocol, runtime_checkable

import numpy as np
from apfnav.tracking.collision import CollisionPrediction
from apfnav.tracking.cv import ConstantVelocityPredictor
from apfnav.tracking.flow import FlowGrid, grid_shape
from apfnav.tracking.markov import MarkovPredictor
from apfnav.tracking.tracker import Track


@runtime_checkable
class Predictor(Protocol):
    """What the session needs of a motion predictor.

    Attributes: ``name`` (registry name), ``step_s`` (time resolution, s),
    ``cell_m`` (cell edge of :meth:`counts` and :meth:`flow_grid`, m).
    """

    name: str
    step_s: float
    cell_m: float

    def learn(self, tracks: Iterable[Track]) -> None:
        """Learn from the movers' histories since the last call (incremental)."""
        ...

    def forget(self, track_id: int) -> None:
        """Drop what belongs to one (deleted) track only."""
        ...

    def counts(self, track_id: int | None = None) -> np.ndarray:
        """(rows, cols, 9) transition counts, global or of one track (zeros if none)."""
        ...

    def predict_collision(self, robot_times_s: np.ndarray, robot_xy_m: np.ndarray,
                          robot_radius_m: float, tracks: Iterable[Track],
                          threshold: float = 0.3, horizon_s: float = 3.0,
                          clearance_m: float = 0.0) -> CollisionPrediction | None:
        """Earliest step (within ``horizon_s``) at which the probability of a confirmed
        track's centre inside the disc of ``robot_radius_m + track.radius_m`` around the
        robot's planned position (``robot_times_s`` (T,), ``robot_xy_m`` (T, 2)) reaches
        ``threshold``; ``window_s`` filled for the conflict disc of radius
        ``robot_radius_m + track.radius_m + clearance_m``. ``None``: no collision."""
        ...

    def flow_grid(self) -> FlowGrid:
        """Per-cell walker traffic the global model has seen."""
        ...


class NullPredictor:
    """The ``none`` model: learns nothing, predicts no collision.

    Parameters
    ----------
    bounds_m, cell_m: the grid of the (zero) counts and flow (m).
    step_s: nominal time resolution (s).
    """

    name = "none"

    def __init__(self, bounds_m: tuple[float, float, float, float], cell_m: float = 0.25,
                 step_s: float = 0.25) -> None:
        self.rows, self.cols = grid_shape(bounds_m, cell_m)
        if not (np.isfinite(step_s) and step_s > 0):
            raise ValueError(f"step_s must be > 0, got {step_s!r}")
        self.bounds_m = tuple(float(b) for b in bounds_m)
        self.cell_m, self.step_s = float(cell_m), float(step_s)

    def learn(self, tracks: Iterable[Track]) -> None:
        """Nothing to learn."""

    def forget(self, track_id: int) -> None:
        """Nothing to forget."""

    def counts(self, track_id: int | None = None) -> np.ndarray:
        """(rows, cols, 9) zeros."""
        return np.zeros((self.rows, self.cols, 9))

    def predict_collision(self, robot_times_s: np.ndarray, robot_xy_m: np.ndarray,
                          robot_radius_m: float, tracks: Iterable[Track],
                          threshold: float = 0.3, horizon_s: float = 3.0,
                          clearance_m: float = 0.0) -> CollisionPrediction | None:
        """Always ``None``."""
        return None

    def flow_grid(self) -> FlowGrid:
        """Zero traffic."""
        return FlowGrid(np.zeros((self.rows, self.cols)), self.cell_m,
                        (self.bounds_m[0], self.bounds_m[1]), self.step_s)


PREDICTORS: dict[str, Callable[..., Predictor]] = {
    "markov": MarkovPredictor,
    "cv": ConstantVelocityPredictor,
    "none": NullPredictor,
}
"""Registry: model name -> constructor."""


def make_predictor(name: str, **kwargs) -> Predictor:
    """Build the predictor registered as ``name`` with ``kwargs`` (its constructor's).

    Raises
    ------
    ValueError: unknown ``name`` (the message lists the registered names), or bad kwargs.
    """
    try:
        factory = PREDICTORS[name]
    except KeyError:
        raise ValueError(f"unknown prediction model {name!r}; choose one of "
                         f"{', '.join(sorted(PREDICTORS))}") from None
    return factory(**kwargs)
