"""AMCL: adaptive (KLD-sampling) Monte Carlo localization on a prior map.

Thrun, Burgard and Fox, *Probabilistic Robotics* (2005), table 8.4
(``Augmented_MCL``) with KLD-sampling (Fox 2003), as ROS/Nav2 ``nav2_amcl`` runs it:

1. **Gate** (``update_min_d`` / ``update_min_a``): the filter runs only after the
   odometry moved ``hypot(dx, dy) > update_min_d`` or ``|dtheta| > update_min_a``
   since the last filter update (or when forced: the first scan after an initial
   pose or global localization).
2. **Predict**: every particle moves by the odometry delta with the sample motion
   model (:mod:`apfnav.localization.motion`, ``alpha1..alpha5``).
3. **Correct**: weights ``*= 1 + sum pz^3`` of the likelihood field
   (:mod:`apfnav.localization.field`) over at most ``max_beams`` beams with a return,
   leaving out the beams the caller masks (those ending on tracked movers).
   The expected likelihood ``w_avg = sum w_i p_i`` feeds the long- and short-term
   averages ``w_slow += alpha_slow (w_avg - w_slow)``, ``w_fast += alpha_fast (w_avg -
   w_fast)`` (``recovery_alpha_slow`` / ``recovery_alpha_fast``; 0 = off).
4. **Resample** every ``resample_interval``-th update: ``max_particles`` draws by
   low-variance resampling, each replaced with probability
   ``max(0, 1 - w_fast / w_slow)`` by a pose uniform over the free space (recovery
   from kidnapping); the draws are shuffled and the first ``n`` kept, ``n`` the
   KLD-sampling count (:func:`apfnav.localization.resample.kld_count`). After an
   injection the averages restart (as in AMCL's ``pf_update_resample``).
5. **Estimate**: the mean and covariance of the heaviest cluster
   (:mod:`apfnav.localization.cluster`).

Frames: particles are base poses in the map frame; the odometry pose is in the
odom frame; :meth:`Amcl.map_to_odom` is the correction that maps one to the
other (what AMCL broadcasts as ``map -> odom``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from apfnav.localization.cluster import PoseEstimate, best_cluster
from apfnav.localization.divergence import DivergenceMonitor
from apfnav.localization.field import LikelihoodField
from apfnav.localization.motion import MOTION_MODELS
from apfnav.localization.resample import kld_count, low_variance_resample, pose_bins
from apfnav.localization.scan import Scan
from apfnav.robot.odometry import wrap_angle


@dataclass(frozen=True)
class AmclParams:
    """The filter's parameters, named and defaulted as Nav2's ``amcl`` node.

    min_particles, max_particles : KLD-sampling bounds (500, 2000).
    pf_err, pf_z : KLD-sampling error bound and quantile (0.05, 0.99).
    alpha1..alpha5 : motion-model noise (0.2 each; alpha5 only for ``omnidirectional``).
    robot_model_type : ``differential`` or ``omnidirectional``.
    z_hit, z_rand, sigma_hit, laser_likelihood_max_dist : likelihood field
        (0.5, 0.5, 0.2 m, 2.0 m).
    max_beams : beams per update (60).
    laser_min_range, laser_max_range : beam range limits (m); -1 = the sensor's
        (Nav2 defaults -1.0 and 100.0; the model's ``z_rand / range_max`` uses the max).
    update_min_d, update_min_a : motion gate (0.25 m, 0.2 rad).
    resample_interval : updates per resampling (1).
    recovery_alpha_slow, recovery_alpha_fast : random-particle recovery (0.0, 0.0;
        Nav2 suggests 0.001 and 0.1).
    lost_beam_fit, lost_updates, fit_distance_m : not in Nav2 (which offers the
        ``reinitialize_global_localization`` service instead): when the share of used
        beams ending within ``fit_distance_m`` of an occupied cell, seen from the
        estimate, stays below ``lost_beam_fit`` for ``lost_updates`` updates in a row,
        the filter declares itself lost and restarts with global localization
        (0.0 = off).
    lost_likelihood_ratio, lost_alpha_slow, lost_alpha_fast : not in Nav2: the same
        restart when the short-term average of the filter's expected per-beam
        likelihood falls below ``lost_likelihood_ratio`` times its long-term average
        for ``lost_updates`` updates (:mod:`apfnav.localization.divergence`; 0.0 = off).
    """

    min_particles: int = 500
    max_particles: int = 2000
    pf_err: float = 0.05
    pf_z: float = 0.99
    alpha1: float = 0.2
    alpha2: float = 0.2
    alpha3: float = 0.2
    alpha4: float = 0.2
    alpha5: float = 0.2
    robot_model_type: str = "differential"
    z_hit: float = 0.5
    z_rand: float = 0.5
    sigma_hit: float = 0.2
    laser_likelihood_max_dist: float = 2.0
    max_beams: int = 60
    laser_min_range: float = -1.0
    laser_max_range: float = 100.0
    update_min_d: float = 0.25
    update_min_a: float = 0.2
    resample_interval: int = 1
    recovery_alpha_slow: float = 0.0
    recovery_alpha_fast: float = 0.0
    lost_beam_fit: float = 0.0
    lost_updates: int = 3
    fit_distance_m: float = 0.2
    lost_likelihood_ratio: float = 0.0
    lost_alpha_slow: float = 0.05
    lost_alpha_fast: float = 0.5

    def __post_init__(self) -> None:
        if not (1 <= self.min_particles <= self.max_particles):
            raise ValueError(f"need 1 <= min_particles <= max_particles, got "
                             f"{self.min_particles}, {self.max_particles}")
        if not (0 < self.pf_err < 1):
            raise ValueError(f"pf_err must be in (0, 1), got {self.pf_err!r}")
        if not (math.isfinite(self.pf_z) and self.pf_z > 0):
            raise ValueError(f"pf_z must be > 0, got {self.pf_z!r}")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name.startswith("alpha") and not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{f.name} must be >= 0, got {v!r}")
        if self.robot_model_type not in MOTION_MODELS:
            raise ValueError(f"robot_model_type {self.robot_model_type!r} unknown; one of "
                             f"{sorted(MOTION_MODELS)}")
        if self.max_beams < 1:
            raise ValueError(f"max_beams must be >= 1, got {self.max_beams}")
        if self.resample_interval < 1:
            raise ValueError(f"resample_interval must be >= 1, got {self.resample_interval}")
        for name in ("update_min_d", "update_min_a"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not (0 <= self.lost_beam_fit <= 1):
            raise ValueError(f"lost_beam_fit must be in [0, 1], got {self.lost_beam_fit!r}")
        if self.lost_updates < 1:
            raise ValueError(f"lost_updates must be >= 1, got {self.lost_updates}")
        if not self.fit_distance_m > 0:
            raise ValueError(f"fit_distance_m must be > 0, got {self.fit_distance_m!r}")
        if not (0 <= self.lost_likelihood_ratio < 1):
            raise ValueError(f"lost_likelihood_ratio must be in [0, 1), got "
                             f"{self.lost_likelihood_ratio!r}")
        if not (0 < self.lost_alpha_slow < self.lost_alpha_fast <= 1):
            raise ValueError(f"need 0 < lost_alpha_slow < lost_alpha_fast <= 1, got "
                             f"{self.lost_alpha_slow!r}, {self.lost_alpha_fast!r}")
        for name in ("recovery_alpha_slow", "recovery_alpha_fast"):
            if not (0 <= getattr(self, name) <= 1):
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)!r}")

    @property
    def alphas(self) -> tuple[float, float, float, float, float]:
        return (self.alpha1, self.alpha2, self.alpha3, self.alpha4, self.alpha5)


class Amcl:
    """The particle filter (module docstring).

    Parameters
    ----------
    field : the likelihood field of the prior map.
    params : :class:`AmclParams`.
    rng : the session's generator (or a child of it).

    Start it with :meth:`set_initial_pose` or :meth:`global_localization`, then
    call :meth:`update` with each odometry pose and scan.
    """

    def __init__(self, field: LikelihoodField, params: AmclParams | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.field = field
        self.params = params if params is not None else AmclParams()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self._motion = MOTION_MODELS[self.params.robot_model_type]
        self.particles = np.zeros((0, 3))
        """(N, 3) particle poses ``(x_m, y_m, theta_rad)`` in the map frame."""
        self.weights = np.zeros(0)
        """(N,) normalised weights."""
        self.w_slow = 0.0
        self.w_fast = 0.0
        self.random_fraction = 0.0
        """Share of the last resampling's draws that were random poses (kidnap signal)."""
        self.updates = 0
        """Filter updates (predict + correct) so far."""
        self.beam_fit = float("nan")
        """Share of the last update's beams that end near a wall, seen from the estimate."""
        self.lost_events = 0
        """How often the filter declared itself lost and restarted globally."""
        self.lost_reason: str | None = None
        """Why the filter last declared itself lost (``beam_fit`` or ``likelihood``)."""
        self.beam_likelihood = float("nan")
        """The last update's expected per-beam likelihood ``(sum w_i p_i - 1) / B``."""
        pr = self.params
        self.divergence = DivergenceMonitor(pr.lost_likelihood_ratio, pr.lost_alpha_slow,
                                            pr.lost_alpha_fast, pr.lost_updates)
        self._low_fit = 0
        self._odom_ref: np.ndarray | None = None   # odom pose at the last filter update
        self._force = True
        self._resample_count = 0
        self._estimate: PoseEstimate | None = None

    # ---------------------------------------------------------------- start
    def set_initial_pose(self, mean_xyt: np.ndarray, cov: np.ndarray) -> None:
        """``max_particles`` particles from ``N(mean, cov)`` (cov (3, 3) or (3,) variances;
        m^2 and rad^2), as AMCL's ``initialpose``. The next :meth:`update` is forced."""
        mean = np.asarray(mean_xyt, dtype=float).reshape(3)
        C = np.asarray(cov, dtype=float)
        C = np.diag(C) if C.ndim == 1 else C
        if C.shape != (3, 3) or not np.all(np.isfinite(C)):
            raise ValueError(f"cov must be (3, 3) or (3,), got shape {C.shape}")
        n = self.params.max_particles
        P = self.rng.multivariate_normal(mean, C, size=n, method="cholesky"
                                         if np.all(np.linalg.eigvalsh(C) > 0) else "eigh")
        P[:, 2] = wrap_angle(P[:, 2])
        self._reset(P)

    def global_localization(self) -> None:
        """``max_particles`` particles uniform over the free space and heading."""
        self._reset(self.field.sample_free_poses(self.params.max_particles, self.rng))

    def _reset(self, P: np.ndarray) -> None:
        self.particles = P
        self.weights = np.full(len(P), 1.0 / len(P))
        self.w_slow = self.w_fast = 0.0
        self.random_fraction = 0.0
        self._force = True
        self._odom_ref = None
        self._estimate = None
        self._low_fit = 0
        if hasattr(self, "divergence"):
            self.divergence.reset()

    # --------------------------------------------------------------- update
    def update(self, odom_xyt: np.ndarray, scan: Scan | None,
               exclude: np.ndarray | None = None) -> bool:
        """One filter step at odometry pose ``odom_xyt`` (odom frame) with ``scan``.

        Parameters
        ----------
        odom_xyt : (3,) the odometry pose when the scan was taken.
        scan : the scan, or ``None`` (then nothing happens; the reference pose is kept).
        exclude : (B,) bool, beams to leave out (e.g. ending on tracked movers).

        Returns
        -------
        True when the filter ran (motion gate passed or forced), else False.
        """
        if len(self.particles) == 0:
            raise RuntimeError("Amcl.update before set_initial_pose/global_localization")
        odom = np.asarray(odom_xyt, dtype=float).reshape(3)
        if scan is None:
            return False
        if self._odom_ref is None:
            self._odom_ref = odom.copy()
        d = odom - self._odom_ref
        moved = (math.hypot(d[0], d[1]) > self.params.update_min_d
                 or abs(float(wrap_angle(d[2]))) > self.params.update_min_a)
        if not (moved or self._force):
            return False
        pr = self.params
        if moved:
            self.particles = self._motion(self.particles, self._odom_ref, odom, pr.alphas,
                                          self.rng)
        self._odom_ref = odom.copy()
        self._force = False
        self._correct(scan, exclude)
        self._resample_count += 1
        if self._resample_count % pr.resample_interval == 0:
            self._resample()
        self._estimate = None
        self.updates += 1
        self._check_lost(scan, exclude)
        return True

    def _check_lost(self, scan: Scan, exclude: np.ndarray | None) -> None:
        pr = self.params
        # only a converged filter can be lost; a global search is left to converge
        converged = self.converged
        diverged = self.divergence.update(self.beam_likelihood, converged)
        idx = self.usable_beams(scan, exclude)
        low_fit = False
        if len(idx) >= 10:             # too little in view to judge otherwise
            sub = Scan(scan.ranges_m[idx], scan.angles_rad[idx], scan.range_min_m,
                       scan.range_max_m, scan.sensor_in_base)
            col, row = self.field.cells(sub.endpoints(self.pose))
            inside = ((col >= 0) & (col < self.field.cols) & (row >= 0)
                      & (row < self.field.rows))
            d = np.full(len(idx), np.inf)
            d[inside] = self.field.distance_m[row[inside], col[inside]]
            self.beam_fit = float(np.mean(d <= pr.fit_distance_m))
            if pr.lost_beam_fit > 0:
                low = self.beam_fit < pr.lost_beam_fit and converged
                self._low_fit = self._low_fit + 1 if low else 0
                low_fit = self._low_fit >= pr.lost_updates
        if low_fit or diverged:
            self.lost_reason = "beam_fit" if low_fit else "likelihood"
            self.lost_events += 1
            odom_ref = self._odom_ref
            self.global_localization()
            self._odom_ref = odom_ref

    def usable_beams(self, scan: Scan, exclude: np.ndarray | None = None) -> np.ndarray:
        """Indices of the (at most ``max_beams``) beams the update uses: a return inside
        the range limits, not excluded, spread evenly over the scan."""
        pr = self.params
        rmin = scan.range_min_m if pr.laser_min_range < 0 else pr.laser_min_range
        rmax = scan.range_max_m if pr.laser_max_range < 0 else pr.laser_max_range
        r = scan.ranges_m
        ok = np.isfinite(r) & (r >= rmin) & (r < rmax)
        if exclude is not None:
            ok &= ~np.asarray(exclude, dtype=bool)
        idx = np.nonzero(ok)[0]
        if len(idx) > pr.max_beams:
            pick = np.round(np.arange(pr.max_beams) * (len(idx) - 1)
                            / max(pr.max_beams - 1, 1)).astype(int)
            idx = idx[pick]
        return idx

    def _correct(self, scan: Scan, exclude: np.ndarray | None) -> None:
        idx = self.usable_beams(scan, exclude)
        p = self.field.weights(self.particles, scan.ranges_m[idx], scan.angles_rad[idx],
                               scan.sensor_in_base)
        w = self.weights * p
        total = float(w.sum())
        self.beam_likelihood = (total - 1.0) / len(idx) if len(idx) else float("nan")
        # w_avg: the expected measurement likelihood sum_i w_i p_i (weights normalised).
        # AMCL divides this by the sample count once more, which makes w_slow / w_fast
        # jump whenever KLD-sampling changes the count (a spurious "kidnap" when it
        # grows, none when it shrinks); Probabilistic Robotics tab. 8.3 has no such factor.
        w_avg = total
        pr = self.params
        if self.w_slow == 0.0:
            self.w_slow = w_avg
        else:
            self.w_slow += pr.recovery_alpha_slow * (w_avg - self.w_slow)
        if self.w_fast == 0.0:
            self.w_fast = w_avg
        else:
            self.w_fast += pr.recovery_alpha_fast * (w_avg - self.w_fast)
        self.weights = w / total if total > 0 else np.full(len(w), 1.0 / len(w))

    def _resample(self) -> None:
        pr = self.params
        m = pr.max_particles
        idx = low_variance_resample(self.weights, m, self.rng)
        draws = self.particles[self.rng.permutation(idx)]
        w_diff = 0.0
        if pr.recovery_alpha_slow > 0 and pr.recovery_alpha_fast > 0 and self.w_slow > 0:
            w_diff = max(0.0, 1.0 - self.w_fast / self.w_slow)
        rnd = self.rng.random(m) < w_diff
        if rnd.any():
            draws[rnd] = self.field.sample_free_poses(int(rnd.sum()), self.rng)
        n = kld_count(pose_bins(draws), pr.pf_err, pr.pf_z, pr.min_particles, m)
        self.particles = draws[:n]
        self.weights = np.full(n, 1.0 / n)
        self.random_fraction = float(rnd.mean())
        if w_diff > 0.0:
            self.w_slow = self.w_fast = 0.0

    # ------------------------------------------------------------- estimate
    @property
    def estimate(self) -> PoseEstimate:
        """Mean and covariance of the heaviest cluster (cached until the next update)."""
        if self._estimate is None:
            if len(self.particles) == 0:
                raise RuntimeError("no particles: set an initial pose first")
            self._estimate = best_cluster(self.particles, self.weights)
        return self._estimate

    @property
    def pose(self) -> np.ndarray:
        """(3,) the estimated base pose in the map frame."""
        return self.estimate.mean

    @property
    def converged(self) -> bool:
        """True when the heaviest cluster holds most of the weight (> 0.5) and its
        position spread ``sqrt(var x + var y)`` is under 0.5 m (AMCL's
        ``dist_threshold``)."""
        est = self.estimate
        return est.weight > 0.5 and float(est.cov[0, 0] + est.cov[1, 1]) < 0.25

    @property
    def n_particles(self) -> int:
        return len(self.particles)

    def map_to_odom(self, odom_xyt: np.ndarray) -> np.ndarray:
        """(3,) the ``map -> odom`` transform ``T`` with ``T * odom = estimate`` at the
        odometry pose of the last update (``odom_xyt``): compose it with later
        odometry poses (:func:`compose`) to get the localized pose between updates."""
        return relative(self.pose, odom_xyt)

    @property
    def odom_reference(self) -> np.ndarray | None:
        """The odometry pose of the last filter update (``None`` before the first)."""
        return None if self._odom_ref is None else self._odom_ref.copy()


def compose(T_xyt: np.ndarray, pose_xyt: np.ndarray) -> np.ndarray:
    """(3,) ``T * pose`` for planar transforms ``(x, y, theta)``."""
    x, y, th = (float(v) for v in T_xyt)
    c, s = math.cos(th), math.sin(th)
    p = np.asarray(pose_xyt, dtype=float)
    return np.array([x + c * p[0] - s * p[1], y + s * p[0] + c * p[1],
                     float(wrap_angle(th + p[2]))])


def relative(est_xyt: np.ndarray, odom_xyt: np.ndarray) -> np.ndarray:
    """(3,) the planar transform ``T`` with ``T * odom = est`` (the inverse of
    :func:`compose` in its first argument): ``theta = wrap(est_theta - odom_theta)``,
    ``t = est_xy - R(theta) odom_xy``."""
    est = np.asarray(est_xyt, dtype=float)
    o = np.asarray(odom_xyt, dtype=float)
    th = float(wrap_angle(est[2] - o[2]))
    c, s = math.cos(th), math.sin(th)
    return np.array([est[0] - (c * o[0] - s * o[1]), est[1] - (s * o[0] + c * o[1]), th])
