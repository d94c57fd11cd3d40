"""Multi-target tracker: constant-velocity Kalman filters, Mahalanobis gating, GNN.

Per track a constant-velocity Kalman filter with state ``x = [x, vx, y, vy]``
(m, m/s), run with filterpy's functional ``predict`` / ``update`` on the
:class:`Track`'s own ``x`` and ``P`` (the track is the one owner of its state),
and textbook symbols:

* ``F(dt) = blockdiag([[1, dt], [0, 1]] x 2)``: constant velocity;
* ``Q(dt) = Q_discrete_white_noise(dim=2, dt, var=accel_sigma^2, block_size=2)``:
  piecewise-constant white acceleration, ``G G^T var`` with ``G = [dt^2/2, dt]``;
* ``H = [[1, 0, 0, 0], [0, 0, 1, 0]]``, set by hand (filterpy's ``kinematic_kf``
  builds a wrong ``H`` for ``dim > 1``: filterpy issues #206 / #229);
* coasting: a confirmed track whose predicted position the sensor cannot see
  (the ``observable`` predicate of :meth:`MultiTargetTracker.update` is false)
  is predicted with ``Q(dt, coast_process_noise_m_s2)`` instead: a person out
  of view may turn, stop or speed up, so its uncertainty grows like that of a
  manoeuvring body, not of a confident straight line;
* ``R`` per detection, from :func:`apfnav.tracking.noise.measurement_covariance`,
  plus ``(r_track - r_det)^2 I`` when the detection is narrower than the track
  (partial view behind an occluder: the centre is uncertain by the unseen width);
* filterpy's update uses the Joseph form
  ``P = (I - K H) P (I - K H)^T + K R K^T``, which stays symmetric positive
  definite even with a rounded gain.

Association (Stone Soup / SORT style): the squared Mahalanobis distance
``d^2 = nu^T S^-1 nu``, ``S = H P H^T + R``, gated at the chi-square quantile
``chi2.ppf(gate_probability, 2)`` (9.21 for 0.99), then global nearest
neighbour: ``scipy.optimize.linear_sum_assignment`` on ``d^2`` with gated
pairs forbidden. A second stage (manoeuvres, e.g. a sharp turn the constant-
velocity model does not expect) gives each confirmed track left without a
detection the nearest unassigned one within ``reacquire_dist_m``, after
scaling its covariance by ``d^2 / gate`` (fading memory) so the update trusts
the measurement.

Life cycle: a detection that no track takes (and that lies outside every
confirmed track's gate and does not overlap a track's disc by more than half
the radii sum) starts a tentative track; of two tracks that close, the one with
fewer hits is deleted (one body); a track is confirmed after
``confirm_hits`` hits; a tentative track dies after ``tentative_max_misses``
consecutive misses, a confirmed one after ``delete_misses`` consecutive misses or
when the trace of its position covariance exceeds ``max_cov_trace_m2``.
``dt`` is the difference of the frame timestamps, so irregular frames are fine.

Motion test (:func:`is_moving`, :meth:`MultiTargetTracker.moving_tracks`): a
confirmed track counts as a mover (predicted and learned by the Markov chain,
not mapped) only when its filtered position moved over the last
``motion_window_s`` by more than its noise explains,
``|p(t) - p(t - T)| > max(min_displacement_m, k sigma)`` with ``sigma^2`` the
largest eigenvalue of the sum of the two position covariances, and its speed
exceeds ``min_speed_m_s``. A wall seen from a drifting pose makes a track that
jitters in place (and may have a velocity estimate of a few tenths of m/s for a
frame or two); it does not move by ``min_displacement_m`` over a second.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from apfnav.tracking.detect import Detection
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import predict as kf_predict
from filterpy.kalman import update as kf_update
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

H_CV = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
"""Measurement matrix of the constant-velocity state [x, vx, y, vy] (position only)."""


def cv_transition(dt_s: float) -> np.ndarray:
    """4x4 constant-velocity transition ``F(dt)`` for state [x, vx, y, vy]."""
    F = np.eye(4)
    F[0, 1] = F[2, 3] = dt_s
    return F


def cv_process_noise(dt_s: float, process_noise_m_s2: float) -> np.ndarray:
    """4x4 ``Q(dt)``: ``Q_discrete_white_noise(dim=2, dt, var=sigma_a^2, block_size=2)``."""
    return Q_discrete_white_noise(dim=2, dt=dt_s, var=process_noise_m_s2**2, block_size=2)


@dataclass
class TrackerParams:
    """Tracker settings.

    Attributes
    ----------
    process_noise_m_s2: white-acceleration standard deviation of the motion model (m/s^2).
    gate_probability: chi-square gate probability (2 dof).
    confirm_hits: hits before a tentative track is confirmed (M).
    tentative_max_misses: consecutive misses that delete a tentative track.
    delete_misses: consecutive misses that delete a confirmed track (K).
    max_cov_trace_m2: delete a track when trace of its position covariance exceeds this.
    init_speed_sigma_m_s: initial velocity standard deviation of a new track (m/s).
    radius_alpha: exponential smoothing factor of the track radius.
    max_history: history entries kept per track (oldest dropped).
    reacquire_dist_m: second-stage association distance for confirmed tracks
        that fail the gate (a manoeuvre); 0 disables.
    partial_view_inflation: a detection narrower than the track (a partly
        occluded body) gets ``R + (r_track - r_det)^2 I``; the radius is then not updated.
    coast_process_noise_m_s2: white-acceleration standard deviation (m/s^2) used
        to predict a confirmed track its sensor cannot see (coasting), ``>=
        process_noise_m_s2``. Default 0.5, the same as ``process_noise_m_s2``: no
        inflation, because with today's avoidance (which does not yet act on the
        spread) 0.7 and 1.0 made ``configs/demo.yaml`` collide (measured
        2026-12-15: the coasting walker's prediction spreads below the collision
        threshold and its track is lost). 1.0 is the physical value (a walker
        turning a corner at 1 m/s on a 1 m radius, ``v^2 / r``, or stopping from
        1 m/s in 1 s): use it with an uncertainty-aware safety layer. With
        ``max_cov_trace_m2 = 2`` an unseen track then lives about 1.4 s past its
        last detection (position variance ``sigma_a^2 t^4 / 4`` per axis).
    motion_window_s: time window ``T`` of the motion test (s).
    min_displacement_m: displacement over ``T`` a mover must exceed (m).
    motion_sigma_k: ``k``: the displacement must also exceed ``k`` standard
        deviations of the two positions' combined uncertainty.
    min_speed_m_s: a mover's filtered speed must also exceed this (m/s).
    """

    process_noise_m_s2: float = 0.5
    gate_probability: float = 0.99
    confirm_hits: int = 3
    tentative_max_misses: int = 2
    delete_misses: int = 10
    max_cov_trace_m2: float = 2.0
    init_speed_sigma_m_s: float = 1.0
    radius_alpha: float = 0.2
    max_history: int = 2000
    reacquire_dist_m: float = 0.5
    partial_view_inflation: bool = True
    coast_process_noise_m_s2: float = 0.5
    motion_window_s: float = 1.0
    min_displacement_m: float = 0.15
    motion_sigma_k: float = 3.0
    min_speed_m_s: float = 0.15

    def validate(self) -> None:
        if not 0.0 < self.gate_probability < 1.0:
            raise ValueError(f"gate_probability must be in (0, 1), got {self.gate_probability}")
        for name in ("confirm_hits", "tentative_max_misses", "delete_misses", "max_history"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("process_noise_m_s2", "max_cov_trace_m2", "init_speed_sigma_m_s",
                     "coast_process_noise_m_s2", "motion_window_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        for name in ("min_displacement_m", "motion_sigma_k", "min_speed_m_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v!r}")
        if self.coast_process_noise_m_s2 < self.process_noise_m_s2:
            raise ValueError(f"coast_process_noise_m_s2 ({self.coast_process_noise_m_s2}) must "
                             f"be >= process_noise_m_s2 ({self.process_noise_m_s2})")
        if not 0.0 < self.radius_alpha <= 1.0:
            raise ValueError(f"radius_alpha must be in (0, 1], got {self.radius_alpha}")


@dataclass
class Track:
    """A tracked obstacle.

    Attributes
    ----------
    id: unique, increasing from 1.
    x: (4,) state [x, vx, y, vy] (m, m/s).
    P: (4, 4) state covariance.
    age: frames since birth; hits: frames with a detection;
    misses: consecutive frames without one; confirmed: passed ``confirm_hits``.
    history: (t_s, x_m, y_m) of the filtered position at every hit.
    radius_m: smoothed detection radius (m).
    t_s: time of the state (s).
    coasting: the last prediction was made unseen (coast process noise).
    history_var_m2: largest position-covariance eigenvalue (m^2) at each history entry
        (same length as ``history``; used by the motion test).

    ``x`` and ``P`` are the filter state itself: the tracker updates them in place
    of a separate filter object (one owner).
    """

    id: int
    x: np.ndarray
    P: np.ndarray
    age: int = 1
    hits: int = 1
    misses: int = 0
    confirmed: bool = False
    history: list[tuple[float, float, float]] = field(default_factory=list)
    radius_m: float = 0.2
    t_s: float = 0.0
    coasting: bool = False
    history_var_m2: list[float] = field(default_factory=list, repr=False)

    @property
    def position(self) -> np.ndarray:
        """(2,) position (m)."""
        return np.array([self.x[0], self.x[2]])

    @property
    def velocity(self) -> np.ndarray:
        """(2,) velocity (m/s)."""
        return np.array([self.x[1], self.x[3]])

    @property
    def position_covariance(self) -> np.ndarray:
        """(2, 2) position covariance (m^2)."""
        return self.P[np.ix_([0, 2], [0, 2])]

    @property
    def velocity_covariance(self) -> np.ndarray:
        """(2, 2) velocity covariance (m^2/s^2)."""
        return self.P[np.ix_([1, 3], [1, 3])]


def max_position_variance(P: np.ndarray) -> float:
    """Largest eigenvalue (m^2) of the position block of a 4x4 ``[x, vx, y, vy]``
    covariance: ``(a + c) / 2 + sqrt(((a - c) / 2)^2 + b^2)`` (closed-form 2x2)."""
    a, b, c = float(P[0, 0]), float(P[0, 2]), float(P[2, 2])
    return 0.5 * (a + c) + math.sqrt(0.25 * (a - c) ** 2 + b * b)


def is_static(track: Track, params: TrackerParams) -> bool:
    """A confirmed track that may be mapped as a static object.

    With a whole motion window (``motion_window_s``) of history: it shows no motion
    (:func:`is_moving` false). Younger: its speed estimate is at most
    ``min_speed_m_s`` -- a box that appears is mapped within a few frames, while a
    walker confirmed a moment ago (its Kalman velocity already above the floor) is
    not written into the map before the motion test can judge it.
    """
    if not track.confirmed:
        return False
    span = (track.history[-1][0] - track.history[0][0]) if len(track.history) >= 2 else 0.0
    if span >= params.motion_window_s - 1e-9:
        return not is_moving(track, params)
    return float(np.hypot(*track.velocity)) <= params.min_speed_m_s


def is_moving(track: Track, params: TrackerParams) -> bool:
    """The motion test (module docstring): has a confirmed track shown motion?

    Over the window ``w = min(T, span)`` of the track's history (``T =
    params.motion_window_s``; at least ``T / 2`` of history is required), with
    ``p1`` the latest history position and ``p0`` the one at ``t1 - w``
    (interpolated), the track moves when

        |p1 - p0| > max(min_displacement_m * w / T, k sqrt(s0^2 + s1^2))

    and ``|v| > min_speed_m_s``; ``s^2`` is the largest eigenvalue of the position
    covariance at each end (``Track.history_var_m2``; the current one when the
    history does not record it). Tentative tracks never move.

    Parameters
    ----------
    track: the track; ``history`` entries are (t_s, x_m, y_m).
    params: :class:`TrackerParams` (``motion_window_s``, ``min_displacement_m``,
        ``motion_sigma_k``, ``min_speed_m_s``).
    """
    if not track.confirmed or len(track.history) < 2:
        return False
    if not float(np.hypot(*track.velocity)) > params.min_speed_m_s:
        return False
    h = np.asarray(track.history, dtype=float)
    T = params.motion_window_s
    t1 = h[-1, 0]
    w = min(T, t1 - h[0, 0])
    if w < 0.5 * T - 1e-9:
        return False
    t0 = t1 - w
    p0 = np.array([np.interp(t0, h[:, 0], h[:, 1]), np.interp(t0, h[:, 0], h[:, 2])])
    disp = float(np.hypot(*(h[-1, 1:] - p0)))
    if len(track.history_var_m2) == len(track.history):
        var = np.asarray(track.history_var_m2)
        v0 = float(np.interp(t0, h[:, 0], var))
        v1 = float(var[-1])
    else:
        v0 = v1 = max_position_variance(track.P)
    need = max(params.min_displacement_m * w / T,
               params.motion_sigma_k * math.sqrt(max(v0 + v1, 0.0)))
    return disp > need


class MultiTargetTracker:
    """Global-nearest-neighbour multi-target tracker (see the module docstring)."""

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.params = params if params is not None else TrackerParams()
        self.params.validate()
        self.gate_d2 = float(chi2.ppf(self.params.gate_probability, df=2))
        self.tracks: list[Track] = []
        self.deleted: list[Track] = []
        """Tracks deleted by the most recent :meth:`update`."""
        self.t_s: float | None = None
        self._next_id = 1
        self._det_radii: np.ndarray | None = None

    @property
    def confirmed_tracks(self) -> list[Track]:
        return [t for t in self.tracks if t.confirmed]

    def moving_tracks(self, tracks: list[Track] | None = None) -> list[Track]:
        """The confirmed tracks that pass the motion test (:func:`is_moving`).

        These are the movers: predicted and learned by the Markov chain, not mapped.
        ``tracks`` defaults to the current tracks.
        """
        src = self.tracks if tracks is None else tracks
        return [t for t in src if is_moving(t, self.params)]

    @property
    def next_id(self) -> int:
        """Id the next new track will get."""
        return self._next_id

    @property
    def tracks_created(self) -> int:
        """Tracks created so far (tentative ones included)."""
        return self._next_id - 1

    def update(self, detections: list[Detection], t_s: float,
               observable: Callable[[np.ndarray], bool] | None = None) -> list[Track]:
        """Predict every track to ``t_s``, associate ``detections``, update, manage life cycle.

        Parameters
        ----------
        detections: this frame's detections (may be empty: every track coasts).
        t_s: frame time (s); must not decrease.
        observable: optional predicate on a predicted position (2,) in m: could the
            sensor have seen a body there (inside the field of view and the valid
            range)? A confirmed track that is not observable and not detected
            coasts without counting a miss (detection probability 0 there); it is
            still deleted when its covariance trace passes ``max_cov_trace_m2``.
            ``None``: every track is observable.

        Returns
        -------
        Current tracks (tentative and confirmed), by id.
        """
        if not np.isfinite(t_s):
            raise ValueError(f"t_s must be finite, got {t_s!r}")
        if self.t_s is not None and t_s < self.t_s:
            raise ValueError(f"t_s must not decrease: got {t_s} after {self.t_s}")
        dt = 0.0 if self.t_s is None else float(t_s - self.t_s)
        self.t_s = float(t_s)
        p = self.params
        if dt > 0 and self.tracks:
            F = cv_transition(dt)
            Q = cv_process_noise(dt, p.process_noise_m_s2)
            Qc = cv_process_noise(dt, p.coast_process_noise_m_s2)
            for tr in self.tracks:
                x_pred = F @ tr.x
                tr.coasting = bool(tr.confirmed and observable is not None
                                   and not observable(np.array([x_pred[0], x_pred[2]])))
                tr.x, tr.P = kf_predict(tr.x, tr.P, F, Qc if tr.coasting else Q)
                tr.t_s = self.t_s

        z = np.array([d.centroid_m for d in detections], dtype=float).reshape(-1, 2)
        R = np.array([d.covariance for d in detections], dtype=float).reshape(-1, 2, 2)
        good = np.all(np.isfinite(z), axis=1) & np.all(np.isfinite(R), axis=(1, 2))
        det_idx = np.nonzero(good)[0]
        self._det_radii = np.array([float(detections[j].radius_m or 0.0) for j in det_idx])
        d2 = self._mahalanobis2(z[det_idx], R[det_idx])
        assigned_t: set[int] = set()
        assigned_d: set[int] = set()
        if d2.size:
            cost = np.where(d2 <= self.gate_d2, d2, 1e12)
            rows, cols = linear_sum_assignment(cost)
            for r, c in zip(rows, cols, strict=True):
                if d2[r, c] <= self.gate_d2:
                    assigned_t.add(int(r))
                    assigned_d.add(int(c))
                    self._hit(self.tracks[r], detections[det_idx[c]])
        # second stage (manoeuvres): a confirmed track left without a detection takes
        # the nearest unassigned one within reacquire_dist_m (one body size), after
        # scaling its covariance so the innovation lies on the gate boundary
        # (fading memory), instead of coasting while a duplicate track is born
        free_t = [i for i, t in enumerate(self.tracks) if t.confirmed and i not in assigned_t]
        free_d = [c for c in range(len(det_idx)) if c not in assigned_d]
        if free_t and free_d and p.reacquire_dist_m > 0:
            xp = np.array([[self.tracks[i].x[0], self.tracks[i].x[2]] for i in free_t])
            zd = z[det_idx[free_d]]
            D = np.hypot(xp[:, None, 0] - zd[None, :, 0], xp[:, None, 1] - zd[None, :, 1])
            rr, cc = linear_sum_assignment(np.where(D <= p.reacquire_dist_m, D, 1e12))
            for r, c in zip(rr, cc, strict=True):
                if D[r, c] <= p.reacquire_dist_m:
                    ti, ci = free_t[r], free_d[c]
                    tr = self.tracks[ti]
                    scale = max(float(d2[ti, ci]) / self.gate_d2, 1.0)
                    tr.P = tr.P * scale
                    assigned_t.add(ti)
                    assigned_d.add(ci)
                    self._hit(tr, detections[det_idx[ci]])
        for i, tr in enumerate(self.tracks):
            tr.age += 1
            if i not in assigned_t and not tr.coasting:
                tr.misses += 1
        # births: unassigned detections outside every confirmed track's gate and
        # not overlapping any track's disc (two bodies cannot interpenetrate)
        conf = np.array([t.confirmed for t in self.tracks], dtype=bool)
        births = []
        for c, j in enumerate(det_idx):
            if c in assigned_d:
                continue
            if conf.any() and np.any(d2[conf, c] <= self.gate_d2):
                continue
            if self._overlaps(z[j], float(detections[j].radius_m), None):
                continue
            births.append(detections[j])
        self._manage()
        for det in births:
            self._birth(det)
        return list(self.tracks)

    # ------------------------------------------------------------------ internals
    def _mahalanobis2(self, z: np.ndarray, R: np.ndarray) -> np.ndarray:
        """(T, D) squared Mahalanobis distances, closed-form 2x2 inverse."""
        if not self.tracks or len(z) == 0:
            return np.zeros((len(self.tracks), len(z)))
        xp = np.array([[t.x[0], t.x[2]] for t in self.tracks])
        Pp = np.array([t.P[np.ix_([0, 2], [0, 2])] for t in self.tracks])
        S = Pp[:, None] + R[None]
        if self._det_radii is not None and self.params.partial_view_inflation:
            miss = np.maximum(np.array([t.radius_m for t in self.tracks])[:, None]
                              - self._det_radii[None, :], 0.0)
            S[..., 0, 0] += miss**2
            S[..., 1, 1] += miss**2
        nu = z[None] - xp[:, None]
        a, b, c = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
        det = a * c - b * b
        return (c * nu[..., 0] ** 2 - 2 * b * nu[..., 0] * nu[..., 1]
                + a * nu[..., 1] ** 2) / det

    def _hit(self, tr: Track, det: Detection) -> None:
        R = np.array(det.covariance, dtype=float)
        r_det = float(det.radius_m or tr.radius_m)
        miss = max(tr.radius_m - r_det, 0.0)
        if self.params.partial_view_inflation and miss > 0:
            # a partly occluded body: its centre is uncertain by the width not seen
            R = R + miss**2 * np.eye(2)
        tr.x, tr.P = kf_update(tr.x, tr.P, np.asarray(det.centroid_m, dtype=float), R, H_CV)
        tr.coasting = False
        tr.hits += 1
        tr.misses = 0
        if tr.hits >= self.params.confirm_hits:
            tr.confirmed = True
        if tr.hits <= self.params.confirm_hits or r_det >= 0.7 * tr.radius_m:
            a = self.params.radius_alpha
            tr.radius_m = (1 - a) * tr.radius_m + a * r_det
        self._record(tr)

    def _record(self, tr: Track) -> None:
        tr.history.append((self.t_s, float(tr.x[0]), float(tr.x[2])))
        tr.history_var_m2.append(max_position_variance(tr.P))
        if len(tr.history) > 2 * self.params.max_history:
            del tr.history[: len(tr.history) - self.params.max_history]
            del tr.history_var_m2[: len(tr.history_var_m2) - self.params.max_history]

    def _overlaps(self, xy: np.ndarray, radius_m: float, exclude: Track | None) -> bool:
        """True when a disc at ``xy`` overlaps by more than half the radii a kept track."""
        for tr in self.tracks:
            if tr is exclude:
                continue
            lim = 0.5 * (tr.radius_m + radius_m)
            if (tr.x[0] - xy[0]) ** 2 + (tr.x[2] - xy[1]) ** 2 < lim * lim:
                return True
        return False

    def _manage(self) -> None:
        p = self.params
        keep, self.deleted = [], []
        for tr in self.tracks:
            limit = p.delete_misses if tr.confirmed else p.tentative_max_misses
            trace = tr.P[0, 0] + tr.P[2, 2]
            if tr.misses >= limit or not trace <= p.max_cov_trace_m2:
                self.deleted.append(tr)
            else:
                keep.append(tr)
        # duplicates: two tracks closer than half their radii sum describe one body;
        # keep the one with more hits (the older on ties)
        keep.sort(key=lambda t: (-t.hits, t.id))
        self.tracks = []
        for tr in keep:
            if self._overlaps(tr.position, tr.radius_m, None):
                self.deleted.append(tr)
            else:
                self.tracks.append(tr)
        self.tracks.sort(key=lambda t: t.id)

    def _birth(self, det: Detection) -> None:
        p = self.params
        x = np.array([det.centroid_m[0], 0.0, det.centroid_m[1], 0.0])
        P = np.zeros((4, 4))
        P[np.ix_([0, 2], [0, 2])] = det.covariance
        P[1, 1] = P[3, 3] = p.init_speed_sigma_m_s**2
        tr = Track(id=self._next_id, x=x, P=P, radius_m=float(det.radius_m or 0.2),
                   t_s=float(self.t_s), confirmed=p.confirm_hits <= 1)
        self._next_id += 1
        self._record(tr)
        self.tracks.append(tr)
