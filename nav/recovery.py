"""Recovery behaviours when planning fails or progress stalls (Nav2's behaviour tree).

Nav2's default ``navigate_to_pose_w_replanning_and_recovery`` tree wraps
"compute path, follow path" in a ``RecoveryNode`` (``number_of_retries`` 6)
whose recovery branch is a ``RoundRobin`` of ``ClearEntireCostmap``, ``Spin``,
``Wait`` and ``BackUp``: each failure runs the *next* behaviour, then the
navigation branch is retried; when the retries are spent the task fails.
:class:`RecoveryManager` is that state machine, pure and tick-driven:

    NAVIGATING --(plan failed | no progress)--> attempt k: behaviour seq[(k-1) % len]
    behaviour done --> command ``retry`` (the caller replans) --> NAVIGATING
    attempt k > max_attempts --> ``stuck`` (latched, with the goal that failed)

The behaviours (names used in configs, logs and ``counts_by_kind``):

``clear_costmap``
    one-shot action: forget the learned cells within ``clear_radius_m`` of the
    robot and keep the prior map (:meth:`apfnav.nav.costmap.Costmap.reset_radius`;
    Nav2 ``ClearCostmapAroundRobot``).
``move_to_safe``
    drive to the nearest pose with clearance (:func:`nearest_safe_pose`): back up
    (``v < 0``, rear towards the target) when it lies behind, else turn and drive
    forward, at ``backup_speed_m_s``; without a safe pose (or when the robot already
    stands on one), back up straight by ``backup_distance_m`` (Nav2 ``BackUp``) -- or
    farther, by ``backup_distance_fn(pose)`` when given: far enough that what lies
    unobserved ahead comes beyond the depth sensor's minimum range
    (:func:`look_back_distance`; a Kinect cannot see a wall closer than 0.8 m, so a
    robot that turned to face one stands before it with no way to observe it).
``spin``
    turn in place by ``spin_angle_rad`` (default 2 pi) at ``spin_rate_rad_s``, the
    yaw integrated from the poses so the last tick commands just the remainder
    (Nav2 ``Spin``): the sensor re-observes all round, which clears phantom cells.
``wait``
    stand still for ``wait_s`` (Nav2 ``Wait``), e.g. for a mover to pass.

Attempts reset when plan and progress have both been fine for ``reset_after_s``
(a single successful plan is not enough: a plan that succeeds and then stalls
again would otherwise loop forever), or on :meth:`RecoveryManager.set_goal`.
After a behaviour, no-progress reports are ignored for ``progress_grace_s``
(the caller's :class:`ProgressChecker` should be reset on ``retry`` too).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from apfnav.nav.grid import world_to_cell
from apfnav.robot.odometry import wrap_angle

BEHAVIOURS = ("clear_costmap", "move_to_safe", "spin", "wait")
"""Behaviour names known to :class:`RecoveryManager`."""


_wrap = wrap_angle


# --------------------------------------------------------------------------- progress

class ProgressChecker:
    """No progress over a window (Nav2 ``SimpleProgressChecker``).

    Progress is a displacement of at least ``required_movement_m`` from the
    baseline pose or, when the caller passes ``remaining_m`` (path length still to
    go, or the distance to the goal), a decrease of it by that much below the
    best value so far ("along the path": a robot weaving on the spot makes none).
    Each progress moves the baseline to the current pose and time; the check
    fails once ``time_allowance_s`` passes without progress.
    """

    def __init__(self, required_movement_m: float = 0.5, time_allowance_s: float = 10.0
                 ) -> None:
        if not (math.isfinite(required_movement_m) and required_movement_m > 0):
            raise ValueError(f"required_movement_m must be > 0, got {required_movement_m!r}")
        if not (math.isfinite(time_allowance_s) and time_allowance_s > 0):
            raise ValueError(f"time_allowance_s must be > 0, got {time_allowance_s!r}")
        self.required_movement_m = float(required_movement_m)
        self.time_allowance_s = float(time_allowance_s)
        self._t0: float | None = None
        self._xy0 = np.zeros(2)
        self._best_remaining = math.inf

    def reset(self, t_s: float | None = None, pose: Sequence[float] | None = None) -> None:
        """Restart the window (at ``t_s`` and ``pose``, or at the next :meth:`check`)."""
        self._t0 = None if t_s is None else float(t_s)
        if pose is not None:
            self._xy0 = np.array([float(pose[0]), float(pose[1])])
        self._best_remaining = math.inf

    def check(self, t_s: float, pose: Sequence[float], remaining_m: float | None = None
              ) -> bool:
        """True while progress is fine; False once the window passed without progress.

        Parameters
        ----------
        t_s: time (s), non-decreasing.
        pose: (x, y, ...) in m.
        remaining_m: optional path length (or distance) still to the goal (m).
        """
        xy = np.array([float(pose[0]), float(pose[1])])
        if self._t0 is None:
            self._t0, self._xy0 = float(t_s), xy
            self._best_remaining = math.inf if remaining_m is None else float(remaining_m)
            return True
        moved = float(np.hypot(*(xy - self._xy0))) >= self.required_movement_m
        if remaining_m is not None:
            r = float(remaining_m)
            if not math.isfinite(self._best_remaining):
                self._best_remaining = r
            moved = self._best_remaining - r >= self.required_movement_m
        if moved:
            self._t0, self._xy0 = float(t_s), xy
            if remaining_m is not None:
                self._best_remaining = float(remaining_m)
            return True
        return float(t_s) - self._t0 <= self.time_allowance_s


# --------------------------------------------------------------------------- safe pose

def nearest_safe_pose(clearance_m: np.ndarray, xy_m: Sequence[float], min_clearance_m: float,
                      resolution_m: float, origin_m: tuple[float, float] = (0.0, 0.0),
                      max_search_m: float = 1.5) -> np.ndarray | None:
    """World centre of the nearest cell whose clearance is at least ``min_clearance_m``.

    Parameters
    ----------
    clearance_m: (rows, cols) distance from each cell to the nearest obstacle (m),
        e.g. ``distance_transform(occupied) * resolution_m``.
    xy_m: robot position (m).
    min_clearance_m: required clearance (m), e.g. robot radius + a margin.
    resolution_m, origin_m: grid placement as in :mod:`apfnav.nav.grid`.
    max_search_m: only cells within this distance of the robot are considered.

    Returns
    -------
    (2,) world (x, y) of the nearest such cell centre (Euclidean distance from the
    robot; ties to the larger clearance), or ``None`` when there is none in range.
    """
    clr = np.asarray(clearance_m, float)
    rows, cols = clr.shape
    p = np.asarray(xy_m, float).reshape(-1)[:2]
    c = world_to_cell(p, rows, resolution_m, origin_m)
    n = int(math.ceil(max_search_m / resolution_m)) + 1
    c0, c1 = max(int(c[0]) - n, 0), min(int(c[0]) + n + 1, cols)
    r0, r1 = max(int(c[1]) - n, 0), min(int(c[1]) + n + 1, rows)
    if c0 >= c1 or r0 >= r1:
        return None
    cc, rr = np.meshgrid(np.arange(c0, c1), np.arange(r0, r1))
    x = origin_m[0] + (cc + 0.5) * resolution_m
    y = origin_m[1] + (rows - rr - 0.5) * resolution_m
    d = np.hypot(x - p[0], y - p[1])
    ok = (clr[r0:r1, c0:c1] >= min_clearance_m) & (d <= max_search_m)
    if not ok.any():
        return None
    key = np.where(ok, d - 1e-9 * clr[r0:r1, c0:c1], np.inf)
    k = np.unravel_index(int(np.argmin(key)), key.shape)
    return np.array([x[k], y[k]])


def look_back_distance(observed: np.ndarray, occupied: np.ndarray, pose: Sequence[float],
                       resolution_m: float, origin_m: tuple[float, float] = (0.0, 0.0), *,
                       range_min_m: float, margin_m: float = 0.1,
                       robot_radius_m: float = 0.18, min_distance_m: float = 0.0,
                       max_distance_m: float = 1.0) -> float:
    """How far to back up straight so the unobserved cells ahead can be seen (m).

    Along the heading from the robot centre, ``d`` is the distance to the first cell
    that is not ``observed`` (no ray ever crossed it) or is ``occupied``, searched up to
    ``range_min_m + margin_m``. A depth sensor sees nothing nearer than
    ``range_min_m``, so that cell becomes observable after backing up by
    ``range_min_m + margin_m - d``. The back-up is capped by the free distance behind
    the robot -- through cells seen free only, on the centre line and both flanks of
    the footprint (``robot_radius_m``), less ``margin_m`` -- and by
    ``max_distance_m``, and is at least ``min_distance_m`` (the plain blind back-up);
    with nothing unobserved ahead it is ``min_distance_m``.

    Parameters
    ----------
    observed, occupied: (rows, cols) bool (a :class:`apfnav.nav.costmap.Costmap`'s
        ``observed`` and ``occupied``).
    pose: (x_m, y_m, theta_rad).
    resolution_m, origin_m: grid placement as in :mod:`apfnav.nav.grid`.
    """
    obs = np.asarray(observed, bool)
    occ = np.asarray(occupied, bool)
    rows, cols = occ.shape
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    c, s = math.cos(th), math.sin(th)
    step = 0.5 * resolution_m
    reach = range_min_m + margin_m

    def cells(dist: np.ndarray, sign: float) -> tuple[np.ndarray, np.ndarray]:
        px, py = x + sign * dist * c, y + sign * dist * s
        col = np.floor((px - origin_m[0]) / resolution_m).astype(np.int64)
        row = rows - 1 - np.floor((py - origin_m[1]) / resolution_m).astype(np.int64)
        return col, row

    ahead = np.arange(0.0, reach + 1e-9, step)
    col, row = cells(ahead, 1.0)
    inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
    blind = np.zeros(len(ahead), bool)
    blind[inside] = ~obs[row[inside], col[inside]] | occ[row[inside], col[inside]]
    if not blind.any():
        return float(min_distance_m)
    d = float(ahead[int(np.argmax(blind))])
    need = reach - d
    # free distance behind: only through cells seen free (no sensor looks backwards),
    # on the centre line and both flanks of the robot's footprint
    behind = np.arange(0.0, max_distance_m + robot_radius_m + margin_m + 1e-9, step)
    free_back = max_distance_m
    for lat in (-robot_radius_m, 0.0, robot_radius_m):
        px = x - behind * c - lat * s
        py = y - behind * s + lat * c
        col = np.floor((px - origin_m[0]) / resolution_m).astype(np.int64)
        row = rows - 1 - np.floor((py - origin_m[1]) / resolution_m).astype(np.int64)
        ok = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
        bad = ~ok
        bad[ok] = ~obs[row[ok], col[ok]] | occ[row[ok], col[ok]]
        # the robot's own footprint may be unobserved: look from its rear edge on
        bad &= behind >= robot_radius_m
        if bad.any():
            free_back = min(free_back, float(behind[int(np.argmax(bad))]) - robot_radius_m
                            - margin_m)
    return float(max(min_distance_m, min(need, free_back, max_distance_m)))


# --------------------------------------------------------------------------- manager

@dataclass(frozen=True)
class RecoveryParams:
    """Parameters of :class:`RecoveryManager` (m, s, rad).

    Attributes
    ----------
    behaviours: round-robin order of the behaviours (names in :data:`BEHAVIOURS`).
    max_attempts: recovery attempts before ``stuck`` (Nav2 ``number_of_retries``: 6).
    clear_radius_m: ``clear_costmap`` radius around the robot.
    safe_clearance_m: clearance a ``move_to_safe`` target must have.
    safe_search_m: search radius for the safe pose.
    backup_distance_m: straight back-up when no safe pose is known.
    look_back_range_m: the depth sensor's minimum range (m): with a
        ``backup_distance_fn`` the straight back-up brings the unobserved cells ahead
        this far (+ a margin) from the robot (:func:`look_back_distance`); 0 = off.
    look_back_fov_rad: the sensor's horizontal field of view: before that back-up the
        never-observed cells of this sector within ``look_back_range_m`` are marked as
        obstacles until seen (:meth:`apfnav.nav.costmap.Costmap.mark_unobserved_ahead`).
    backup_speed_m_s: speed of ``move_to_safe`` (both directions).
    k_heading: yaw-rate gain of ``move_to_safe`` (1/s).
    max_omega_rad_s: yaw-rate limit of ``move_to_safe``.
    spin_angle_rad, spin_rate_rad_s: ``spin`` angle and rate.
    wait_s: ``wait`` duration.
    goal_tolerance_m: ``move_to_safe`` is done within this distance of its target.
    reset_after_s: plan and progress fine this long -> attempts back to 0.
    progress_grace_s: no-progress reports ignored this long after a behaviour.
    """

    behaviours: tuple[str, ...] = BEHAVIOURS
    max_attempts: int = 6
    clear_radius_m: float = 1.5
    safe_clearance_m: float = 0.35
    safe_search_m: float = 1.5
    backup_distance_m: float = 0.3
    look_back_range_m: float = 0.8
    look_back_fov_rad: float = math.radians(57.0)
    backup_speed_m_s: float = 0.15
    k_heading: float = 2.0
    max_omega_rad_s: float = 1.0
    spin_angle_rad: float = 2.0 * math.pi
    spin_rate_rad_s: float = 1.0
    wait_s: float = 3.0
    goal_tolerance_m: float = 0.05
    reset_after_s: float = 10.0
    progress_grace_s: float = 10.0

    def __post_init__(self) -> None:
        if not self.behaviours:
            raise ValueError("behaviours must name at least one behaviour")
        bad = [b for b in self.behaviours if b not in BEHAVIOURS]
        if bad:
            raise ValueError(f"unknown recovery behaviour(s) {bad}; known: {list(BEHAVIOURS)}")
        if int(self.max_attempts) != self.max_attempts or self.max_attempts < 0:
            raise ValueError(f"max_attempts must be an integer >= 0, got {self.max_attempts!r}")
        for name in ("clear_radius_m", "safe_search_m", "backup_distance_m", "backup_speed_m_s",
                     "look_back_fov_rad",
                     "k_heading", "max_omega_rad_s", "spin_angle_rad", "spin_rate_rad_s",
                     "goal_tolerance_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        for name in ("safe_clearance_m", "look_back_range_m", "wait_s", "reset_after_s",
                     "progress_grace_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v!r}")


@dataclass(frozen=True)
class RecoveryCommand:
    """What the recovery wants this tick.

    Attributes
    ----------
    behaviour: the running behaviour, or ``retry`` / ``stuck``.
    twist: ``(v_m_s, omega_rad_s)`` to drive this tick, or ``None`` for a one-shot.
    action: one-shot action for the caller: ``clear_costmap`` (reset learned cells
        within ``radius_m`` of the robot), ``replan`` (recovery over: plan again and
        reset the progress checker), ``stuck`` (give up on ``goal_xy_m``), or ``None``.
    radius_m: radius of ``clear_costmap``.
    attempt: the attempt number (1-based).
    target_xy_m: ``move_to_safe`` target.
    goal_xy_m: the goal being recovered for.
    """

    behaviour: str
    twist: tuple[float, float] | None = None
    action: str | None = None
    radius_m: float | None = None
    attempt: int = 0
    target_xy_m: tuple[float, float] | None = None
    goal_xy_m: tuple[float, float] | None = None


@dataclass
class _Running:
    kind: str
    t0_s: float
    yaw_prev: float
    turned_rad: float = 0.0
    t_prev_s: float | None = None
    target: np.ndarray | None = None
    start_xy: np.ndarray | None = None
    reverse: bool = False
    deadline_s: float = math.inf


@dataclass
class RecoveryEvent:
    """One log record: an attempt starting, a behaviour ending, or stuck."""

    t_s: float
    event: str
    attempt: int
    behaviour: str
    reason: str
    pose: tuple[float, float, float]
    goal_xy_m: tuple[float, float] | None
    extra: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        d = {"t_s": self.t_s, "event": self.event, "attempt": self.attempt,
             "behaviour": self.behaviour, "reason": self.reason, "pose": list(self.pose),
             "goal_xy_m": None if self.goal_xy_m is None else list(self.goal_xy_m)}
        d.update(self.extra)
        return d


MAX_EVENTS = 500
"""Recovery events kept in the summary (a whole tour stays far below)."""

SafePoseFn = Callable[[np.ndarray], "np.ndarray | None"]
BackupDistanceFn = Callable[[tuple[float, float, float]], float]


class RecoveryManager:
    """Tick-driven recovery state machine (see the module docstring).

    Parameters
    ----------
    params: :class:`RecoveryParams`.
    safe_pose_fn: ``f(xy_m (2,)) -> (2,) | None``: the nearest safe position, e.g. a
        closure over the costmap calling :func:`nearest_safe_pose`; ``None`` makes
        ``move_to_safe`` a straight back-up.
    backup_distance_fn: ``f(pose (x, y, theta)) -> m``: the straight back-up distance
        when no safe pose is needed (e.g. :func:`look_back_distance` on the costmap);
        ``None``: ``params.backup_distance_m``.

    Attributes
    ----------
    attempts: attempts started for the current goal since the last reset.
    counts_by_kind: behaviours started over the whole session, by name.
    stuck: True once the attempts are spent (latched until :meth:`set_goal`).
    stuck_goal_xy_m: the goal that failed.
    events: :class:`RecoveryEvent` log (``as_dict()`` for log.jsonl).
    """

    def __init__(self, params: RecoveryParams | None = None,
                 safe_pose_fn: SafePoseFn | None = None,
                 backup_distance_fn: BackupDistanceFn | None = None) -> None:
        self.params = params or RecoveryParams()
        self.safe_pose_fn = safe_pose_fn
        self.backup_distance_fn = backup_distance_fn
        self.counts_by_kind: dict[str, int] = {b: 0 for b in self.params.behaviours}
        self.events: list[RecoveryEvent] = []
        self.goal_xy_m: tuple[float, float] | None = None
        self.total_attempts = 0
        self._reset_goal_state()

    def _reset_goal_state(self) -> None:
        self.attempts = 0
        self.stuck = False
        self.stuck_goal_xy_m: tuple[float, float] | None = None
        self._running: _Running | None = None
        self._ok_since_s: float | None = None
        self._grace_until_s = -math.inf

    @property
    def active(self) -> bool:
        """True while a behaviour is running."""
        return self._running is not None

    def set_goal(self, goal_xy_m: Sequence[float] | None) -> None:
        """A new goal: attempts back to 0, ``stuck`` cleared."""
        self.goal_xy_m = None if goal_xy_m is None else (float(goal_xy_m[0]),
                                                         float(goal_xy_m[1]))
        self._reset_goal_state()

    def update(self, t_s: float, pose: Sequence[float], plan_ok: bool, progress_ok: bool
               ) -> RecoveryCommand | None:
        """One tick.

        Parameters
        ----------
        t_s: time (s), non-decreasing.
        pose: believed (x, y, theta) in m, m, rad.
        plan_ok: the latest global plan found a path.
        progress_ok: the progress checker is fine.

        Returns
        -------
        ``None`` while navigating normally (drive the controller), else the
        :class:`RecoveryCommand` to execute this tick.
        """
        P = self.params
        t = float(t_s)
        pose3 = (float(pose[0]), float(pose[1]), float(pose[2]))
        if self.stuck:
            return RecoveryCommand("stuck", twist=(0.0, 0.0), action=None,
                                   attempt=self.attempts, goal_xy_m=self.stuck_goal_xy_m)
        if self._running is not None:
            cmd = self._step(t, pose3)
            if cmd is not None:
                return cmd
            # behaviour finished: retry planning
            kind = self._running.kind
            self._running = None
            self._grace_until_s = t + P.progress_grace_s
            self._ok_since_s = None
            self._log(t, "done", kind, "", pose3)
            return RecoveryCommand("retry", action="replan", attempt=self.attempts,
                                   goal_xy_m=self.goal_xy_m)
        if t < self._grace_until_s:
            progress_ok = True
        if plan_ok and progress_ok:
            if self._ok_since_s is None:
                self._ok_since_s = t
            elif self.attempts and t - self._ok_since_s >= P.reset_after_s:
                self._log(t, "reset", "", f"fine for {P.reset_after_s} s", pose3)
                self.attempts = 0
            return None
        self._ok_since_s = None
        reason = "plan_failed" if not plan_ok else "no_progress"
        if self.attempts >= P.max_attempts:
            self.stuck = True
            self.stuck_goal_xy_m = self.goal_xy_m
            self._log(t, "stuck", "", reason, pose3)
            return RecoveryCommand("stuck", twist=(0.0, 0.0), action="stuck",
                                   attempt=self.attempts, goal_xy_m=self.goal_xy_m)
        self.attempts += 1
        self.total_attempts += 1
        kind = P.behaviours[(self.attempts - 1) % len(P.behaviours)]
        self.counts_by_kind[kind] = self.counts_by_kind.get(kind, 0) + 1
        self._running = self._start(kind, t, pose3)
        extra = {}
        if self._running.target is not None:
            extra["target_xy_m"] = [float(v) for v in self._running.target]
        self._log(t, "start", kind, reason, pose3, extra)
        cmd = self._step(t, pose3)
        if cmd is None:  # one-shot behaviours finish on their first tick
            return self.update(t, pose3, plan_ok, progress_ok)
        return cmd

    # ------------------------------------------------------------ behaviours
    def _start(self, kind: str, t: float, pose: tuple[float, float, float]) -> _Running:
        P = self.params
        run = _Running(kind, t, pose[2])
        if kind == "move_to_safe":
            xy = np.array(pose[:2])
            target = None if self.safe_pose_fn is None else self.safe_pose_fn(xy)
            if target is None or float(np.hypot(*(np.asarray(target) - xy))) < P.goal_tolerance_m:
                back = np.array([math.cos(pose[2]), math.sin(pose[2])])
                dist = P.backup_distance_m
                if self.backup_distance_fn is not None:
                    dist = max(float(self.backup_distance_fn(pose)), P.goal_tolerance_m * 2)
                target = xy - dist * back
            run.target = np.asarray(target, float).reshape(2)
            run.start_xy = xy
            bearing = math.atan2(*(run.target - xy)[::-1])
            run.reverse = abs(_wrap(bearing - pose[2])) > 0.5 * math.pi
            dist = float(np.hypot(*(run.target - xy)))
            run.deadline_s = t + 2.0 * dist / P.backup_speed_m_s + math.pi / P.max_omega_rad_s \
                + 1.0
        elif kind == "spin":
            run.deadline_s = t + 2.0 * P.spin_angle_rad / P.spin_rate_rad_s + 1.0
        elif kind == "wait":
            run.deadline_s = t + P.wait_s
        return run

    def _step(self, t: float, pose: tuple[float, float, float]) -> RecoveryCommand | None:
        """The running behaviour's command this tick, or ``None`` when it is done."""
        P, run = self.params, self._running
        assert run is not None
        base = {"attempt": self.attempts, "goal_xy_m": self.goal_xy_m}
        if run.kind == "clear_costmap":
            if run.t_prev_s is None:
                run.t_prev_s = t
                return RecoveryCommand("clear_costmap", action="clear_costmap",
                                       radius_m=P.clear_radius_m, **base)
            return None
        if t >= run.deadline_s and run.kind != "wait":
            return None
        if run.kind == "wait":
            return RecoveryCommand("wait", twist=(0.0, 0.0), **base) if t < run.deadline_s \
                else None
        if run.kind == "spin":
            run.turned_rad += abs(_wrap(pose[2] - run.yaw_prev))
            run.yaw_prev = pose[2]
            remaining = P.spin_angle_rad - run.turned_rad
            dt = None if run.t_prev_s is None else t - run.t_prev_s
            run.t_prev_s = t
            if remaining <= 1e-9:
                return None
            w = P.spin_rate_rad_s
            if dt is not None and dt > 0 and remaining < w * dt:
                w = remaining / dt  # the last tick turns just the remainder
            return RecoveryCommand("spin", twist=(0.0, w), **base)
        # move_to_safe
        xy = np.array(pose[:2])
        to = run.target - xy
        dist = float(np.hypot(*to))
        if dist <= P.goal_tolerance_m:
            return None
        bearing = math.atan2(to[1], to[0])
        facing = pose[2] + (math.pi if run.reverse else 0.0)
        e = _wrap(bearing - facing)
        w = max(-P.max_omega_rad_s, min(P.max_omega_rad_s, P.k_heading * e))
        v = 0.0 if abs(e) > 0.5 else P.backup_speed_m_s * math.cos(e) * min(1.0, dist / 0.1)
        v = -v if run.reverse else v
        tgt = (float(run.target[0]), float(run.target[1]))
        return RecoveryCommand("move_to_safe", twist=(v, w), target_xy_m=tgt, **base)

    def _log(self, t: float, event: str, behaviour: str, reason: str,
             pose: tuple[float, float, float], extra: dict[str, Any] | None = None) -> None:
        self.events.append(RecoveryEvent(t, event, self.attempts, behaviour, reason, pose,
                                         self.goal_xy_m, dict(extra or {})))

    def summary(self) -> dict[str, Any]:
        """``{"attempts": total, "by_kind": {...}, "stuck": bool, "stuck_goal_xy_m": ...,
        "events": [...]}`` for summary.json's ``recoveries``; ``events`` holds every
        attempt's start, end, reset and the final ``stuck``
        (:meth:`RecoveryEvent.as_dict`, the first ``MAX_EVENTS``)."""
        return {"attempts": self.total_attempts, "by_kind": dict(self.counts_by_kind),
                "stuck": self.stuck,
                "stuck_goal_xy_m": None if self.stuck_goal_xy_m is None
                else list(self.stuck_goal_xy_m),
                "events": [e.as_dict() for e in self.events[:MAX_EVENTS]]}
