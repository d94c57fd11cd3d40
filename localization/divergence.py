"""Divergence ("lost") detection from the filter's own measurement likelihood.

AMCL's random-particle recovery (*Probabilistic Robotics* table 8.3,
``recovery_alpha_slow`` / ``recovery_alpha_fast``) compares a short- and a long-term
average of the expected measurement likelihood: when the short one falls well
below the long one the scans stopped fitting the particle set, i.e. the robot is
not where the filter thinks (kidnapping, a wrong convergence). This monitor keeps
that signal as a yes/no decision, with averages of its own so AMCL's resets of
``w_slow`` / ``w_fast`` after each injection do not erase it:

* the statistic is the expected per-beam likelihood of the weighted set,
  ``q = (sum_i w_i p_i - 1) / B`` with ``p_i = 1 + sum_b pz^3`` (the AMCL weight of
  :mod:`apfnav.localization.field`) and ``B`` beams used, so a scan with fewer
  returns (a door, an open room) does not look like a worse fit;
* while the filter is converged: ``q_slow += alpha_slow (q - q_slow)``,
  ``q_fast += alpha_fast (q - q_fast)``, both starting at the first ``q``;
* after ``warmup`` updates, ``q_fast < ratio * q_slow`` for ``updates`` updates in a
  row is a divergence. A filter that is not converged has nothing to lose: the
  averages restart when it converges again.
"""

from __future__ import annotations

import math


class DivergenceMonitor:
    """``update(q, converged) -> bool`` (module docstring).

    Parameters
    ----------
    ratio : ``q_fast / q_slow`` below which an update counts as low (0 = never).
    alpha_slow, alpha_fast : the averages' rates per update, ``0 < slow < fast <= 1``.
    updates : low updates in a row that make a divergence.
    warmup : updates of a converged filter before any decision.
    """

    def __init__(self, ratio: float, alpha_slow: float = 0.05, alpha_fast: float = 0.5,
                 updates: int = 3, warmup: int = 5) -> None:
        if not 0.0 <= ratio < 1.0:
            raise ValueError(f"ratio must be in [0, 1), got {ratio!r}")
        if not 0.0 < alpha_slow < alpha_fast <= 1.0:
            raise ValueError(f"need 0 < alpha_slow < alpha_fast <= 1, got {alpha_slow!r}, "
                             f"{alpha_fast!r}")
        if updates < 1 or warmup < 1:
            raise ValueError(f"updates and warmup must be >= 1, got {updates}, {warmup}")
        self.ratio = float(ratio)
        self.alpha_slow = float(alpha_slow)
        self.alpha_fast = float(alpha_fast)
        self.updates = int(updates)
        self.warmup = int(warmup)
        self.reset()

    def reset(self) -> None:
        """Forget the averages (after a restart of the filter)."""
        self.q_slow = self.q_fast = float("nan")
        self._n = 0
        self._low = 0

    @property
    def fit_ratio(self) -> float:
        """``q_fast / q_slow`` (NaN before the first converged update)."""
        return self.q_fast / self.q_slow if self._n and self.q_slow > 0 else float("nan")

    def update(self, q: float, converged: bool) -> bool:
        """Feed one filter update's per-beam likelihood ``q``; True on a divergence
        (then the monitor restarts); a NaN ``q`` (no beams) is skipped."""
        if not converged:
            self.reset()
            return False
        q = float(q)
        if not math.isfinite(q):         # no beam to judge by: nothing learned
            return False
        if self._n == 0:
            self.q_slow = self.q_fast = q
        else:
            self.q_slow += self.alpha_slow * (q - self.q_slow)
            self.q_fast += self.alpha_fast * (q - self.q_fast)
        self._n += 1
        low = self.ratio > 0 and self._n > self.warmup and self.q_fast < self.ratio * self.q_slow
        self._low = self._low + 1 if low else 0
        if self._low >= self.updates:
            self.reset()
            return True
        return False
