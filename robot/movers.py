"""Mover behaviours: walkers that follow a route, stop on it, or react to the robot (pure NumPy).

A :class:`Crowd` holds one walker per mover and is stepped by the simulator
(:class:`apfnav.robot.sim_world.SimWorld`) at the physics rate with the robot's
true position and velocity; the simulator then places each walker's kinematic
body where the crowd says. Nothing here knows PyBullet.

Behaviours (chosen by name from :data:`WALKERS`)
------------------------------------------------
``scripted``
    :class:`apfnav.robot.sim_movers.WaypointPath`: constant speed along the
    route, never reacts to the robot (the "invisible robot" case).
``dwell``
    The same route, but the walker stands still for ``duration_s`` each time
    it reaches one of the waypoints listed in ``at`` (:class:`DwellPath`):
    the "walker who stops on the path".
``reactive``
    A social-force walker (:class:`SocialForceWalker`, Helbing & Molnar 1995)
    heading for its next waypoint and repelled by the robot, by the other
    walkers and by static obstacles.

Contact with the robot (every behaviour)
----------------------------------------
When the robot touches a walker, the walker stops and steps back: it moves
straight away from the robot's centre by ``step_back_m`` (0.3 m) over
``step_back_s`` (1 s), stands for at least ``pause_s`` (0.5 s) and until the
robot's surface is ``resume_clearance_m`` (0.3 m) clear of the point where it
will walk on (at most ``max_wait_s``, 5 s), then resumes. A route walker
(scripted, dwell) first walks back to the route point where it was touched,
at its own speed, and then continues its schedule delayed by the time lost; a
reactive walker simply resumes its social force. Without any contact a
scripted walker is exactly at ``WaypointPath.state(t)``.

Per-seed variation (:func:`realise`)
-----------------------------------
A mover's speed can be drawn uniformly from ``speed_band_m_s = (lo, hi)``, its
start time from ``[start_time_s, start_time_s + start_time_jitter_s]`` and its
whole route shifted by ``(dx, dy)`` with ``|dx| <= offset_jitter_m[0]``,
``|dy| <= offset_jitter_m[1]`` (uniform). The draws come from the generator
given (the simulator passes a child of its own), four numbers per mover in
mover order, so the same seed gives the same encounter.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from apfnav.robot.sim_movers import MODES, WaypointPath


class MoverState(NamedTuple):
    """Ground truth of one mover now (world frame)."""

    id: int
    """Its body id in the simulator."""
    x_m: float
    y_m: float
    vx_m_s: float
    vy_m_s: float
    radius_m: float


class Agent(NamedTuple):
    """A disc the walkers see: position (m), velocity (m/s), radius (m)."""

    x_m: float
    y_m: float
    vx_m_s: float
    vy_m_s: float
    radius_m: float


@dataclass(frozen=True)
class ContactReaction:
    """What a walker does when the robot touches it (see the module docstring)."""

    step_back_m: float = 0.3
    step_back_s: float = 1.0
    pause_s: float = 0.5
    resume_clearance_m: float = 0.3
    max_wait_s: float = 5.0


@dataclass(frozen=True)
class SocialForceParams:
    """Social-force parameters (per unit mass, so forces are accelerations).

    The acceleration of walker i is (Helbing & Molnar 1995, Phys. Rev. E 51, 4282)::

        a_i = (v0 e_i - v_i) / tau                                  driving term
            + sum_j w(phi_ij) A exp((r_ij - d_ij) / B) (n_ij + s t_ij)   robot, walkers
            + sum_W A_w exp((r_i - d_iW) / B_w) n_iW                  static obstacles

    with ``e_i`` the unit vector to the next waypoint, ``d_ij`` the centre
    distance, ``r_ij = r_i + r_j``, ``n_ij`` the unit vector from j to i and
    ``d_iW`` the distance to the nearest point of obstacle W.

    * ``tau_s = 0.5`` s: relaxation time (Helbing & Molnar 1995).
    * ``a_m_s2 = 7.0`` m/s^2, ``b_m = 0.3`` m: interaction strength and range;
      the 1995 potential ``V0 exp(-b / sigma)`` with ``V0 = 2.1`` m^2/s^2 and
      ``sigma = 0.3`` m gives a force of magnitude ``V0 / sigma exp(-b / sigma)``,
      here in the circular form of Helbing, Farkas & Vicsek 2000 (Nature 407, 487).
    * ``view_half_angle_rad = 100 deg``, ``behind_weight = 0.5``: others outside
      the 200-degree field of view count half (``w``, 1995: ``2 phi = 200 deg``,
      ``c = 0.5``).
    * ``wall_a_m_s2 = 25`` m/s^2, ``wall_b_m = 0.08`` m: obstacle repulsion,
      Helbing, Farkas & Vicsek 2000 (``A = 2000 N``, ``B = 0.08 m`` for a mass
      of 80 kg): short range, so a walker keeps its route unless pushed off it.
    * ``side_bias = 0.5`` (ours): a tangential share ``s`` of each repulsion from
      an agent ahead (``t_ij`` perpendicular to ``n_ij``, pointing forward along
      the walker's heading, to its right when the other is dead ahead). Without
      it a walker meeting a standing robot head-on only brakes (the symmetric
      dead-lock of the circular model); with it the walker steps aside.
    * The speed is capped at the walker's own desired speed ``v0`` (the 1995
      paper caps at ``1.3 v0``): the configured speed is then a true top speed,
      which the predictor's ``max_speed_m_s`` bound relies on.
    * ``arrive_m = 0.3`` m: a waypoint counts as reached within this distance.
    """

    tau_s: float = 0.5
    a_m_s2: float = 7.0
    b_m: float = 0.3
    view_half_angle_rad: float = math.radians(100.0)
    behind_weight: float = 0.5
    wall_a_m_s2: float = 25.0
    wall_b_m: float = 0.08
    side_bias: float = 0.5
    arrive_m: float = 0.3
    range_m: float = 3.0
    """Agents farther than this (centre distance) are ignored (force < 1e-4 of A)."""
    update_period_s: float = 1.0 / 30.0
    """The repulsion terms are re-evaluated at this period (30 Hz) and held in
    between; the driving term and the integration run at every step. (Far below
    ``tau``; it keeps a walker's cost per physics step near a scripted one's.)"""


@dataclass(frozen=True)
class Dwell:
    """Stand ``duration_s`` at each arrival at a waypoint whose index is in ``at``."""

    at: tuple[int, ...]
    duration_s: float


@dataclass(frozen=True)
class MoverParams:
    """The realised parameters of one mover (after the per-seed draws), for the log."""

    index: int
    name: str | None
    behaviour: str
    speed_m_s: float
    start_time_s: float
    offset_m: tuple[float, float]
    waypoints_m: tuple[tuple[float, float], ...]
    mode: str
    radius_m: float

    def to_dict(self) -> dict:
        """Plain JSON-able mapping."""
        return {"index": self.index, "name": self.name, "behaviour": self.behaviour,
                "speed_m_s": self.speed_m_s, "start_time_s": self.start_time_s,
                "offset_m": list(self.offset_m), "mode": self.mode, "radius_m": self.radius_m,
                "waypoints_m": [list(p) for p in self.waypoints_m]}


def realise(index: int, *, waypoints_m: Sequence[Sequence[float]], speed_m_s: float,
            start_time_s: float = 0.0, speed_band_m_s: Sequence[float] | None = None,
            start_time_jitter_s: float = 0.0,
            offset_jitter_m: Sequence[float] = (0.0, 0.0),
            rng: np.random.Generator | None = None, name: str | None = None,
            behaviour: str = "scripted", mode: str = "loop", radius_m: float = 0.25
            ) -> MoverParams:
    """Draw one mover's per-seed parameters (see the module docstring).

    ``rng`` is needed only when a band or a jitter is given; four uniform numbers
    are drawn per mover whatever is varied, so varying one field does not shift
    the draws of another.
    """
    speed, start = float(speed_m_s), float(start_time_s)
    jx, jy = (float(v) for v in offset_jitter_m)
    varied = speed_band_m_s is not None or start_time_jitter_s > 0 or jx > 0 or jy > 0
    dx = dy = 0.0
    if varied:
        if rng is None:
            raise ValueError(f"movers[{index}]: a speed band or jitter needs an rng")
        u = rng.uniform(size=4)
        if speed_band_m_s is not None:
            lo, hi = (float(v) for v in speed_band_m_s)
            speed = lo + (hi - lo) * float(u[0])
        start = start + float(start_time_jitter_s) * float(u[1])
        dx, dy = jx * (2.0 * float(u[2]) - 1.0), jy * (2.0 * float(u[3]) - 1.0)
    pts = tuple((float(p[0]) + dx, float(p[1]) + dy) for p in waypoints_m)
    return MoverParams(index, name, behaviour, speed, start, (dx, dy), pts, mode,
                       float(radius_m))


# --------------------------------------------------------------------------- routes

def _expand(pts: np.ndarray, mode: str) -> tuple[np.ndarray, list[int]]:
    """The polyline of one cycle and, per vertex, its index in the original waypoints."""
    k = len(pts)
    idx = list(range(k))
    if mode == "loop":
        return np.vstack([pts, pts[:1]]), idx + [0]
    if mode == "pingpong":
        return np.vstack([pts, pts[-2::-1]]), idx + idx[-2::-1]
    return pts, idx


class DwellPath:
    """Constant-speed motion along a polyline with stops at chosen waypoints.

    Like :class:`apfnav.robot.sim_movers.WaypointPath` (same ``mode`` and
    ``start_time_s`` meaning), but each arrival at a vertex whose original
    waypoint index is in ``dwell.at`` is followed by ``dwell.duration_s`` of
    standing still. (In ``loop`` the return to waypoint 0 closes the cycle and
    counts as an arrival at 0; the start does not.)
    """

    def __init__(self, waypoints_m: Sequence[Sequence[float]], speed_m_s: float,
                 mode: str, start_time_s: float, dwell: Dwell, name: str = "mover") -> None:
        WaypointPath(waypoints_m, speed_m_s, mode, start_time_s, name=name)  # validates
        pts, idx = _expand(np.asarray(waypoints_m, dtype=float), mode)
        if dwell.duration_s < 0 or not math.isfinite(dwell.duration_s):
            raise ValueError(f"{name}.dwell.duration_s must be >= 0, got {dwell.duration_s!r}")
        for a in dwell.at:
            if not 0 <= a < len(waypoints_m):
                raise ValueError(f"{name}.dwell.at: waypoint index {a} out of range "
                                 f"0..{len(waypoints_m) - 1}")
        self.mode = mode
        self.speed_m_s = float(speed_m_s)
        self.start_time_s = float(start_time_s)
        # timeline of one cycle: (t0, t1, x0, y0, vx, vy) pieces, moves and waits
        pieces: list[tuple[float, float, float, float, float, float]] = []
        t = 0.0
        stops = set(dwell.at)
        pl = [(float(q[0]), float(q[1])) for q in pts]
        for i in range(len(pl) - 1):
            (x0, y0), (x1, y1) = pl[i], pl[i + 1]
            length = math.hypot(x1 - x0, y1 - y0)
            if length > 0:
                dur = length / self.speed_m_s
                pieces.append((t, t + dur, x0, y0, (x1 - x0) / dur, (y1 - y0) / dur))
                t += dur
            if idx[i + 1] in stops and dwell.duration_s > 0:
                pieces.append((t, t + dwell.duration_s, x1, y1, 0.0, 0.0))
                t += dwell.duration_s
        self.period_s = t
        """Duration of one cycle (s), stops included."""
        self._pieces = pieces
        self._t0 = [q[0] for q in pieces]
        self._end = (float(pts[-1, 0]), float(pts[-1, 1]))
        self._first = (float(pts[0, 0]), float(pts[0, 1]))

    def state(self, time_s: float) -> tuple[float, float, float, float]:
        """Position and velocity ``(x_m, y_m, vx_m_s, vy_m_s)`` at ``time_s``."""
        import bisect

        s = time_s - self.start_time_s
        if s <= 0.0:
            return self._first[0], self._first[1], 0.0, 0.0
        if self.mode == "once":
            if s >= self.period_s:
                return self._end[0], self._end[1], 0.0, 0.0
        else:
            s = s % self.period_s
        i = max(bisect.bisect_right(self._t0, s) - 1, 0)
        t0, _, x0, y0, vx, vy = self._pieces[i]
        return x0 + vx * (s - t0), y0 + vy * (s - t0), vx, vy


# --------------------------------------------------------------------------- walkers

@dataclass
class _Reaction:
    """Contact reaction in progress."""

    phase: str                     # "back", "pause", "rejoin"
    t_phase_s: float               # when the phase started
    vx: float = 0.0
    vy: float = 0.0
    anchor: tuple[float, float] = (0.0, 0.0)


@dataclass
class Walker:
    """Common part of every behaviour: state, radius and the contact reaction."""

    radius_m: float
    reaction_params: ContactReaction = field(default_factory=ContactReaction)
    x_m: float = 0.0
    y_m: float = 0.0
    vx_m_s: float = 0.0
    vy_m_s: float = 0.0
    reaction: _Reaction | None = None
    contacts: int = 0
    """Contact reactions started so far."""
    behaviour = "walker"
    reacts_to_robot = False

    @property
    def needs_robot(self) -> bool:
        """Whether the next :meth:`step` needs the robot's state."""
        return self.reacts_to_robot or self.reaction is not None

    def agent(self) -> Agent:
        return Agent(self.x_m, self.y_m, self.vx_m_s, self.vy_m_s, self.radius_m)

    def touch(self, t_s: float, robot_xy_m: tuple[float, float]) -> None:
        """The robot touches this walker at ``t_s``: start (or restart) stepping back.

        Called at every physics step in contact; ignored while already stepping back.
        """
        if self.reaction is not None and self.reaction.phase == "back":
            return
        dx, dy = self.x_m - robot_xy_m[0], self.y_m - robot_xy_m[1]
        d = math.hypot(dx, dy)
        if d < 1e-9:
            v = math.hypot(self.vx_m_s, self.vy_m_s)
            dx, dy, d = (-self.vx_m_s, -self.vy_m_s, v) if v > 1e-9 else (1.0, 0.0, 1.0)
        rp = self.reaction_params
        speed = rp.step_back_m / rp.step_back_s
        anchor = self._anchor() if self.reaction is None else self.reaction.anchor
        self.reaction = _Reaction("back", t_s, speed * dx / d, speed * dy / d, anchor)
        self.contacts += 1

    def _anchor(self) -> tuple[float, float]:
        return self.x_m, self.y_m

    def _react(self, t_s: float, dt_s: float, robot: Agent | None) -> bool:
        """Advance a reaction in progress; True while it controls the walker."""
        r = self.reaction
        if r is None:
            return False
        rp = self.reaction_params
        if r.phase == "back":
            self.vx_m_s, self.vy_m_s = r.vx, r.vy
            if t_s - r.t_phase_s >= rp.step_back_s - 1e-9:
                self.reaction = r = _Reaction("pause", t_s, anchor=r.anchor)
                self.vx_m_s = self.vy_m_s = 0.0
        elif r.phase == "pause":
            self.vx_m_s = self.vy_m_s = 0.0
            waited = t_s - r.t_phase_s
            clear = True
            if robot is not None:
                gap = math.hypot(robot.x_m - r.anchor[0], robot.y_m - r.anchor[1])
                clear = gap - robot.radius_m - self.radius_m >= rp.resume_clearance_m
            if waited >= rp.pause_s and (clear or waited >= rp.max_wait_s):
                return self._resume(t_s)
        else:
            return self._rejoin(t_s, dt_s)
        self.x_m += self.vx_m_s * dt_s
        self.y_m += self.vy_m_s * dt_s
        return True

    def _resume(self, t_s: float) -> bool:
        self.reaction = None
        return False

    def _rejoin(self, t_s: float, dt_s: float) -> bool:
        self.reaction = None
        return False

    def step(self, t_s: float, dt_s: float, robot: Agent | None, others: Sequence[Agent],
             obstacles: tuple[np.ndarray, np.ndarray]) -> None:  # pragma: no cover
        raise NotImplementedError


class PathWalker(Walker):
    """A walker on a timed route (``scripted``: WaypointPath, ``dwell``: DwellPath).

    Its schedule runs on ``t - delay_s``, where ``delay_s`` is the time lost to
    contact reactions (0 without contact, so the position is exactly the path's).
    """

    def __init__(self, path: WaypointPath | DwellPath, radius_m: float,
                 reaction: ContactReaction | None = None, behaviour: str = "scripted") -> None:
        super().__init__(radius_m, reaction or ContactReaction())
        self.path = path
        self.behaviour = behaviour
        self.delay_s = 0.0
        self._frozen_clock_s = 0.0
        self.x_m, self.y_m, self.vx_m_s, self.vy_m_s = path.state(0.0)

    def _anchor(self) -> tuple[float, float]:
        return self.x_m, self.y_m

    def touch(self, t_s: float, robot_xy_m: tuple[float, float]) -> None:
        if self.reaction is None:
            self._frozen_clock_s = t_s - self.delay_s
        super().touch(t_s, robot_xy_m)

    def _resume(self, t_s: float) -> bool:
        r = self.reaction
        assert r is not None
        self.reaction = _Reaction("rejoin", t_s, anchor=r.anchor)
        return True

    def _rejoin(self, t_s: float, dt_s: float) -> bool:
        r = self.reaction
        assert r is not None
        ax, ay = r.anchor
        dx, dy = ax - self.x_m, ay - self.y_m
        d = math.hypot(dx, dy)
        step = self.path.speed_m_s * dt_s
        if d <= step:
            self.reaction = None
            self.delay_s = t_s - self._frozen_clock_s
            self.x_m, self.y_m, self.vx_m_s, self.vy_m_s = self.path.state(t_s - self.delay_s)
            return True
        self.vx_m_s, self.vy_m_s = self.path.speed_m_s * dx / d, self.path.speed_m_s * dy / d
        self.x_m += self.vx_m_s * dt_s
        self.y_m += self.vy_m_s * dt_s
        return True

    def step(self, t_s: float, dt_s: float, robot: Agent | None, others: Sequence[Agent],
             obstacles: tuple[np.ndarray, np.ndarray]) -> None:
        """Move to the state at time ``t_s`` (the end of the step of ``dt_s``)."""
        if self._react(t_s, dt_s, robot):
            return
        self.x_m, self.y_m, self.vx_m_s, self.vy_m_s = self.path.state(t_s - self.delay_s)


def _route_targets(k: int, mode: str) -> list[int]:
    """Waypoint indices visited in one cycle after the first (``once``: all after 0)."""
    if mode == "loop":
        return list(range(1, k)) + [0]
    if mode == "pingpong":
        return list(range(1, k)) + list(range(k - 2, -1, -1))
    return list(range(1, k))


def obstacle_repulsion(x_m: float, y_m: float, radius_m: float, boxes: np.ndarray,
                       cylinders: np.ndarray, a_m_s2: float, b_m: float,
                       range_m: float = 1.0) -> tuple[float, float]:
    """Sum of ``A exp((r - d) / B) n`` over static obstacles within ``range_m`` (m/s^2).

    ``boxes``: (N, 6) rows ``(cx, cy, half_x, half_y, yaw, height)``; ``cylinders``:
    (M, 4) rows ``(cx, cy, radius, height)`` (the simulator's prism arrays); ``d`` is
    the distance from the walker's centre to the nearest point of the obstacle and
    ``n`` the unit vector from that point to the centre.
    """
    fx = fy = 0.0
    if len(boxes):
        c, s = np.cos(boxes[:, 4]), np.sin(boxes[:, 4])
        qx, qy = x_m - boxes[:, 0], y_m - boxes[:, 1]
        lx, ly = c * qx + s * qy, -s * qx + c * qy                 # box frame
        nx = np.minimum(np.maximum(lx, -boxes[:, 2]), boxes[:, 2])
        ny = np.minimum(np.maximum(ly, -boxes[:, 3]), boxes[:, 3])
        ex, ey = lx - nx, ly - ny                                 # nearest point -> centre
        d = np.hypot(ex, ey)
        near = (d < range_m) & (d > 1e-9)
        if near.any():
            mag = a_m_s2 * np.exp((radius_m - d[near]) / b_m) / d[near]
            wx, wy = ex[near] * mag, ey[near] * mag
            fx += float(np.sum(c[near] * wx - s[near] * wy))
            fy += float(np.sum(s[near] * wx + c[near] * wy))
    if len(cylinders):
        ex, ey = x_m - cylinders[:, 0], y_m - cylinders[:, 1]
        dc = np.hypot(ex, ey)
        d = dc - cylinders[:, 2]
        near = (d < range_m) & (dc > 1e-9)
        if near.any():
            mag = a_m_s2 * np.exp((radius_m - np.maximum(d[near], 0.0)) / b_m) / dc[near]
            fx += float(np.sum(ex[near] * mag))
            fy += float(np.sum(ey[near] * mag))
    return fx, fy


def agent_repulsion(x_m: float, y_m: float, radius_m: float, ex: float, ey: float,
                    other: Agent, p: SocialForceParams) -> tuple[float, float]:
    """Repulsion (m/s^2) of walker at ``(x, y)`` heading ``(ex, ey)`` (unit) from ``other``.

    ``w(phi) A exp((r_ij - d_ij) / B) (n_ij + s t_ij)``, see :class:`SocialForceParams`.
    """
    dx, dy = x_m - other.x_m, y_m - other.y_m
    d = math.hypot(dx, dy)
    if d > p.range_m:
        return 0.0, 0.0
    if d < 1e-9:
        dx, dy, d = -ex, -ey, 1.0
    nx, ny = dx / d, dy / d                                   # from other to me
    mag = p.a_m_s2 * math.exp((radius_m + other.radius_m - d) / p.b_m)
    cos_phi = -(nx * ex + ny * ey)                            # other ahead: cos_phi > 0
    ahead = cos_phi >= math.cos(p.view_half_angle_rad)
    if not ahead:
        return p.behind_weight * mag * nx, p.behind_weight * mag * ny
    # tangential share: perpendicular to n, pointing forward; right when dead ahead
    tx, ty = -ny, nx
    dot = tx * ex + ty * ey
    if abs(dot) < 1e-6:
        rx, ry = ey, -ex                                      # my right
        if tx * rx + ty * ry < 0:
            tx, ty = -tx, -ty
    elif dot < 0:
        tx, ty = -tx, -ty
    return mag * (nx + p.side_bias * tx), mag * (ny + p.side_bias * ty)


class SocialForceWalker(Walker):
    """A walker driven by a social force towards its next waypoint (``reactive``).

    Parameters
    ----------
    waypoints_m: (K, 2) route (m), K >= 2; ``mode`` as for WaypointPath.
    speed_m_s: desired (and top) speed ``v0`` (m/s).
    start_time_s: it stands at the first waypoint until then (s).
    radius_m: its disc (m).
    params: :class:`SocialForceParams`.
    dwell: optional stops at waypoints (as for ``dwell``).

    Integrated with explicit Euler at the caller's step (the physics rate,
    1/240 s, far below ``tau``): ``v += a dt``, ``|v| <= v0``, ``x += v dt``.
    """

    behaviour = "reactive"
    reacts_to_robot = True

    def __init__(self, waypoints_m: Sequence[Sequence[float]], speed_m_s: float,
                 mode: str = "loop", start_time_s: float = 0.0, radius_m: float = 0.25,
                 params: SocialForceParams | None = None, dwell: Dwell | None = None,
                 reaction: ContactReaction | None = None, name: str = "mover") -> None:
        WaypointPath(waypoints_m, speed_m_s, mode, start_time_s, name=name)   # validates
        super().__init__(radius_m, reaction or ContactReaction())
        self.pts = [(float(p[0]), float(p[1])) for p in waypoints_m]
        self.mode = mode
        self.speed_m_s = float(speed_m_s)
        self.start_time_s = float(start_time_s)
        self.params = params or SocialForceParams()
        self.dwell = dwell
        self._targets = _route_targets(len(self.pts), mode)
        self._k = 0                                # position in _targets
        self._done = False
        self._dwell_until = -math.inf
        self._force = (0.0, 0.0)
        self._force_t_s = -math.inf
        self.x_m, self.y_m = self.pts[0]

    @property
    def target_index(self) -> int:
        """Index of the waypoint it is heading for."""
        return self._targets[self._k]

    def _advance(self, t_s: float) -> None:
        reached = self._targets[self._k]
        if self.dwell is not None and reached in self.dwell.at:
            self._dwell_until = t_s + self.dwell.duration_s
        if self._k + 1 < len(self._targets):
            self._k += 1
        elif self.mode == "once":
            self._done = True
        else:
            self._k = 0

    def step(self, t_s: float, dt_s: float, robot: Agent | None, others: Sequence[Agent],
             obstacles: tuple[np.ndarray, np.ndarray]) -> None:
        """Advance by ``dt_s`` to time ``t_s`` (robot and others as now)."""
        if self._react(t_s, dt_s, robot) or t_s <= self.start_time_s:
            return
        p = self.params
        tx, ty = self.pts[self._targets[self._k]]
        dx, dy = tx - self.x_m, ty - self.y_m
        dist = math.hypot(dx, dy)
        final = self._done or (self.mode == "once" and self._k == len(self._targets) - 1)
        if not final and dist < p.arrive_m:
            self._advance(t_s)
            tx, ty = self.pts[self._targets[self._k]]
            dx, dy = tx - self.x_m, ty - self.y_m
            dist = math.hypot(dx, dy)
        if dist > 1e-9:
            ex, ey = dx / dist, dy / dist
        else:
            ex, ey = 0.0, 0.0
        v0 = self.speed_m_s
        if t_s < self._dwell_until:
            v0 = 0.0
        if final:
            v0 *= min(1.0, dist / 0.5)             # slow down onto the last waypoint
        ax = (v0 * ex - self.vx_m_s) / p.tau_s
        ay = (v0 * ey - self.vy_m_s) / p.tau_s
        hx, hy = (ex, ey) if (ex or ey) else (self.vx_m_s, self.vy_m_s)
        hn = math.hypot(hx, hy)
        hx, hy = (hx / hn, hy / hn) if hn > 1e-9 else (1.0, 0.0)
        if t_s - self._force_t_s >= p.update_period_s - 1e-9:
            fx, fy = obstacle_repulsion(self.x_m, self.y_m, self.radius_m, obstacles[0],
                                        obstacles[1], p.wall_a_m_s2, p.wall_b_m)
            agents = list(others) + ([robot] if robot is not None else [])
            for o in agents:
                gx, gy = agent_repulsion(self.x_m, self.y_m, self.radius_m, hx, hy, o, p)
                fx += gx
                fy += gy
            self._force = (fx, fy)
            self._force_t_s = t_s
        ax += self._force[0]
        ay += self._force[1]
        vx, vy = self.vx_m_s + ax * dt_s, self.vy_m_s + ay * dt_s
        v = math.hypot(vx, vy)
        if v > self.speed_m_s:
            vx, vy = vx * self.speed_m_s / v, vy * self.speed_m_s / v
        self.vx_m_s, self.vy_m_s = vx, vy
        self.x_m += vx * dt_s
        self.y_m += vy * dt_s


def _scripted(params: MoverParams, where: str, dwell: Dwell | None,
              social: SocialForceParams | None, reaction: ContactReaction | None) -> Walker:
    path = WaypointPath(params.waypoints_m, params.speed_m_s, params.mode,
                        params.start_time_s, name=where)
    return PathWalker(path, params.radius_m, reaction, "scripted")


def _dwell(params: MoverParams, where: str, dwell: Dwell | None,
           social: SocialForceParams | None, reaction: ContactReaction | None) -> Walker:
    if dwell is None:
        raise ValueError(f"{where}: behaviour 'dwell' needs dwell: {{at, duration_s}}")
    return PathWalker(DwellPath(params.waypoints_m, params.speed_m_s, params.mode,
                                params.start_time_s, dwell, name=where),
                      params.radius_m, reaction, "dwell")


def _reactive(params: MoverParams, where: str, dwell: Dwell | None,
              social: SocialForceParams | None, reaction: ContactReaction | None) -> Walker:
    return SocialForceWalker(params.waypoints_m, params.speed_m_s, params.mode,
                             params.start_time_s, params.radius_m, social, dwell, reaction,
                             name=where)


WALKERS: dict[str, Callable[..., Walker]] = {
    "scripted": _scripted,
    "dwell": _dwell,
    "reactive": _reactive,
}
"""The registry: behaviour name -> factory ``(params, where, dwell, social, reaction)``.
Adding a behaviour is one entry here (the config's ``movers[i].behaviour`` checks
its names against this table)."""

BEHAVIOURS = tuple(WALKERS)
"""Registered behaviour names (see :func:`make_walker`)."""


def make_walker(behaviour: str, params: MoverParams, *, dwell: Dwell | None = None,
                social: SocialForceParams | None = None,
                reaction: ContactReaction | None = None) -> Walker:
    """A walker of the behaviour registered as ``behaviour`` (:data:`WALKERS`) on the
    realised ``params``.

    Raises ValueError for an unknown name (listing :data:`BEHAVIOURS`) or a
    ``dwell`` behaviour without ``dwell``.
    """
    try:
        factory = WALKERS[behaviour]
    except KeyError:
        raise ValueError(f"movers[{params.index}].behaviour must be one of "
                         f"{', '.join(BEHAVIOURS)}; got {behaviour!r}") from None
    if params.mode not in MODES:
        raise ValueError(f"movers[{params.index}].mode must be one of {MODES}, "
                         f"got {params.mode!r}")
    return factory(params, f"movers[{params.index}]", dwell, social, reaction)


class Crowd:
    """All walkers of a world, stepped together.

    Parameters
    ----------
    walkers: one per mover, in mover order.
    obstacles: static prisms ``(boxes (N, 6), cylinders (M, 4))`` for the walls' repulsion.
    """

    def __init__(self, walkers: Sequence[Walker],
                 obstacles: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self.walkers = list(walkers)
        self.obstacles = obstacles if obstacles is not None else (
            np.zeros((0, 6)), np.zeros((0, 4)))

    @property
    def needs_robot(self) -> bool:
        return any(w.needs_robot for w in self.walkers)

    def step(self, t_s: float, dt_s: float, robot: Agent | None) -> None:
        """Advance every walker to ``t_s``; each sees the others as they were at the start."""
        agents = [w.agent() for w in self.walkers]
        for i, w in enumerate(self.walkers):
            others = agents[:i] + agents[i + 1:] if w.reacts_to_robot else ()
            w.step(t_s, dt_s, robot, others, self.obstacles)

    def touch(self, index: int, t_s: float, robot_xy_m: tuple[float, float]) -> None:
        """The robot touches walker ``index``."""
        self.walkers[index].touch(t_s, robot_xy_m)

    def remove(self, index: int) -> None:
        del self.walkers[index]
