"""Systematic odometry errors of a real base (UMBmark types), without PyBullet.

The simulated base (:mod:`apfnav.robot.sim_base`) applies them to its encoder
increments; the config takes its defaults from here (one source).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from apfnav.robot.drive import WheelParams


@dataclass(frozen=True)
class OdometryErrors:
    """Systematic odometry errors of a real base (see the module docstring).

    Defaults (what enabling them gives): in the range UMBmark measured on
    uncalibrated small differential-drive bases (Borenstein & Feng, "Measurement and
    correction of systematic odometry errors in mobile robots", IEEE T-RA 12(6),
    1996: wheel-diameter ratios of a few 1e-3, wheelbase errors of about 1 %).

    wheel_diameter_ratio : ``E_d = D_R / D_L`` (1.003).
    wheelbase_ratio : ``E_b = b_actual / b_nominal`` (1.01).
    scale : ``E_s = mean actual diameter / nominal`` (1.0).
    slip_turn_per_rad_s : extra wheelbase-like error per rad/s of yaw rate, the
        lateral scrub of turning (0.0).
    """

    wheel_diameter_ratio: float = 1.003
    wheelbase_ratio: float = 1.01
    scale: float = 1.0
    slip_turn_per_rad_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("wheel_diameter_ratio", "wheelbase_ratio", "scale"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.5 < v < 2.0):
                raise ValueError(f"{name} must be in (0.5, 2), got {v!r}")
        if not (math.isfinite(self.slip_turn_per_rad_s) and self.slip_turn_per_rad_s >= 0):
            raise ValueError(f"slip_turn_per_rad_s must be >= 0, got "
                             f"{self.slip_turn_per_rad_s!r}")

    def encoder_increments(self, d_left_rad: float, d_right_rad: float, dt_s: float,
                           wheel: WheelParams) -> tuple[float, float]:
        """Wheel angle increments (rad) as the encoders of the erring base report them."""
        e_d, e_s = self.wheel_diameter_ratio, self.scale
        left = d_left_rad * (e_d + 1.0) / (2.0 * e_s)
        right = d_right_rad * (1.0 / e_d + 1.0) / (2.0 * e_s)
        omega = abs(wheel.radius_m * (d_right_rad - d_left_rad) / wheel.separation_m
                    / max(dt_s, 1e-9))
        k = self.wheelbase_ratio * (1.0 + self.slip_turn_per_rad_s * omega)
        mean, diff = 0.5 * (left + right), (right - left) * k
        return mean - 0.5 * diff, mean + 0.5 * diff
