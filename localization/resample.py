"""Low-variance resampling and the KLD-sampling particle count.

* Low-variance (systematic) resampling: *Probabilistic Robotics* table 4.4; one
  uniform offset ``u ~ U[0, 1/n)``, pointers ``u + k/n`` into the cumulative weights
  (filterpy's ``systematic_resample``, vectorised with ``searchsorted`` and drawing
  from the given generator rather than the global one).
* KLD-sampling (Fox, "Adapting the sample size in particle filters through
  KLD-sampling", IJRR 2003, eq. 14): with ``k`` histogram bins occupied,
  ``n = (k - 1) / (2 eps) {1 - 2/(9(k-1)) + sqrt(2/(9(k-1))) z}^3`` samples bound the
  KL divergence by ``eps = pf_err`` with probability given by ``z``. As in AMCL's
  ``pf_resample_limit``, ``z`` is ``pf_z`` itself (Nav2 default 0.99), clamped to
  ``[min_particles, max_particles]``; ``k <= 1`` gives ``max_particles``.
"""

from __future__ import annotations

import numpy as np


def low_variance_resample(weights: np.ndarray, n: int, rng: np.random.Generator
                          ) -> np.ndarray:
    """(n,) indices drawn from ``weights`` (any positive scale) by systematic resampling."""
    w = np.asarray(weights, dtype=float)
    c = np.cumsum(w)
    if not (len(w) > 0 and np.isfinite(c[-1]) and c[-1] > 0):
        raise ValueError("weights must be finite, >= 0 and not all zero")
    positions = (rng.random() + np.arange(n)) / n * c[-1]
    return np.minimum(np.searchsorted(c, positions, side="right"), len(w) - 1)


def kld_limit(k: np.ndarray | int, pf_err: float, pf_z: float, min_particles: int,
              max_particles: int) -> np.ndarray:
    """KLD-sampling sample count for ``k`` occupied bins (module docstring), clamped."""
    k = np.asarray(k, dtype=float)
    km1 = np.maximum(k - 1.0, 1.0)
    b = 2.0 / (9.0 * km1)
    x = 1.0 - b + np.sqrt(b) * pf_z
    n = np.ceil(km1 / (2.0 * pf_err) * x ** 3)
    n = np.where(k <= 1, max_particles, n)
    return np.clip(n, min_particles, max_particles).astype(np.int64)


def pose_bins(poses: np.ndarray, bin_m: float = 0.5, bin_rad: float = np.radians(10.0)
              ) -> np.ndarray:
    """(N, 3) integer histogram bins of poses (AMCL's kd-tree cells: 0.5 m, 0.5 m, 10 deg)."""
    P = np.asarray(poses, dtype=float)
    return np.column_stack([np.floor(P[:, 0] / bin_m), np.floor(P[:, 1] / bin_m),
                            np.floor(P[:, 2] / bin_rad)]).astype(np.int64)


def kld_count(bins: np.ndarray, pf_err: float, pf_z: float, min_particles: int,
              max_particles: int) -> int:
    """How many of the drawn samples (in draw order) KLD-sampling keeps.

    ``bins`` is (M, 3) the bins of ``M = max_particles`` samples in the order they
    were drawn. AMCL draws one at a time and stops at the first count ``n`` with
    ``n > limit(k(n))``, ``k(n)`` the bins occupied by the first ``n``; this
    computes the same ``n`` in one pass (``max_particles`` if never).
    """
    m = len(bins)
    if m == 0:
        return 0
    b = np.asarray(bins, dtype=np.int64)
    lo = b.min(axis=0)
    span = b.max(axis=0) - lo + 1
    key = ((b[:, 0] - lo[0]) * span[1] + (b[:, 1] - lo[1])) * span[2] + (b[:, 2] - lo[2])
    _, first = np.unique(key, return_index=True)
    new = np.zeros(m, dtype=np.int64)
    new[first] = 1
    k = np.cumsum(new)                       # bins occupied by the first n samples
    n = np.arange(1, m + 1)
    stop = np.nonzero(n > kld_limit(k, pf_err, pf_z, min_particles, max_particles))[0]
    return int(n[stop[0]]) if len(stop) else m
