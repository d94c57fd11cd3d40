"""Odometry deltas and the sample motion models of AMCL (``alpha1..alpha5``).

Thrun, Burgard and Fox, *Probabilistic Robotics* (2005), sec. 5.4, table 5.6
(``sample_motion_model_odometry``), as ``nav2_amcl`` implements it
(``DifferentialMotionModel`` / ``OmniMotionModel``). The odometry motion from pose
``o`` to ``o'`` (odom frame) is ``rot1 = atan2(dy, dx) - theta`` (0 when the
displacement is under 1 cm), ``trans = hypot(dx, dy)``, ``rot2 = dtheta - rot1``.

Differential: with ``n1 = min(|rot1|, |pi - rot1|)`` (driving backwards is not a
half turn), likewise ``n2``, every particle draws::

    rot1^ = rot1 - N(0, alpha1 n1^2 + alpha2 trans^2)
    trans^ = trans - N(0, alpha3 trans^2 + alpha4 (n1^2 + n2^2))
    rot2^ = rot2 - N(0, alpha1 n2^2 + alpha2 trans^2)
    x += trans^ cos(theta + rot1^), y += trans^ sin(theta + rot1^),
    theta += rot1^ + rot2^

(``N(0, v)`` a normal with variance ``v``). Omnidirectional: translation noise
``alpha3 trans^2 + alpha1 rot^2``, rotation ``alpha4 rot^2 + alpha2 trans^2``, strafe
``alpha1 rot^2 + alpha5 trans^2``. Units: alpha1 rad^2/rad^2, alpha2 rad^2/m^2,
alpha3 m^2/m^2, alpha4 m^2/rad^2, alpha5 m^2/m^2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from apfnav.robot.odometry import wrap_angle


def odometry_delta(old_xyt: Sequence[float], new_xyt: Sequence[float]
                   ) -> tuple[float, float, float]:
    """``(rot1_rad, trans_m, rot2_rad)`` of the odometry motion ``old -> new``."""
    dx, dy = float(new_xyt[0]) - float(old_xyt[0]), float(new_xyt[1]) - float(old_xyt[1])
    trans = math.hypot(dx, dy)
    rot1 = 0.0 if trans < 0.01 else float(wrap_angle(math.atan2(dy, dx) - float(old_xyt[2])))
    rot2 = float(wrap_angle(float(new_xyt[2]) - float(old_xyt[2]) - rot1))
    return rot1, trans, rot2


def sample_motion_diff(poses: np.ndarray, old_xyt: Sequence[float], new_xyt: Sequence[float],
                       alphas: Sequence[float], rng: np.random.Generator) -> np.ndarray:
    """Move (N, 3) particles by the odometry motion ``old -> new`` with the
    differential model's noise (module docstring); returns new (N, 3) poses."""
    a1, a2, a3, a4 = (float(a) for a in alphas[:4])
    rot1, trans, rot2 = odometry_delta(old_xyt, new_xyt)
    n1 = min(abs(rot1), abs(float(wrap_angle(rot1 - math.pi))))
    n2 = min(abs(rot2), abs(float(wrap_angle(rot2 - math.pi))))
    P = np.asarray(poses, dtype=float)
    n = len(P)
    e = rng.standard_normal((3, n))
    r1 = rot1 - math.sqrt(a1 * n1 ** 2 + a2 * trans ** 2) * e[0]
    tr = trans - math.sqrt(a3 * trans ** 2 + a4 * (n1 ** 2 + n2 ** 2)) * e[1]
    r2 = rot2 - math.sqrt(a1 * n2 ** 2 + a2 * trans ** 2) * e[2]
    out = np.empty_like(P)
    out[:, 0] = P[:, 0] + tr * np.cos(P[:, 2] + r1)
    out[:, 1] = P[:, 1] + tr * np.sin(P[:, 2] + r1)
    out[:, 2] = wrap_angle(P[:, 2] + r1 + r2)
    return out


def sample_motion_omni(poses: np.ndarray, old_xyt: Sequence[float], new_xyt: Sequence[float],
                       alphas: Sequence[float], rng: np.random.Generator) -> np.ndarray:
    """Move (N, 3) particles with the omnidirectional model (uses ``alpha5``)."""
    a1, a2, a3, a4, a5 = (float(a) for a in alphas[:5])
    dx, dy = float(new_xyt[0]) - float(old_xyt[0]), float(new_xyt[1]) - float(old_xyt[1])
    trans = math.hypot(dx, dy)
    rot = float(wrap_angle(float(new_xyt[2]) - float(old_xyt[2])))
    P = np.asarray(poses, dtype=float)
    e = rng.standard_normal((3, len(P)))
    t_hat = trans + math.sqrt(a3 * trans ** 2 + a1 * rot ** 2) * e[0]
    r_hat = rot + math.sqrt(a4 * rot ** 2 + a2 * trans ** 2) * e[1]
    s_hat = math.sqrt(a1 * rot ** 2 + a5 * trans ** 2) * e[2]
    bearing = float(wrap_angle(math.atan2(dy, dx) - float(old_xyt[2]))) + P[:, 2]
    cb, sb = np.cos(bearing), np.sin(bearing)
    out = np.empty_like(P)
    out[:, 0] = P[:, 0] + t_hat * cb + s_hat * sb
    out[:, 1] = P[:, 1] + t_hat * sb - s_hat * cb
    out[:, 2] = wrap_angle(P[:, 2] + r_hat)
    return out


MOTION_MODELS = {"differential": sample_motion_diff, "omnidirectional": sample_motion_omni}
"""Registry of motion models by name (Nav2: ``robot_model_type``)."""
