"""Synthetic ground truth for tests and benchmarks: movers, noisy detections, depth images.

Nothing here is used by the pipeline itself; it produces inputs with known answers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from apfnav.nav.grid import GridMap
from apfnav.robot.camera import CameraIntrinsics
from apfnav.tracking.detect import Detection
from apfnav.tracking.noise import measurement_covariance


@dataclass
class PolylineMover:
    """A mover walking a polyline at constant speed (closed: a patrol loop).

    Attributes
    ----------
    waypoints_m: (K, 2) vertices (m).
    speed_m_s: speed along the path (m/s).
    closed: loop back from the last vertex to the first.
    t0_s: time at which it is at ``waypoints_m[0]`` (s); it waits there before.
    radius_m: body radius (m).
    """

    waypoints_m: np.ndarray
    speed_m_s: float
    closed: bool = True
    t0_s: float = 0.0
    radius_m: float = 0.25

    def __post_init__(self) -> None:
        W = np.asarray(self.waypoints_m, dtype=float)
        self.waypoints_m = np.vstack([W, W[:1]]) if self.closed else W
        seg = np.diff(self.waypoints_m, axis=0)
        self._cum = np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])

    @property
    def length_m(self) -> float:
        return float(self._cum[-1])

    def position(self, t_s: np.ndarray | float) -> np.ndarray:
        """(..., 2) position at time ``t_s`` (past the end of an open path: stays there)."""
        s = np.maximum(np.asarray(t_s, dtype=float) - self.t0_s, 0.0) * self.speed_m_s
        s = np.mod(s, self.length_m) if self.closed else np.minimum(s, self.length_m)
        x = np.interp(s, self._cum, self.waypoints_m[:, 0])
        y = np.interp(s, self._cum, self.waypoints_m[:, 1])
        return np.stack([x, y], axis=-1)


def straight_mover(start_m, velocity_m_s, duration_s: float, t0_s: float = 0.0,
                   radius_m: float = 0.25) -> PolylineMover:
    """An open-path mover from ``start_m`` at ``velocity_m_s`` for ``duration_s``."""
    p0 = np.asarray(start_m, dtype=float)
    v = np.asarray(velocity_m_s, dtype=float)
    return PolylineMover(np.stack([p0, p0 + v * duration_s]), float(np.hypot(*v)),
                         closed=False, t0_s=t0_s, radius_m=radius_m)


def noisy_detection(true_xy_m: np.ndarray, sensor_xy_m: np.ndarray, rng: np.random.Generator,
                    radius_m: float = 0.25, centroid_sigma_m: float = 0.02) -> Detection:
    """A :class:`Detection` at ``true_xy_m`` plus noise drawn from its own covariance."""
    R = measurement_covariance(true_xy_m, sensor_xy_m, centroid_sigma_m)
    z = rng.multivariate_normal(np.asarray(true_xy_m, dtype=float), R)
    rng_m = float(np.hypot(*(z - np.asarray(sensor_xy_m, dtype=float))))
    return Detection(centroid_m=z, extent_m=np.array([2 * radius_m, 2 * radius_m]),
                     covariance=R, n_points=50, range_m=rng_m, radius_m=radius_m)


def render_depth(intrinsics: CameraIntrinsics, T_world_cam: np.ndarray,
                 cylinders: list[tuple[float, float, float, float]],
                 room_m: tuple[float, float, float, float] | None = None,
                 max_range_m: float = 10.0) -> np.ndarray:
    """Analytic depth image (m, along the optical axis) of upright cylinders on a floor.

    Ray casting per pixel: the optical-frame ray ``d_c = ((u - cx)/fx, (v - cy)/fy, 1)``
    has unit z, so the ray parameter of a hit is its depth. Surfaces: the floor
    ``z = 0``; optionally the four walls of the room ``(xmin, ymin, xmax, ymax)``;
    cylinders ``(x, y, radius, height)`` standing on the floor. Pixels hitting
    nothing within ``max_range_m`` are 0 (no reading).
    """
    K = intrinsics
    v, u = np.mgrid[0:K.height, 0:K.width].astype(float)
    d_c = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u)], axis=-1)
    T = np.asarray(T_world_cam, dtype=float)
    d = d_c @ T[:3, :3].T
    o = T[:3, 3]
    best = np.full(u.shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        tf = -o[2] / d[..., 2]
        best = np.where((tf > 0), np.minimum(best, tf), best)
        if room_m is not None:
            xmin, ymin, xmax, ymax = room_m
            for axis, val in ((0, xmin), (0, xmax), (1, ymin), (1, ymax)):
                tw = (val - o[axis]) / d[..., axis]
                zw = o[2] + tw * d[..., 2]
                best = np.where((tw > 0) & (zw >= 0), np.minimum(best, tw), best)
        for cx, cy, r, h in cylinders:
            ox, oy = o[0] - cx, o[1] - cy
            a = d[..., 0] ** 2 + d[..., 1] ** 2
            b = 2 * (ox * d[..., 0] + oy * d[..., 1])
            c = ox * ox + oy * oy - r * r
            disc = b * b - 4 * a * c
            tc = (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a)
            zc = o[2] + tc * d[..., 2]
            ok = (disc >= 0) & (tc > 0) & (zc >= 0) & (zc <= h)
            best = np.where(ok, np.minimum(best, tc), best)
    best[~np.isfinite(best) | (best > max_range_m)] = 0.0
    return best.astype(np.float32)


def visible_cylinder_points(centre_xy_m: np.ndarray, radius_m: float, sensor_xy_m: np.ndarray,
                            rng: np.random.Generator, n_columns: int = 20,
                            heights_m: np.ndarray | None = None,
                            noise_sigma_m: float = 0.005) -> np.ndarray:
    """(n_columns * len(heights), 3) points on the sensor-facing half of a cylinder.

    Columns are spread uniformly across the visible width (as image columns
    are), plus isotropic Gaussian noise ``noise_sigma_m``.
    """
    hs = np.linspace(0.2, 1.6, 8) if heights_m is None else np.asarray(heights_m, dtype=float)
    c = np.asarray(centre_xy_m, dtype=float)
    u = c - np.asarray(sensor_xy_m, dtype=float)
    u /= np.hypot(*u)
    n = np.array([-u[1], u[0]])
    lat = np.linspace(-0.95, 0.95, n_columns) * radius_m
    dep = -np.sqrt(radius_m**2 - lat**2)
    xy = c + lat[:, None] * n + dep[:, None] * u
    pts = np.concatenate([np.column_stack([xy, np.full(len(xy), h)]) for h in hs])
    return pts + rng.normal(0.0, noise_sigma_m, pts.shape)


@dataclass
class CrossingScenario:
    """A straight mover crossing the robot's straight path (the intrusion scenario).

    Attributes
    ----------
    path_xy_m: (2, 2) the robot's path, a horizontal segment at ``y = path_y_m`` (m).
    mover: the :class:`PolylineMover` (open, straight, from one side of the path).
    times_s: (N,) frame times (s).
    entry_s: first frame time at which the mover's centre is within
        ``robot_radius_m + mover.radius_m`` of the path line (s).
    crossing_xy_m: (2,) where the mover's centre crosses the path line (m).
    robot_radius_m: the robot radius used for ``entry_s`` (m).
    """

    path_xy_m: np.ndarray
    mover: PolylineMover
    times_s: np.ndarray
    entry_s: float
    crossing_xy_m: np.ndarray
    robot_radius_m: float

    @property
    def path_y_m(self) -> float:
        return float(self.path_xy_m[0, 1])


def crossing_scenario(rng: np.random.Generator, dt_s: float = 1 / 30,
                      speed_m_s: tuple[float, float] = (0.4, 1.0),
                      angle_rad: float = 0.5, path_offset_m: tuple[float, float] = (0.0, 0.25),
                      start_x_m: float = 1.5, distance_m: float = 3.5,
                      robot_radius_m: float = 0.2, duration_s: float = 12.0
                      ) -> CrossingScenario:
    """Draw a :class:`CrossingScenario` (the intrusion benchmark's and tests' one copy).

    The path is ``[[-3, yc], [3, yc]]`` with ``yc ~ U(path_offset_m)`` (its alignment
    with a 0.25 m grid aliases the entry by up to half a cell); the mover starts at
    ``(U(-start_x_m, start_x_m), yc +- distance_m)`` and walks towards the path at a
    speed ``~ U(speed_m_s)`` and a heading ``~ U(-angle_rad, angle_rad)`` off the
    normal, for ``duration_s``. Draws, in order: yc, speed, angle, side, start x.
    """
    yc = float(rng.uniform(*path_offset_m))
    path = np.array([[-3.0, yc], [3.0, yc]])
    speed, ang = rng.uniform(*speed_m_s), rng.uniform(-angle_rad, angle_rad)
    side = rng.choice([-1, 1])
    v = speed * np.array([np.sin(ang), -side * np.cos(ang)])
    p0 = np.array([rng.uniform(-start_x_m, start_x_m), yc + side * distance_m])
    m = straight_mover(p0, v, duration_s)
    ts = np.arange(0.0, duration_s, dt_s)
    inside = np.abs(m.position(ts)[:, 1] - yc) <= robot_radius_m + m.radius_m
    t_entry = float(ts[np.argmax(inside)])
    t_cross = (p0[1] - yc) / -v[1]
    return CrossingScenario(path, m, ts, t_entry, p0 + v * t_cross, robot_radius_m)


def occupied_cell_points(grid: GridMap, sensor_xy_m: np.ndarray, rng: np.random.Generator,
                         range_max_m: float = 4.0, heights_m: np.ndarray | None = None,
                         noise_sigma_m: float = 0.01) -> np.ndarray:
    """(N, 3) points on the static structure of ``grid``: the centre of every occupied
    cell within ``range_max_m`` of the sensor, at each of ``heights_m``, plus isotropic
    Gaussian noise (no occlusion: every such cell is seen, the hardest case for
    static-structure rejection)."""
    hs = np.linspace(0.2, 1.6, 4) if heights_m is None else np.asarray(heights_m, dtype=float)
    r, c = np.nonzero(grid.occupied)
    xy = grid.cell_to_world(np.stack([c, r], axis=1))
    s = np.asarray(sensor_xy_m, dtype=float).reshape(1, 2)
    xy = xy[np.hypot(*(xy - s).T) <= range_max_m]
    pts = np.concatenate([np.column_stack([xy, np.full(len(xy), h)]) for h in hs])
    return pts + rng.normal(0.0, noise_sigma_m, pts.shape)


def misplace(points_world: np.ndarray, true_xy_m: np.ndarray, offset_m: np.ndarray,
             dtheta_rad: float = 0.0) -> np.ndarray:
    """Points as a robot with a wrong pose maps them: rotated by ``dtheta_rad`` about
    ``true_xy_m`` and shifted by ``offset_m`` (the believed minus the true position)."""
    P = np.array(points_world, dtype=float)
    c, s = np.cos(dtheta_rad), np.sin(dtheta_rad)
    d = P[:, :2] - np.asarray(true_xy_m, dtype=float)
    P[:, 0] = true_xy_m[0] + offset_m[0] + c * d[:, 0] - s * d[:, 1]
    P[:, 1] = true_xy_m[1] + offset_m[1] + s * d[:, 0] + c * d[:, 1]
    return P
