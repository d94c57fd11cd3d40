"""The base's single-axis (yaw) MEMS gyro model.

Discrete at the feedback rate ``f`` (step ``dt = 1 / f``), the standard rate-gyro
error model (IEEE Std 952, simplified; Woodman, "An introduction to inertial
navigation", Cambridge TR-696, 2007, sec. 4)::

    w_meas[k] = w_true[k] + b[k] + n[k],   n[k] ~ N(0, (N sqrt(f))^2)
    b[k + 1]  = b[k] + N(0, (K sqrt(dt))^2),   b[0] = bias_rad_s

with ``N`` the rate noise density ((rad/s)/sqrt(Hz); angle random walk) and ``K`` the
bias random walk ((rad/s)/sqrt(s)).

Defaults are datasheet-class for the MEMS yaw gyros of small bases (the Kobuki's
is factory calibrated, 110 deg/s range; ST L3G4200D / L3GD20 class parts list
a rate noise density of 0.03 deg/s/sqrt(Hz)): noise density 0.03 deg/s/sqrt(Hz),
residual bias after the start-up calibration 0.1 deg/s, bias random walk
0.005 deg/s/sqrt(s) (about 1 deg/s drift of the bias over a day would be 0.3;
these parts drift most with temperature, which is not modelled).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class GyroParams:
    """Yaw gyro errors (see the module docstring); all >= 0 except the bias."""

    bias_rad_s: float = 0.1 * _DEG
    noise_density_rad_s_rthz: float = 0.03 * _DEG
    bias_walk_rad_s_rts: float = 0.005 * _DEG

    def __post_init__(self) -> None:
        if not math.isfinite(self.bias_rad_s):
            raise ValueError(f"bias_rad_s must be finite, got {self.bias_rad_s!r}")
        for name in ("noise_density_rad_s_rthz", "bias_walk_rad_s_rts"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v!r}")


class Gyro:
    """A yaw gyro sampled at ``rate_hz`` with its own generator."""

    def __init__(self, params: GyroParams, rate_hz: float, rng: np.random.Generator) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        self.params = params
        self.rate_hz = float(rate_hz)
        self.rng = rng
        self.bias_rad_s = float(params.bias_rad_s)
        """The current bias (rad/s)."""
        self._noise_sd = params.noise_density_rad_s_rthz * math.sqrt(self.rate_hz)
        self._walk_sd = params.bias_walk_rad_s_rts * math.sqrt(1.0 / self.rate_hz)

    def measure(self, true_rate_rad_s: float) -> float:
        """One sample (rad/s) of the true yaw rate; advances the bias by one step."""
        z = self.rng.standard_normal(2)
        out = float(true_rate_rad_s) + self.bias_rad_s + self._noise_sd * float(z[0])
        self.bias_rad_s += self._walk_sd * float(z[1])
        return out
