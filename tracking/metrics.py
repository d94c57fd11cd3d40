"""Tracking and prediction metrics against ground truth (CLEAR-MOT style, simplified).

Per frame, truth objects and tracks are matched by minimum total distance
(``linear_sum_assignment``) within ``max_dist_m``. An *id switch* is a truth
object matched to a different track id than at its previous match (Bernardin &
Stiefelhagen 2008). Position RMSE is over matched pairs. ADE / FDE: mean
distance over the predicted steps / distance at the final step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from apfnav.tracking.tracker import Track
from scipy.optimize import linear_sum_assignment


@dataclass
class MotAccumulator:
    """Accumulates matches frame by frame."""

    max_dist_m: float = 0.75
    id_switches: int = 0
    matches: int = 0
    misses: int = 0
    false_tracks: int = 0
    sq_err: float = 0.0
    last_match: dict[int, int] = field(default_factory=dict)

    def update(self, truth: dict[int, np.ndarray], tracks: list[Track]) -> None:
        """Match ``truth`` (id -> (2,) position) against ``tracks`` for one frame."""
        tids = list(truth)
        if tids and tracks:
            T = np.array([truth[i] for i in tids])
            X = np.array([t.position for t in tracks])
            D = np.hypot(T[:, None, 0] - X[None, :, 0], T[:, None, 1] - X[None, :, 1])
            r, c = linear_sum_assignment(np.where(D <= self.max_dist_m, D, 1e9))
            pairs = [(i, j) for i, j in zip(r, c, strict=True) if D[i, j] <= self.max_dist_m]
        else:
            pairs = []
        for i, j in pairs:
            gid, tid = tids[i], tracks[j].id
            if gid in self.last_match and self.last_match[gid] != tid:
                self.id_switches += 1
            self.last_match[gid] = tid
            self.sq_err += float(D[i, j] ** 2)
            self.matches += 1
        self.misses += len(tids) - len(pairs)
        self.false_tracks += len(tracks) - len(pairs)

    @property
    def rmse_m(self) -> float:
        return float(np.sqrt(self.sq_err / self.matches)) if self.matches else float("nan")


def ade_fde(pred_xy: np.ndarray, true_xy: np.ndarray) -> tuple[float, float]:
    """Average and final displacement error (m) of (T, 2) predictions vs truth (steps 1..T)."""
    e = np.hypot(pred_xy[:, 0] - true_xy[:, 0], pred_xy[:, 1] - true_xy[:, 1])
    return float(e.mean()), float(e[-1])
