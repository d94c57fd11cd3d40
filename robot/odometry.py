"""Wheel odometry: cumulative encoder ticks -> planar pose with covariance.

One implementation for simulated and real ticks (pure NumPy).

Pose integration (exact for a constant-curvature arc sampled at the midpoint
heading, second order in the step): with wheel travel ``d_l, d_r`` (m) since the
last sample, ``d = (d_l + d_r) / 2`` and ``dtheta = (d_r - d_l) / L``::

    x     += d cos(theta + dtheta / 2)
    y     += d sin(theta + dtheta / 2)
    theta += dtheta

Covariance: the odometry motion model of Thrun, Burgard and Fox,
*Probabilistic Robotics* (2005), sec. 5.4, table 5.5/5.6. A motion is
``u = (delta_rot1, delta_trans, delta_rot2)`` with noise variances::

    var(rot1)  = alpha1 rot1^2  + alpha2 trans^2
    var(trans) = alpha3 trans^2 + alpha4 (rot1^2 + rot2^2)
    var(rot2)  = alpha1 rot2^2  + alpha2 trans^2

and the pose covariance is propagated with the Jacobians of the motion
``g(x, u)`` (sec. 7.4, EKF prediction): ``P <- G P G^T + V M V^T``.

Gyro-fused heading (``heading="gyro"``), as the Kobuki driver does: the wheels give
the distance ``d``, the gyro the rotation, ``dtheta = (w[k-1] + w[k]) / 2 * dt`` (the
trapezoid of the feedback's ``gyro_z_rad_s`` over the device-time step); a sample
without a gyro reading falls back to the wheels. A wheelbase error or turn slip
then no longer corrupts the heading; the gyro's bias drifts it instead.

The ``delta^2`` terms make the model depend on how the motion is cut into
pieces, so (like AMCL's ``update_min_d`` / ``update_min_a``) the noise is
applied per *key segment*: the motion since the last key is accumulated and
becomes one noisy motion ``u`` once it exceeds ``key_distance_m`` or
``key_angle_rad``; :attr:`Odometry.covariance` also includes the pending
partial segment. The pose itself integrates every sample. A segment shorter
than 1 cm counts as a turn on the spot (``rot1 = 0``, all rotation in
``rot2``), as in AMCL, since the direction of a tiny displacement is noise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from apfnav.robot.drive import WheelFeedback, WheelParams

HEADING_SOURCES = ("wheels", "gyro")
"""Where :class:`Odometry` takes its rotation from."""
_INT32_SPAN = 1 << 32
_INT32_HALF = 1 << 31


@dataclass(frozen=True)
class Pose2D:
    """Planar pose: position (m) and heading (rad, wrapped to [-pi, pi))."""

    x_m: float
    y_m: float
    theta_rad: float


def wrap_angle(theta_rad: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle (or an array of them, elementwise) to [-pi, pi) (rad).

    The one place the project writes ``(theta + pi) mod 2 pi - pi``."""
    return (theta_rad + math.pi) % (2.0 * math.pi) - math.pi


def tick_delta(new: int, old: int) -> int:
    """Signed difference of two int32 tick counters, handling wrap-around."""
    return ((int(new) - int(old) + _INT32_HALF) % _INT32_SPAN) - _INT32_HALF


def motion_noise(alphas: Sequence[float], rot1: float, trans: float, rot2: float
                 ) -> np.ndarray:
    """Diagonal 3x3 covariance ``M`` of ``(rot1, trans, rot2)`` (Prob. Robotics tab. 5.6)."""
    a1, a2, a3, a4 = alphas
    return np.diag([
        a1 * rot1 ** 2 + a2 * trans ** 2,
        a3 * trans ** 2 + a4 * (rot1 ** 2 + rot2 ** 2),
        a1 * rot2 ** 2 + a2 * trans ** 2,
    ])


def motion_jacobians(theta_rad: float, rot1: float, trans: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of ``g(x, u)`` w.r.t. the pose (G) and to ``u = (rot1, trans, rot2)`` (V).

    ``g``: ``x' = x + trans cos(theta + rot1)``, ``y' = y + trans sin(theta + rot1)``,
    ``theta' = theta + rot1 + rot2``.
    """
    c, s = math.cos(theta_rad + rot1), math.sin(theta_rad + rot1)
    G = np.array([[1.0, 0.0, -trans * s], [0.0, 1.0, trans * c], [0.0, 0.0, 1.0]])
    V = np.array([[-trans * s, c, 0.0], [trans * c, s, 0.0], [1.0, 0.0, 1.0]])
    return G, V


class Odometry:
    """Dead reckoning from cumulative wheel ticks, with covariance.

    Parameters
    ----------
    wheel: wheel radius, separation and ticks per revolution.
    alphas: ``(alpha1, alpha2, alpha3, alpha4)`` of the odometry motion model
        (rad^2/rad^2, rad^2/m^2, m^2/m^2, m^2/rad^2), all >= 0.
    x0: initial pose ``(x_m, y_m, theta_rad)``.
    key_distance_m, key_angle_rad: motion after which the accumulated segment is
        committed as one noisy motion (see the module docstring).
    heading: ``"wheels"`` (default) or ``"gyro"`` (gyro-fused heading, see above).

    The first :meth:`update` only records the tick counters (no motion).
    """

    def __init__(self, wheel: WheelParams | None = None,
                 alphas: Sequence[float] = (0.01, 0.01, 0.01, 0.01),
                 x0: Sequence[float] = (0.0, 0.0, 0.0),
                 key_distance_m: float = 0.2, key_angle_rad: float = math.pi / 6,
                 heading: str = "wheels") -> None:
        self.wheel = wheel if wheel is not None else WheelParams()
        if heading not in HEADING_SOURCES:
            raise ValueError(f"heading must be one of {HEADING_SOURCES}, got {heading!r}")
        self.heading = heading
        self._last_gyro: tuple[int, float] | None = None   # (device_time_us, rate)
        alphas = tuple(float(a) for a in alphas)
        if len(alphas) != 4 or not all(math.isfinite(a) and a >= 0 for a in alphas):
            raise ValueError(f"alphas must be four finite values >= 0, got {alphas!r}")
        if len(x0) != 3 or not all(math.isfinite(float(v)) for v in x0):
            raise ValueError(f"x0 must be (x_m, y_m, theta_rad), got {tuple(x0)!r}")
        for name, value in (("key_distance_m", key_distance_m), ("key_angle_rad", key_angle_rad)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")
        self.alphas = alphas
        self.min_trans_m = 0.01
        """Below this displacement a segment counts as a turn on the spot (rot1 = 0)."""
        self.key_distance_m = float(key_distance_m)
        self.key_angle_rad = float(key_angle_rad)
        self._x = np.array([float(v) for v in x0])
        self._x[2] = wrap_angle(self._x[2])
        self._P_key = np.zeros((3, 3))
        self._key = self._x.copy()          # pose at the last key
        self._seg_dist = 0.0                # |path| travelled since the key (m)
        self._seg_angle = 0.0               # |rotation| since the key (rad)
        self._last: tuple[int, int] | None = None
        self.distance_m = 0.0
        """Total path length travelled (m)."""

    @property
    def pose(self) -> Pose2D:
        return Pose2D(float(self._x[0]), float(self._x[1]), float(self._x[2]))

    @property
    def covariance(self) -> np.ndarray:
        """3x3 covariance of (x_m, y_m, theta_rad) (m^2, m rad, rad^2)."""
        return self._propagate(self._P_key)

    def reset(self, x0: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """Restart at pose ``x0`` with zero covariance; keeps the tick reference."""
        self._x = np.array([float(v) for v in x0])
        self._x[2] = wrap_angle(self._x[2])
        self._P_key = np.zeros((3, 3))
        self._key = self._x.copy()
        self._seg_dist = self._seg_angle = 0.0

    def update(self, fb: WheelFeedback) -> Pose2D:
        """Integrate one feedback sample; return the new pose."""
        ticks = (int(fb.ticks_left), int(fb.ticks_right))
        gyro = None
        if self.heading == "gyro" and fb.gyro_z_rad_s is not None:
            now = (int(fb.device_time_us), float(fb.gyro_z_rad_s))
            if self._last_gyro is not None and self._last is not None:
                dt_s = (now[0] - self._last_gyro[0]) * 1e-6
                gyro = 0.5 * (now[1] + self._last_gyro[1]) * dt_s
            self._last_gyro = now
        if self._last is None:
            self._last = ticks
            return self.pose
        dl_ticks = tick_delta(ticks[0], self._last[0])
        dr_ticks = tick_delta(ticks[1], self._last[1])
        self._last = ticks
        k = self.wheel.rad_per_tick * self.wheel.radius_m
        self.integrate(dl_ticks * k, dr_ticks * k, dtheta_rad=gyro)
        return self.pose

    def integrate(self, d_left_m: float, d_right_m: float,
                  dtheta_rad: float | None = None) -> None:
        """Integrate a wheel travel increment (m per wheel) directly; ``dtheta_rad``
        (e.g. from the gyro) replaces the wheels' rotation when given."""
        d = 0.5 * (d_left_m + d_right_m)
        dtheta = ((d_right_m - d_left_m) / self.wheel.separation_m if dtheta_rad is None
                  else float(dtheta_rad))
        theta_mid = self._x[2] + 0.5 * dtheta
        self._x[0] += d * math.cos(theta_mid)
        self._x[1] += d * math.sin(theta_mid)
        self._x[2] = wrap_angle(self._x[2] + dtheta)
        self.distance_m += abs(d)
        self._seg_dist += abs(d)
        self._seg_angle += abs(dtheta)
        if self._seg_dist >= self.key_distance_m or self._seg_angle >= self.key_angle_rad:
            self._P_key = self._propagate(self._P_key)
            self._key = self._x.copy()
            self._seg_dist = self._seg_angle = 0.0

    def _segment(self) -> tuple[float, float, float]:
        """The motion since the key as ``(rot1, trans, rot2)`` (signed trans, |rot1| <= pi/2)."""
        dx, dy = self._x[0] - self._key[0], self._x[1] - self._key[1]
        trans = math.hypot(dx, dy)
        if trans < self.min_trans_m:
            # turning on the spot: the direction of a tiny displacement is noise, so
            # (as AMCL does) put all the rotation in rot2
            return 0.0, trans, wrap_angle(self._x[2] - self._key[2])
        rot1 = wrap_angle(math.atan2(dy, dx) - self._key[2])
        if abs(rot1) > 0.5 * math.pi:       # driving backwards: negative trans
            rot1 = wrap_angle(rot1 + math.pi)
            trans = -trans
        rot2 = wrap_angle(self._x[2] - self._key[2] - rot1)
        return rot1, trans, rot2

    def _propagate(self, P: np.ndarray) -> np.ndarray:
        rot1, trans, rot2 = self._segment()
        if rot1 == 0.0 and trans == 0.0 and rot2 == 0.0:
            return P.copy()
        G, V = motion_jacobians(float(self._key[2]), rot1, trans)
        M = motion_noise(self.alphas, rot1, trans, rot2)
        return G @ P @ G.T + V @ M @ V.T


def sample_motion_odometry(pose: np.ndarray, rot1: float, trans: float, rot2: float,
                           alphas: Sequence[float], rng: np.random.Generator) -> np.ndarray:
    """Draw poses after a noisy odometry motion (Probabilistic Robotics tab. 5.6).

    Parameters
    ----------
    pose: (N, 3) poses (x_m, y_m, theta_rad).
    rot1, trans, rot2: the measured motion.
    alphas: model parameters as in :class:`Odometry`.
    rng: the random generator.

    Returns
    -------
    (N, 3) sampled poses.
    """
    pose = np.atleast_2d(np.asarray(pose, dtype=float))
    n = pose.shape[0]
    sd = np.sqrt(np.diag(motion_noise(alphas, rot1, trans, rot2)))
    r1 = rot1 + sd[0] * rng.standard_normal(n)
    tr = trans + sd[1] * rng.standard_normal(n)
    r2 = rot2 + sd[2] * rng.standard_normal(n)
    out = np.empty_like(pose)
    out[:, 0] = pose[:, 0] + tr * np.cos(pose[:, 2] + r1)
    out[:, 1] = pose[:, 1] + tr * np.sin(pose[:, 2] + r1)
    out[:, 2] = pose[:, 2] + r1 + r2
    return out
