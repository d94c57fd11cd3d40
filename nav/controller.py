"""APF local controller: follow the planned waypoints, deviate from nearby obstacles.

Each control tick (pure NumPy, no state but the previous command and the
progress along the path):

1. **Lookahead.** Project the robot onto the waypoint polyline (searching
   forward from the last projection, so the robot never chases a point it
   already passed) and walk ``lookahead_m`` further along it: target ``t``.
2. **Potential field** (Khatib 1986, "Real-time obstacle avoidance for
   manipulators and mobile robots"):

   * attractive: ``F_att = k_att * (t - p) / |t - p|`` (unit pull, so the
     repulsion's scale is relative to it);
   * repulsive, for every obstacle point ``o`` with surface distance
     ``rho = |p - o| - r_robot < rho0`` (``influence_m``):
     ``F_rep = k_rep * (1/rho - 1/rho0) / rho^2 * (p - o) / |p - o|``;

   the component of ``F_rep`` opposing ``F_att`` is dropped (a head-on
   obstacle would otherwise stall the robot in the classic APF local minimum;
   the global planner handles those), and the commanded heading is the
   direction of ``F_att + F_rep``, at most ``max_deviation_rad`` off the
   direction to the target.
3. **Unicycle command.** If the heading error to the *target* exceeds
   ``turn_in_place_rad``, turn in place (``v = 0``); otherwise, with ``e`` the
   error to the commanded heading, ``v = v_max * cos(e)`` and
   ``omega = k_heading * e``, with ``v_max = max_speed_m_s * speed_scale``
   (the avoidance layer's factor). Near the goal ``v <= v_max * d / slow_radius_m``
   and ``v <= sqrt(2 a_max d)`` so it can stop on the goal; likewise
   ``v <= sqrt(2 a_max (s - stop_margin_m))`` with ``s`` the free distance
   straight ahead (:func:`free_distance_ahead`), so an obstacle across the
   path -- which the deviation-only repulsion would not stop for -- makes it
   brake and stand, leaving the way round to the planner.
4. **Limits.** ``v`` is clipped to ``[0, v_max]`` (a lowered cap is reached
   within the deceleration limit, never faster), ``omega`` to
   ``+-omega_max``; both are rate-limited from the previous command by
   ``a_max dt`` and ``alpha_max dt``.

:class:`PurePursuitController` (``nav.controller.kind: pure_pursuit``) follows
the same path without the weaving the heading-from-forces law shows in narrow
corridors (issue 14): pure pursuit (Coulter 1992, "Implementation of the pure
pursuit path tracking algorithm", CMU-RI-TR-92-01) with the rotate-to-heading,
curvature-regulated speed and approach scaling of Regulated Pure Pursuit
(Macenski et al. 2023, "Regulated pure pursuit for robot path tracking"); the
APF repulsion enters only as a bounded, corridor-aware correction:

* target ``t`` as above, with its own lookahead ``L = pursuit_lookahead_m``; the
  repulsion is split along the local path tangent ``tau`` and its normal ``n``:
  the **along** part is kept as a brake, ``v <- v / (1 + along_brake_gain
  max(-F_rep . tau, 0))`` (an obstacle ahead slows, one behind never pushes);
  the **across** part is damped by ``across_gain``, clipped to
  ``+-max_correction_m`` and filtered with fast attack / slow release (a growing
  shift of the same sign is taken at once -- a door post coming close -- a
  shrinking one decays with ``correction_filter_s``): it shifts the target
  sideways, ``t <- t + c n``. Two
  walls of a corridor push against each other across it: a small residue of
  their difference moves the target by centimetres instead of swinging the
  heading by ``max_deviation_rad``;
* in the robot frame the target is ``(x_r, y_r)``; the arc through it has
  curvature ``kappa = 2 y_r / (x_r^2 + y_r^2)`` and ``omega = v kappa``;
  ``v <= v_max * min_turn_radius_m |kappa|^-1`` on tight arcs; a heading error
  to the target above ``turn_in_place_rad`` turns in place first;
* damped heading: linearised about a straight path (lateral error ``e_y``,
  heading error ``e_th``), pure pursuit gives ``e_y' = v e_th`` and
  ``e_th' = -(2 v / L^2)(e_y + L e_th)``, i.e. ``s^2 + (2v/L) s + 2 v^2/L^2``:
  natural frequency ``sqrt(2) v / L`` and damping ratio ``1/sqrt(2)`` at any
  speed, so the heading settles without weaving. An optional first-order lag
  ``heading_damping_s`` on ``omega`` (default 0) is available; it adds phase lag
  and measured worse in corridors. The correction's loop gain ``across_gain
  dF/drho`` must stay below about 1 (``dF/drho`` ~ 17/m at rho = 0.22 m with the
  default ``k_rep``): 0.02 keeps it near 0.33, 0.1 already weaves (docs/navigation.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from apfnav.robot.odometry import wrap_angle


@dataclass(frozen=True)
class ControllerParams:
    """Gains and limits of :class:`APFController` (m, s, rad).

    Attributes
    ----------
    max_speed_m_s, max_omega_rad_s: speed and yaw-rate limits.
    max_accel_m_s2, max_alpha_rad_s2: linear and angular acceleration limits.
    lookahead_m: distance of the target point ahead along the path.
    k_att, k_rep: attractive and repulsive gains.
    influence_m: repulsion range ``rho0`` from the robot's surface.
    k_heading: proportional gain from heading error to yaw rate (1/s).
    max_deviation_rad: the repulsion turns the heading at most this far from the path.
    turn_in_place_rad: above this heading error to the path the robot turns in place.
    goal_tolerance_m: the goal counts as reached within this distance.
    slow_radius_m: linear slow-down zone before the goal.
    robot_radius_m: robot footprint radius, subtracted from obstacle distances.
    stop_margin_m: the robot brakes to stand this far short of an obstacle ahead.
    """

    max_speed_m_s: float = 0.5
    max_omega_rad_s: float = 2.0
    max_accel_m_s2: float = 1.0
    max_alpha_rad_s2: float = 4.0
    lookahead_m: float = 0.5
    k_att: float = 1.0
    k_rep: float = 0.02
    influence_m: float = 0.3
    k_heading: float = 3.0
    max_deviation_rad: float = 0.8
    turn_in_place_rad: float = 1.0
    goal_tolerance_m: float = 0.15
    slow_radius_m: float = 0.5
    robot_radius_m: float = 0.18
    stop_margin_m: float = 0.10
    across_gain: float = 0.02
    """Pure pursuit: share of the across-path repulsion kept as a target shift."""
    max_correction_m: float = 0.20
    """Pure pursuit: bound of the sideways target shift from the repulsion (m)."""
    pursuit_lookahead_m: float = 0.30
    """Pure pursuit: lookahead ``L`` (shorter than the APF's: less corner cutting)."""
    along_brake_gain: float = 0.1
    """Pure pursuit: ``v <- v / (1 + gain * max(-F_rep . tau, 0))``."""
    correction_filter_s: float = 0.3
    """Pure pursuit: low-pass time constant of that shift (s)."""
    heading_damping_s: float = 0.0
    """Pure pursuit: first-order lag on the yaw-rate command (s)."""
    min_turn_radius_m: float = 0.3
    """Pure pursuit: arcs tighter than this are driven slower, ``v <= v_max R / r``."""

    def __post_init__(self) -> None:
        for name in ("max_speed_m_s", "max_omega_rad_s", "max_accel_m_s2", "max_alpha_rad_s2",
                     "lookahead_m", "k_att", "influence_m", "k_heading", "turn_in_place_rad",
                     "max_deviation_rad",
                     "goal_tolerance_m", "slow_radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")
        if not (math.isfinite(self.pursuit_lookahead_m) and self.pursuit_lookahead_m > 0):
            raise ValueError(f"pursuit_lookahead_m must be > 0, got {self.pursuit_lookahead_m!r}")
        for name in ("k_rep", "robot_radius_m", "stop_margin_m", "across_gain", "along_brake_gain",
                     "max_correction_m", "correction_filter_s", "heading_damping_s",
                     "min_turn_radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0, got {value!r}")




def project_on_path(path: np.ndarray, p: np.ndarray, start_segment: int = 0
                    ) -> tuple[int, float, np.ndarray]:
    """Closest point of the polyline ``path`` (K, 2) to ``p``, from ``start_segment`` on.

    Returns ``(segment index, fraction along it in [0, 1], point (2,))``.
    """
    a = path[start_segment:-1]
    b = path[start_segment + 1:]
    ab = b - a
    len2 = np.einsum("ij,ij->i", ab, ab)
    t = np.where(len2 > 0, np.einsum("ij,ij->i", p - a, ab) / np.maximum(len2, 1e-300), 0.0)
    t = np.clip(t, 0.0, 1.0)
    q = a + ab * t[:, None]
    d2 = np.einsum("ij,ij->i", q - p, q - p)
    i = int(np.argmin(d2))
    return start_segment + i, float(t[i]), q[i]


def point_ahead(path: np.ndarray, segment: int, frac: float, distance_m: float) -> np.ndarray:
    """The point ``distance_m`` further along the polyline from (segment, frac), clamped."""
    p = path[segment] + (path[segment + 1] - path[segment]) * frac
    remaining = distance_m
    for k in range(segment, len(path) - 1):
        end = path[k + 1]
        seg = float(np.hypot(*(end - p)))
        if seg >= remaining:
            return p + (end - p) * (remaining / seg) if seg > 0 else p
        remaining -= seg
        p = end
    return path[-1].copy()


def repulsive_force(p: np.ndarray, obstacles_xy_m: np.ndarray, k_rep: float, influence_m: float,
                    robot_radius_m: float) -> tuple[np.ndarray, float]:
    """Khatib's repulsive force at ``p`` from obstacle points (M, 2), and the smallest
    surface distance ``rho`` (inf when there are none).

    ``F = sum k_rep (1/rho - 1/rho0) / rho^2 * u``, ``u`` the unit vector from the
    obstacle to ``p``, over points with ``rho < rho0``; ``rho`` is floored at 1 cm.
    """
    obs = np.asarray(obstacles_xy_m, float).reshape(-1, 2)
    if len(obs) == 0:
        return np.zeros(2), math.inf
    d = p - obs
    dist = np.hypot(d[:, 0], d[:, 1])
    rho = dist - robot_radius_m
    rho_min = float(rho.min())
    near = rho < influence_m
    if not near.any() or k_rep == 0:
        return np.zeros(2), rho_min
    r = np.maximum(rho[near], 0.01)
    u = d[near] / np.maximum(dist[near], 1e-9)[:, None]
    mag = k_rep * (1.0 / r - 1.0 / influence_m) / (r * r)
    return (u * mag[:, None]).sum(axis=0), rho_min


def free_distance_ahead(p: np.ndarray, theta: float, obstacles_xy_m: np.ndarray,
                        robot_radius_m: float) -> float:
    """How far the robot disc can drive straight ahead before touching a point (m).

    A point at ``(f, l)`` in the robot frame (forward, left) with ``|l| < r`` is
    touched after ``f - sqrt(r^2 - l^2)``; 0 if a point already overlaps the disc
    in front, ``inf`` when nothing is in the swept corridor.
    """
    obs = np.asarray(obstacles_xy_m, float).reshape(-1, 2)
    if len(obs) == 0:
        return math.inf
    c, s = math.cos(theta), math.sin(theta)
    d = obs - p
    f = d[:, 0] * c + d[:, 1] * s
    lat = -d[:, 0] * s + d[:, 1] * c
    r2 = robot_radius_m * robot_radius_m
    inside = (lat * lat < r2) & (f > -robot_radius_m)
    if not inside.any():
        return math.inf
    gap = f[inside] - np.sqrt(r2 - lat[inside] ** 2)
    return float(max(gap.min(), 0.0))


class APFController:
    """Waypoint follower with APF deviation for a unicycle (see the module docstring).

    Call :meth:`command` once per control tick; it remembers the previous
    command (for the acceleration limits) and the progress along the path
    (reset with :meth:`reset`, or automatically when the waypoints change).
    """

    def __init__(self, params: ControllerParams | None = None) -> None:
        self.params = params or ControllerParams()
        self.reset()

    def reset(self, v_m_s: float = 0.0, omega_rad_s: float = 0.0) -> None:
        """Forget the path progress; set the previous command (for rate limits)."""
        self.v_m_s = float(v_m_s)
        self.omega_rad_s = float(omega_rad_s)
        self._path: np.ndarray | None = None
        self._segment = 0
        self.target_m: np.ndarray | None = None
        """The lookahead target of the last command (for logs and plots)."""
        self.min_clearance_m = math.inf
        """Smallest obstacle surface distance seen by the last command (m)."""
        self.free_ahead_m = math.inf
        """Free straight-ahead distance of the last command (m), see :func:`free_distance_ahead`."""

    def _take_path(self, waypoints_m: np.ndarray, dt_s: float, speed_scale: float
                   ) -> np.ndarray:
        """Check one command's arguments and take the (K >= 2, 2) path, restarting the
        progress along it when the waypoints changed."""
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        if not (math.isfinite(speed_scale) and speed_scale >= 0):
            raise ValueError(f"speed_scale must be >= 0, got {speed_scale!r}")
        path = np.asarray(waypoints_m, float).reshape(-1, 2)
        if len(path) == 0:
            raise ValueError("waypoints_m must hold at least one point")
        if len(path) == 1:
            path = np.vstack([path, path])
        if self._path is None or self._path.shape != path.shape or not np.array_equal(
                self._path, path):
            self._path = path.copy()
            self._segment = 0
        return path

    def advance_index(self, pose: tuple[float, float, float] | np.ndarray,
                      waypoints_m: np.ndarray, index: int) -> int:
        """Index (>= ``index``, <= K - 1) of the next waypoint to reach.

        The robot is projected on the segments from ``index - 1`` on; a waypoint
        counts as passed when the projection lies beyond it, or when the robot is
        within ``goal_tolerance_m`` of it (the last waypoint is never passed).
        """
        path = np.asarray(waypoints_m, float).reshape(-1, 2)
        k = len(path)
        if k < 2:
            return 0
        index = min(max(int(index), 1), k - 1)
        p = np.array([float(pose[0]), float(pose[1])])
        seg, frac, _ = project_on_path(path, p, index - 1)
        nxt = max(index, seg + 1 if frac < 1.0 else seg + 2)
        nxt = min(nxt, k - 1)
        while nxt < k - 1 and float(np.hypot(*(path[nxt] - p))) <= self.params.goal_tolerance_m:
            nxt += 1
        return nxt

    def reached(self, pose: tuple[float, float, float] | np.ndarray,
                goal_xy_m: tuple[float, float] | np.ndarray) -> bool:
        """True when the robot centre is within ``goal_tolerance_m`` of the goal."""
        return math.hypot(pose[0] - goal_xy_m[0], pose[1] - goal_xy_m[1]) \
            <= self.params.goal_tolerance_m

    def command(
        self,
        pose: tuple[float, float, float] | np.ndarray,
        waypoints_m: np.ndarray,
        obstacles_xy_m: np.ndarray | None = None,
        dt_s: float = 1.0 / 30.0,
        speed_scale: float = 1.0,
    ) -> tuple[float, float]:
        """One control step.

        Parameters
        ----------
        pose: robot (x, y, theta) in m, m, rad.
        waypoints_m: (K, 2) path from (about) the robot to the goal; K >= 1.
        obstacles_xy_m: (M, 2) nearby obstacle points in the world frame (m).
        dt_s: control period (s), for the acceleration limits.
        speed_scale: factor on the speed limit from the avoidance layer (>= 0).

        Returns
        -------
        (v_m_s, omega_rad_s): forward speed >= 0 and yaw rate.
        """
        path = self._take_path(waypoints_m, dt_s, speed_scale)
        P = self.params
        p = np.array([float(pose[0]), float(pose[1])])
        theta = float(pose[2])
        goal = path[-1]
        v_max = P.max_speed_m_s * speed_scale
        d_goal = float(np.hypot(*(goal - p)))

        if d_goal <= P.goal_tolerance_m:
            v_des, w_des = 0.0, 0.0
            self.target_m = goal.copy()
            self.min_clearance_m = repulsive_force(p, _or_empty(obstacles_xy_m), 0.0,
                                                   P.influence_m, P.robot_radius_m)[1]
        else:
            seg, frac, _ = project_on_path(path, p, self._segment)
            self._segment = seg
            target = point_ahead(path, seg, frac, P.lookahead_m)
            if float(np.hypot(*(target - p))) < 1e-6:
                target = goal
            self.target_m = target
            to_t = target - p
            f_att = P.k_att * to_t / max(float(np.hypot(*to_t)), 1e-9)
            f_rep, rho_min = repulsive_force(p, _or_empty(obstacles_xy_m), P.k_rep,
                                             P.influence_m, P.robot_radius_m)
            self.min_clearance_m = rho_min
            # Deviation only: drop the part of the repulsion that opposes the pull
            # (it would stall the robot in front of an obstacle, the classic APF
            # local minimum); keep the lateral part and any forward push.
            u = f_att / P.k_att
            back = float(f_rep @ u)
            if back < 0.0:
                f_rep = f_rep - back * u
            f = f_att + f_rep
            path_heading = math.atan2(to_t[1], to_t[0])
            dev = wrap_angle(math.atan2(f[1], f[0]) - path_heading)
            dev = max(-P.max_deviation_rad, min(P.max_deviation_rad, dev))
            e_path = wrap_angle(path_heading - theta)
            e = wrap_angle(path_heading + dev - theta)
            if abs(e_path) > P.turn_in_place_rad:
                # facing away from the path: turn in place towards it
                v_des = 0.0
                w_des = math.copysign(P.max_omega_rad_s, e_path)
            else:
                w_des = P.k_heading * e
                v_des = v_max * max(math.cos(e), 0.0)
                v_des = min(v_des, v_max * d_goal / P.slow_radius_m,
                            math.sqrt(2.0 * P.max_accel_m_s2 * d_goal))
                # brake for anything in the swept corridor (the repulsion only deviates)
                ahead = free_distance_ahead(p, theta, _or_empty(obstacles_xy_m),
                                            P.robot_radius_m)
                self.free_ahead_m = ahead
                if math.isfinite(ahead):
                    v_des = min(v_des, math.sqrt(2.0 * P.max_accel_m_s2
                                                 * max(ahead - P.stop_margin_m, 0.0)))
        return self._limited(v_des, w_des, v_max, dt_s)

    def _limited(self, v_des: float, w_des: float, v_max: float, dt_s: float
                 ) -> tuple[float, float]:
        """The command sent: ``v_des`` clipped to ``[0, v_max]`` (m/s), ``w_des`` to
        ``+-max_omega_rad_s``, each then moved at most ``max_accel_m_s2 dt`` /
        ``max_alpha_rad_s2 dt`` from the last command (kept as the new last command)."""
        P = self.params
        v_des = min(max(v_des, 0.0), v_max)
        w_des = max(-P.max_omega_rad_s, min(P.max_omega_rad_s, w_des))
        dv = P.max_accel_m_s2 * dt_s
        dw = P.max_alpha_rad_s2 * dt_s
        v = min(max(v_des, self.v_m_s - dv), self.v_m_s + dv)
        w = min(max(w_des, self.omega_rad_s - dw), self.omega_rad_s + dw)
        v = max(v, 0.0)
        self.v_m_s, self.omega_rad_s = v, w
        return v, w


class PurePursuitController(APFController):
    """Pure-pursuit follower with a corridor-aware APF correction (module docstring).

    Same interface as :class:`APFController` (``command``, ``reached``,
    ``advance_index``, ``reset``, ``target_m``, ``min_clearance_m``,
    ``free_ahead_m``); additionally ``correction_m``, the filtered sideways target
    shift of the last command (m, + = left of the path).
    """

    def reset(self, v_m_s: float = 0.0, omega_rad_s: float = 0.0) -> None:
        super().reset(v_m_s, omega_rad_s)
        self.correction_m = 0.0
        self._omega_filt = float(omega_rad_s)

    def command(
        self,
        pose: tuple[float, float, float] | np.ndarray,
        waypoints_m: np.ndarray,
        obstacles_xy_m: np.ndarray | None = None,
        dt_s: float = 1.0 / 30.0,
        speed_scale: float = 1.0,
    ) -> tuple[float, float]:
        """One control step; parameters and return as :meth:`APFController.command`."""
        path = self._take_path(waypoints_m, dt_s, speed_scale)
        P = self.params
        obs = _or_empty(obstacles_xy_m)
        p = np.array([float(pose[0]), float(pose[1])])
        theta = float(pose[2])
        goal = path[-1]
        v_max = P.max_speed_m_s * speed_scale
        d_goal = float(np.hypot(*(goal - p)))
        w_pp = 0.0
        if d_goal <= P.goal_tolerance_m:
            v_des = 0.0
            self.target_m = goal.copy()
            self.min_clearance_m = repulsive_force(p, obs, 0.0, P.influence_m,
                                                   P.robot_radius_m)[1]
            self._omega_filt = 0.0
            w_des = 0.0
        else:
            seg, frac, _ = project_on_path(path, p, self._segment)
            self._segment = seg
            target = point_ahead(path, seg, frac, P.pursuit_lookahead_m)
            tangent = path[seg + 1] - path[seg]
            if float(np.hypot(*tangent)) < 1e-9:
                tangent = target - p
            tau = tangent / max(float(np.hypot(*tangent)), 1e-9)
            nrm = np.array([-tau[1], tau[0]])
            f_rep, rho_min = repulsive_force(p, obs, P.k_rep, P.influence_m, P.robot_radius_m)
            self.min_clearance_m = rho_min
            # corridor-aware correction: across part damped, filtered and bounded
            shift = max(-P.max_correction_m, min(P.max_correction_m,
                                                 P.across_gain * float(f_rep @ nrm)))
            a = 1.0 if P.correction_filter_s == 0 else min(1.0, dt_s / P.correction_filter_s)
            if abs(shift) > abs(self.correction_m) and shift * self.correction_m >= 0:
                a = 1.0  # fast attack (a wall corner coming close), slow release
            self.correction_m += a * (shift - self.correction_m)
            target = target + self.correction_m * nrm
            if float(np.hypot(*(target - p))) < 1e-6:
                target = goal
            self.target_m = target
            brake = 1.0 / (1.0 + P.along_brake_gain * max(-float(f_rep @ tau), 0.0))
            d = target - p
            c, s = math.cos(theta), math.sin(theta)
            xr, yr = d[0] * c + d[1] * s, -d[0] * s + d[1] * c
            e = math.atan2(yr, xr)
            if abs(e) > P.turn_in_place_rad:
                v_des = 0.0
                w_des = math.copysign(P.max_omega_rad_s, e)
                self._omega_filt = w_des
            else:
                kappa = 2.0 * yr / max(xr * xr + yr * yr, 1e-12)
                v_des = v_max * brake
                if abs(kappa) * P.min_turn_radius_m > 1.0:
                    v_des /= abs(kappa) * P.min_turn_radius_m
                v_des = min(v_des, v_max * d_goal / P.slow_radius_m,
                            math.sqrt(2.0 * P.max_accel_m_s2 * d_goal))
                ahead = free_distance_ahead(p, theta, obs, P.robot_radius_m)
                self.free_ahead_m = ahead
                if math.isfinite(ahead):
                    v_des = min(v_des, math.sqrt(2.0 * P.max_accel_m_s2
                                                 * max(ahead - P.stop_margin_m, 0.0)))
                v_des = min(max(v_des, 0.0), v_max)
                # the arc at the speed actually reachable this tick; at standstill
                # turn towards the target with the proportional law
                v_next = min(max(v_des, self.v_m_s - P.max_accel_m_s2 * dt_s),
                             self.v_m_s + P.max_accel_m_s2 * dt_s)
                w_pp = v_next * kappa if v_next > 1e-3 else P.k_heading * e
                b = 1.0 if P.heading_damping_s == 0 else min(1.0, dt_s / P.heading_damping_s)
                self._omega_filt += b * (w_pp - self._omega_filt)
                w_des = self._omega_filt
        return self._limited(v_des, w_des, v_max, dt_s)


CONTROLLERS: dict[str, type[APFController]] = {
    "apf": APFController,
    "pure_pursuit": PurePursuitController,
}
"""Local controllers by config name (``nav.controller.kind``)."""


def make_controller(kind: str, params: ControllerParams | None = None) -> APFController:
    """The controller registered as ``kind`` (see :data:`CONTROLLERS`)."""
    try:
        cls = CONTROLLERS[kind]
    except KeyError:
        raise ValueError(f"unknown controller {kind!r}; known: {sorted(CONTROLLERS)}") from None
    return cls(params)


def _or_empty(obstacles: np.ndarray | None) -> np.ndarray:
    return np.zeros((0, 2)) if obstacles is None else obstacles
