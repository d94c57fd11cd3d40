"""The pose estimate: the mean of the heaviest particle cluster.

As AMCL (``pf_cluster_stats``): particles are binned in the KLD histogram cells
(0.5 m x 0.5 m x 10 deg), adjacent occupied cells (26-neighbourhood, heading
periodic) form clusters, and the estimate is the weighted mean and covariance of
the cluster with the largest total weight. Heading: circular mean
``atan2(sum w sin, sum w cos)``; its variance ``-2 ln R`` (``R`` the mean
resultant length) -- AMCL's ``1 - R`` is small-angle equivalent to half that.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from apfnav.localization.resample import pose_bins
from apfnav.robot.odometry import wrap_angle
from scipy import ndimage


@dataclass(frozen=True)
class PoseEstimate:
    """mean : (3,) ``(x_m, y_m, theta_rad)``; cov : (3, 3); weight : the cluster's
    share of the total weight; clusters : how many clusters there are."""

    mean: np.ndarray
    cov: np.ndarray
    weight: float
    clusters: int


def weighted_pose_stats(poses: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean (3,) and covariance (3, 3) of poses (circular in heading)."""
    w = np.asarray(w, dtype=float)
    w = w / w.sum()
    c, s = (w * np.cos(poses[:, 2])).sum(), (w * np.sin(poses[:, 2])).sum()
    th = float(np.arctan2(s, c))
    mean = np.array([(w * poses[:, 0]).sum(), (w * poses[:, 1]).sum(), th])
    d = poses - mean
    d[:, 2] = wrap_angle(d[:, 2])
    cov = (d * w[:, None]).T @ d
    R = max(float(np.hypot(c, s)), 1e-12)
    cov[2, 2] = max(-2.0 * np.log(R), 0.0)
    return mean, cov


def best_cluster(poses: np.ndarray, weights: np.ndarray, bin_m: float = 0.5,
                 bin_rad: float = np.radians(10.0)) -> PoseEstimate:
    """:class:`PoseEstimate` of the heaviest cluster (module docstring)."""
    P = np.asarray(poses, dtype=float)
    w = np.asarray(weights, dtype=float)
    b = pose_bins(P, bin_m, bin_rad)
    n_th = int(round(2.0 * np.pi / bin_rad))
    b[:, 2] %= n_th
    lo = b[:, :2].min(axis=0)
    b[:, :2] -= lo
    shape = (int(b[:, 0].max()) + 1, int(b[:, 1].max()) + 1, n_th)
    occ = np.zeros(shape, dtype=bool)
    occ[b[:, 0], b[:, 1], b[:, 2]] = True
    # rotate heading so an empty heading slice (if any) is at the seam: clusters that
    # straddle +-180 deg stay whole
    empty = np.nonzero(~occ.any(axis=(0, 1)))[0]
    shift = 0 if len(empty) == 0 else -int(empty[0])
    occ = np.roll(occ, shift, axis=2)
    labels, n = ndimage.label(occ, structure=np.ones((3, 3, 3), dtype=bool))
    lab = labels[b[:, 0], b[:, 1], (b[:, 2] + shift) % n_th]
    if len(empty) == 0 and n > 1:
        # no empty slice: merge labels touching across the seam
        first, last = labels[:, :, 0], labels[:, :, -1]
        pad = np.pad(last, 1)
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                nb = pad[1 + dx:1 + dx + shape[0], 1 + dy:1 + dy + shape[1]]
                pairs = (first > 0) & (nb > 0)
                for a, c in set(zip(first[pairs].tolist(), nb[pairs].tolist(), strict=True)):
                    lab[lab == c] = a
    sums = np.bincount(lab, weights=w)
    best = int(np.argmax(sums))
    sel = lab == best
    mean, cov = weighted_pose_stats(P[sel], w[sel])
    n_clusters = int(np.count_nonzero(sums > 0))
    return PoseEstimate(mean, cov, float(sums[best] / w.sum()), n_clusters)
