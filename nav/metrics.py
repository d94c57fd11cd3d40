"""Path-smoothness metrics (Arena-Rosnav conventions; Kaestner et al. 2022,
"Arena-Rosnav 2.0"): pure functions over a driven trajectory."""

from __future__ import annotations

import numpy as np
from apfnav.robot.odometry import wrap_angle


def angle_over_length_rad_m(path_xy: np.ndarray, headings_rad: np.ndarray | None = None
                            ) -> float:
    """Total absolute heading change per metre driven (rad/m).

    ``sum_k |wrap(h[k+1] - h[k])| / sum_k |p[k+1] - p[k]|``. With ``headings_rad``
    (N,) the robot's yaw samples are used (turning in place counts); without, the
    headings of the path's own segments (zero-length segments skipped).

    Parameters
    ----------
    path_xy: (N, 2) positions (m).
    headings_rad: optional (N,) yaw at each position (rad).

    Returns
    -------
    rad per m; 0 for a path shorter than 1 mm.
    """
    p = np.asarray(path_xy, float).reshape(-1, 2)
    seg = np.diff(p, axis=0)
    step = np.hypot(seg[:, 0], seg[:, 1])
    length = float(step.sum())
    if length < 1e-3:
        return 0.0
    if headings_rad is None:
        h = np.arctan2(seg[step > 1e-9, 1], seg[step > 1e-9, 0])
    else:
        h = np.asarray(headings_rad, float).reshape(-1)
        if len(h) != len(p):
            raise ValueError(f"headings_rad has {len(h)} samples, path_xy {len(p)}")
    dh = np.diff(h)
    dh = wrap_angle(dh)
    return float(np.abs(dh).sum() / length)


def jerk_rms_m_s3(t_s: np.ndarray, v_m_s: np.ndarray) -> float:
    """RMS of the linear jerk ``d^2 v / dt^2`` (m/s^3) of a speed trace.

    Second-order central differences (``np.gradient`` twice, second-order edges),
    exact for speeds quadratic in time. Fewer than 3 samples: 0.

    Parameters
    ----------
    t_s: (N,) strictly increasing times (s).
    v_m_s: (N,) forward speed (m/s).
    """
    t = np.asarray(t_s, float).reshape(-1)
    v = np.asarray(v_m_s, float).reshape(-1)
    if len(t) != len(v):
        raise ValueError(f"t_s has {len(t)} samples, v_m_s {len(v)}")
    if len(t) < 3:
        return 0.0
    if not (np.diff(t) > 0).all():
        raise ValueError("t_s must be strictly increasing")
    a = np.gradient(v, t, edge_order=2)
    j = np.gradient(a, t, edge_order=2)
    return float(np.sqrt(np.mean(j * j)))
