"""Safety layer: a collision monitor on raw obstacle points, last in the command chain.

Modelled on Nav2's collision monitor (``nav2_collision_monitor``): zones around
the footprint that, once ``min_points`` obstacle points fall inside, stop the
robot or slow it down, and an *approach* mode that rolls the current command
forward and keeps the time to collision at or above ``time_before_collision_s``.
The most aggressive zone wins. It works on raw points (no tracking) in the
**robot frame**: x forward, y left, metres, origin at the centre of the round
footprint.

Zones (``s = sign(v)``, travel direction; points with ``s * x <= 0`` are behind
the direction of travel and are ignored by every zone, so a wall behind never
stops forward motion and the same zones apply behind when backing up)

* braking length ``b(v) = |v| t_r + v^2 / (2 a)`` (``v`` the command, or the
  measured speed when that is faster in the same direction) with ``t_r = reaction_s`` (one
  control period: the command computed now acts from the next tick) and
  ``a = max_decel_m_s2``: the distance the robot covers before it stands still
  if it starts braking now. Nav2's polygons are static; ours are stretched by
  ``b`` along the direction of travel because the base has a deceleration limit
  and a zero command does not stop it at once.
* **stop**: points within ``r + stop_margin_m`` of the segment from the centre to
  ``s * b(v)`` on the x axis (a stadium: the footprint swept over the braking
  length, front half). Result: ``v = 0``; ``omega`` is kept, because a round
  robot turning in place sweeps no new area and can turn away from the obstacle.
* **slowdown**: the same shape with ``r + slowdown_margin_m``. Result: ``v`` and
  ``omega`` scaled by ``slowdown_ratio`` (Nav2: 0.5).
* **approach**: the command ``(v, omega)`` is rolled forward on the unicycle
  model in steps of ``simulation_step_s`` up to ``time_before_collision_s``; the
  first step ``t_c`` at which ``min_points`` points lie inside the footprint
  (radius ``r``) is the time to collision. Scaling ``(v, omega)`` by ``k`` keeps
  the same arc and multiplies the time to collision by ``1 / k``, so Nav2's rule
  ``k = t_c / time_before_collision_s`` keeps it at the bound.

Each zone gives a factor on ``v`` (stop 0, slowdown ``slowdown_ratio``, approach
``k``); the smallest wins (ties: stop, then slowdown, then approach). Every
factor lies in ``[0, 1]``: the monitor only ever reduces ``|v|`` and ``|omega|``,
never reverses or increases them, so it cannot push the robot into a wall.

:class:`RecentPoints` keeps a short world-frame memory of points for the
Kinect's blind range (nothing closer than 0.8 m is returned, so a box right in
front vanishes from the cloud as the robot nears it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from apfnav.robot.odometry import wrap_angle

Action = Literal["none", "slowdown", "stop", "approach"]
ACTIONS: tuple[Action, ...] = ("none", "slowdown", "stop", "approach")


@dataclass(frozen=True)
class SafetyParams:
    """Collision monitor parameters (m, s, rad). See the module docstring.

    Attributes
    ----------
    footprint_radius_m: radius ``r`` of the round footprint (Kobuki: 0.177 m).
    stop_margin_m: stop zone margin beyond the footprint.
    slowdown_margin_m: slowdown zone margin beyond the footprint (>= stop margin).
    slowdown_ratio: factor on ``(v, omega)`` in the slowdown zone, in [0, 1].
    min_points: points needed inside a zone (or the rolled footprint) to trigger.
    time_before_collision_s: approach bound on the time to collision (0 = off).
    simulation_step_s: step of the approach roll-out.
    max_decel_m_s2: the base's deceleration limit ``a`` (braking length).
    reaction_s: delay before a command acts, ``t_r`` (one control period).
    stop_enabled, slowdown_enabled: switch a zone off.
    """

    footprint_radius_m: float = 0.177
    stop_margin_m: float = 0.03
    slowdown_margin_m: float = 0.15
    slowdown_ratio: float = 0.5
    min_points: int = 3
    time_before_collision_s: float = 2.0
    simulation_step_s: float = 0.1
    max_decel_m_s2: float = 1.0
    reaction_s: float = 1.0 / 30.0
    stop_enabled: bool = True
    slowdown_enabled: bool = True

    def __post_init__(self) -> None:
        for name in ("footprint_radius_m", "simulation_step_s", "max_decel_m_s2"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("stop_margin_m", "slowdown_margin_m", "time_before_collision_s",
                     "reaction_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if self.slowdown_margin_m < self.stop_margin_m:
            raise ValueError(f"slowdown_margin_m ({self.slowdown_margin_m}) must be >= "
                             f"stop_margin_m ({self.stop_margin_m})")
        if not 0.0 <= self.slowdown_ratio <= 1.0:
            raise ValueError(f"slowdown_ratio must be in [0, 1], got {self.slowdown_ratio!r}")
        if self.min_points < 1:
            raise ValueError(f"min_points must be >= 1, got {self.min_points!r}")

    def braking_m(self, v_m_s: float) -> float:
        """``b(v) = |v| t_r + v^2 / (2 a)``: distance covered before standing still (m)."""
        v = abs(float(v_m_s))
        return v * self.reaction_s + v * v / (2.0 * self.max_decel_m_s2)


@dataclass(frozen=True)
class SafetyResult:
    """The command after the monitor.

    Attributes
    ----------
    v_m_s, omega_rad_s: the filtered command.
    action: the zone that acted (``'none'`` when the command passed unchanged).
    scale: factor applied to ``v`` (1 = unchanged, 0 = stopped).
    time_to_collision_s: approach roll-out's time to collision of the *input*
        command (``inf`` when none within ``time_before_collision_s``).
    nearest_point_m: robot-frame (x, y) of the point nearest the footprint, or ``None``.
    nearest_clearance_m: its distance to the footprint's surface (``inf`` if none).
    """

    v_m_s: float
    omega_rad_s: float
    action: Action
    scale: float = 1.0
    time_to_collision_s: float = math.inf
    nearest_point_m: tuple[float, float] | None = None
    nearest_clearance_m: float = math.inf

    def to_dict(self) -> dict[str, object]:
        """JSON-able record for ``log.jsonl`` (``inf`` becomes ``None``)."""
        def fin(x: float) -> float | None:
            return None if not math.isfinite(x) else round(float(x), 4)
        return {"v_m_s": fin(self.v_m_s), "omega_rad_s": fin(self.omega_rad_s),
                "action": self.action, "scale": fin(self.scale),
                "ttc_s": fin(self.time_to_collision_s),
                "nearest_m": None if self.nearest_point_m is None else
                [round(c, 4) for c in self.nearest_point_m],
                "clearance_m": fin(self.nearest_clearance_m)}


@dataclass
class SafetyStats:
    """Trigger counts: one count per rising edge of each action (for the summary).

    Attributes
    ----------
    triggers: ``{'slowdown': n, 'stop': n, 'approach': n}``.
    ticks: ``{action: ticks spent in it}``, all four actions.
    """

    triggers: dict[str, int] = field(
        default_factory=lambda: {"slowdown": 0, "stop": 0, "approach": 0})
    ticks: dict[str, int] = field(default_factory=lambda: {a: 0 for a in ACTIONS})
    last: Action = "none"

    def record(self, action: Action) -> None:
        """Count ``action`` for one tick; a change into a non-``none`` action is a trigger."""
        self.ticks[action] += 1
        if action != "none" and action != self.last:
            self.triggers[action] += 1
        self.last = action

    def as_dict(self) -> dict[str, dict[str, int]]:
        return {"triggers": dict(self.triggers), "ticks": dict(self.ticks)}


def _segment_distance(points: np.ndarray, length_m: float, sign: float) -> np.ndarray:
    """(N,) distance from robot-frame points to the segment (0, 0) -> (sign * length, 0)."""
    x = points[:, 0] * sign
    along = np.clip(x, 0.0, length_m)
    return np.hypot(x - along, points[:, 1])


def rollout_time_to_collision(v_m_s: float, omega_rad_s: float, points_xy: np.ndarray,
                              radius_m: float, horizon_s: float, step_s: float,
                              min_points: int = 1) -> float:
    """First roll-out time at which ``min_points`` points lie inside the footprint.

    The unicycle ``x' = v cos(th), y' = v sin(th), th' = omega`` is integrated in
    closed form (exact arcs) from the robot-frame origin at times ``k * step_s``,
    ``k = 1 .. floor(horizon_s / step_s)``; a point is inside when its distance to
    the centre is <= ``radius_m``. Only points ahead (``sign(v) x > 0``) count.

    Returns
    -------
    float
        The time (s), or ``inf`` when nothing is hit within the horizon.
    """
    pts = np.asarray(points_xy, float).reshape(-1, 2)
    if v_m_s == 0.0 or horizon_s <= 0.0:
        return math.inf
    pts = pts[pts[:, 0] * math.copysign(1.0, v_m_s) > 0.0]
    if len(pts) < min_points:
        return math.inf
    n = int(math.floor(horizon_s / step_s + 1e-9))
    t = step_s * np.arange(1, n + 1)
    th = omega_rad_s * t
    if abs(omega_rad_s) < 1e-9:
        cx, cy = v_m_s * t, np.zeros_like(t)
    else:
        rad = v_m_s / omega_rad_s
        cx, cy = rad * np.sin(th), rad * (1.0 - np.cos(th))
    d2 = (pts[None, :, 0] - cx[:, None]) ** 2 + (pts[None, :, 1] - cy[:, None]) ** 2
    hit = np.count_nonzero(d2 <= radius_m * radius_m, axis=1) >= min_points
    if not hit.any():
        return math.inf
    return float(t[int(np.argmax(hit))])


class CollisionMonitor:
    """Nav2-style collision monitor (see the module docstring for the zones).

    Parameters
    ----------
    params: :class:`SafetyParams`.

    Attributes
    ----------
    stats: :class:`SafetyStats`, updated by every :meth:`filter` call.
    """

    def __init__(self, params: SafetyParams | None = None) -> None:
        self.params = params or SafetyParams()
        self.stats = SafetyStats()

    def filter(self, v_m_s: float, omega_rad_s: float, points_xy_robot: np.ndarray,
               v_now_m_s: float | None = None) -> SafetyResult:
        """Filter one command against the obstacle points of this tick.

        Parameters
        ----------
        v_m_s, omega_rad_s: the command from the rest of the chain.
        points_xy_robot: (N, 2) obstacle points in the robot frame (m), already cut
            to the obstacle height band (include :class:`RecentPoints` memory).
        v_now_m_s: the measured forward speed (odometry), optional. The braking
            length uses ``max(|v_m_s|, |v_now_m_s|)`` when both point the same way,
            so a robot still faster than its new command keeps a long enough zone.

        Returns
        -------
        SafetyResult
            The reduced command; also counted in :attr:`stats`.
        """
        p = self.params
        v, w = float(v_m_s), float(omega_rad_s)
        pts = np.asarray(points_xy_robot, float).reshape(-1, 2)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        r = p.footprint_radius_m
        nearest, clearance = None, math.inf
        if len(pts):
            d = np.hypot(pts[:, 0], pts[:, 1])
            i = int(np.argmin(d))
            nearest, clearance = (float(pts[i, 0]), float(pts[i, 1])), float(d[i] - r)
        action: Action = "none"
        scale = 1.0
        ttc = math.inf
        if v != 0.0 and len(pts) >= p.min_points:
            s = math.copysign(1.0, v)
            ahead = pts[pts[:, 0] * s > 0.0]
            v_brake = abs(v)
            if v_now_m_s is not None and float(v_now_m_s) * s > 0:
                v_brake = max(v_brake, abs(float(v_now_m_s)))
            dist = _segment_distance(ahead, p.braking_m(v_brake), s)
            candidates: list[tuple[float, int, Action]] = []
            if p.stop_enabled and np.count_nonzero(dist <= r + p.stop_margin_m) >= p.min_points:
                candidates.append((0.0, 0, "stop"))
            if (p.slowdown_enabled
                    and np.count_nonzero(dist <= r + p.slowdown_margin_m) >= p.min_points):
                candidates.append((p.slowdown_ratio, 1, "slowdown"))
            if p.time_before_collision_s > 0.0:
                ttc = rollout_time_to_collision(v, w, ahead, r, p.time_before_collision_s,
                                                p.simulation_step_s, p.min_points)
                if ttc < p.time_before_collision_s:
                    candidates.append((ttc / p.time_before_collision_s, 2, "approach"))
            if candidates:
                scale, _, action = min(candidates)
        if action == "stop":
            out_v, out_w = 0.0, w
        else:
            out_v, out_w = v * scale, w * scale
        self.stats.record(action)
        return SafetyResult(out_v, out_w, action, scale, ttc, nearest, clearance)


class RecentPoints:
    """Short world-frame memory of obstacle points, for the sensor's blind range.

    Each :meth:`add` stores the frame's points (merged by ``cell_m`` cell, newest
    time kept). A stored point is forgotten when

    * it is older than ``memory_s``, or
    * a newer frame *sees through* it: it lies inside that frame's field of view
      (``|bearing| <= hfov / 2`` from the sensor), at a range in
      ``[range_min_m, range_max_m]``, and more than ``see_through_tol_m`` short
      of the frame's nearest return in its bearing bin (``bin_rad`` wide; a bin
      with no return counts as free up to ``range_max_m``: anything measurable
      there would have returned);
    * it is farther than ``keep_within_m`` from the sensor.

    So a walker that moved away while measurable is dropped at the next frame.
    Points in the blind range are not cleared by a farther return in their
    bearing (it may come from rows above a low box). A point closer than
    ``range_min_m`` to the latest frame's sensor lives ``blind_memory_s``, in view
    or not (from here it can be neither confirmed nor denied: the robot in front of
    a box must not forget it while it stands there, nor a person beside it while it
    turns away and back); any other point lives ``memory_s``. A person who leaves
    the blind range can hold a stop for ``blind_memory_s`` at most.

    Parameters
    ----------
    memory_s: how long a point is kept (s).
    blind_memory_s: how long a point in the view's blind range is kept (s).
    cell_m: merge cell (m).
    range_min_m, range_max_m, hfov_rad: the sensor's observed range and horizontal
        field of view (Kinect v1: 0.8 m, 4.0 m, 57 deg).
    bin_rad: bearing bin of the see-through test.
    see_through_tol_m: range tolerance of the see-through test (noise).
    keep_within_m: forget points farther than this from the sensor at each
        :meth:`add` (the memory is for the near field; ``None`` keeps all).
    """

    def __init__(self, memory_s: float = 3.0, blind_memory_s: float = 10.0,
                 cell_m: float = 0.05,
                 range_min_m: float = 0.8, range_max_m: float = 4.0,
                 hfov_rad: float = math.radians(57.0), bin_rad: float = math.radians(1.0),
                 see_through_tol_m: float = 0.1, keep_within_m: float | None = 2.0) -> None:
        if (memory_s < 0 or blind_memory_s < 0 or cell_m <= 0 or bin_rad <= 0
                or see_through_tol_m < 0):
            raise ValueError("need memory_s >= 0, blind_memory_s >= 0, cell_m > 0, "
                             "bin_rad > 0, see_through_tol_m >= 0")
        self.memory_s = float(memory_s)
        self.blind_memory_s = float(blind_memory_s)
        self.cell_m = float(cell_m)
        self.range_min_m, self.range_max_m = float(range_min_m), float(range_max_m)
        self.hfov_rad, self.bin_rad = float(hfov_rad), float(bin_rad)
        self.tol_m = float(see_through_tol_m)
        self.keep_within_m = None if keep_within_m is None else float(keep_within_m)
        self._xy = np.zeros((0, 2))
        self._t = np.zeros(0)
        self._ttl = np.zeros(0)  # per point: memory_s or blind_memory_s

    def __len__(self) -> int:
        return len(self._xy)

    def _see_through(self, xy: np.ndarray, frame_xy: np.ndarray, sensor_xy: np.ndarray,
                     yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """(M,) bool each: stored points ``xy`` the frame (points ``frame_xy``) sees
        through, and those in its blind range (closer than ``range_min_m``, in view or
        not)."""
        nbins = max(1, int(math.ceil(self.hfov_rad / self.bin_rad)))
        half = self.hfov_rad / 2.0

        def polar(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            d = p - sensor_xy
            b = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - yaw)
            return b, np.hypot(d[:, 0], d[:, 1])

        first = np.full(nbins, self.range_max_m)
        if len(frame_xy):
            fb, fr = polar(frame_xy)
            ok = np.abs(fb) <= half
            idx = np.clip(((fb[ok] + half) / self.bin_rad).astype(int), 0, nbins - 1)
            np.minimum.at(first, idx, fr[ok])
        mb, mr = polar(xy)
        # only points the sensor could have measured: a farther return in the bin
        # may come from rows above a low box in the blind range, proving nothing
        inview = (np.abs(mb) <= half) & (mr >= self.range_min_m) & (mr <= self.range_max_m)
        idx = np.clip(((mb + half) / self.bin_rad).astype(int), 0, nbins - 1)
        blind = mr < self.range_min_m
        return inview & (mr < first[idx] - self.tol_m), blind

    def add(self, t_s: float, points_xy_world: np.ndarray, sensor_xy_m: tuple[float, float],
            sensor_yaw_rad: float) -> None:
        """Store one frame's points (world frame, m) seen from the sensor pose."""
        pts = np.asarray(points_xy_world, float).reshape(-1, 2)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        keep = self._t >= t_s - self._ttl
        xy, tt = self._xy[keep], self._t[keep]
        sensor = np.asarray(sensor_xy_m, float)
        ttl = np.zeros(0)
        if len(xy):
            drop, blind = self._see_through(xy, pts, sensor, float(sensor_yaw_rad))
            xy, tt = xy[~drop], tt[~drop]
            ttl = np.where(blind[~drop], self.blind_memory_s, self.memory_s)
        xy = np.concatenate([pts, xy])
        tt = np.concatenate([np.full(len(pts), float(t_s)), tt])
        ttl = np.concatenate([np.full(len(pts), self.memory_s), ttl])
        if self.keep_within_m is not None and len(xy):
            near = np.hypot(xy[:, 0] - sensor[0], xy[:, 1] - sensor[1]) <= self.keep_within_m
            xy, tt, ttl = xy[near], tt[near], ttl[near]
        if len(xy):
            cells = np.floor(xy / self.cell_m).astype(np.int64)
            key = (cells[:, 0] << 32) + (cells[:, 1] & 0xFFFFFFFF)
            _, first = np.unique(key, return_index=True)  # first = newest
            xy, tt, ttl = xy[first], tt[first], ttl[first]
        self._xy, self._t, self._ttl = xy, tt, ttl

    def points(self, t_s: float) -> np.ndarray:
        """(M, 2) remembered world points still alive at time ``t_s``."""
        return self._xy[self._t >= t_s - self._ttl].copy()


def to_robot_frame(points_xy_world: np.ndarray, robot_xy_m: tuple[float, float],
                   robot_yaw_rad: float) -> np.ndarray:
    """(N, 2) world points -> robot frame (x forward, y left), m."""
    p = np.asarray(points_xy_world, float).reshape(-1, 2) - np.asarray(robot_xy_m, float)
    c, s = math.cos(robot_yaw_rad), math.sin(robot_yaw_rad)
    return np.stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]], axis=1)
