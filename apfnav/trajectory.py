"""The robot's planned trajectory in time: waypoints plus a speed profile.

Pure NumPy. The predictor needs where the robot *will be* at each prediction
step; we assume it follows the remaining polyline at a constant speed (the
commanded cruise speed times the current avoidance scale), which is what the
local controller does between turns.
"""

from __future__ import annotations

import numpy as np


def remaining_path(pose_xy: np.ndarray, waypoints_m: np.ndarray, index: int) -> np.ndarray:
    """(K, 2) polyline from the robot's position through waypoints ``index..end``."""
    wp = np.asarray(waypoints_m, dtype=float).reshape(-1, 2)
    return np.vstack([np.asarray(pose_xy, dtype=float).reshape(1, 2), wp[index:]])


def sample_along(path_m: np.ndarray, speed_m_s: float, step_s: float, horizon_s: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Positions along ``path_m`` (K, 2) at times ``0, step, ..., horizon`` (s).

    The robot moves at ``speed_m_s`` along the polyline and stays at its end.
    Returns ``(times_s (T,), xy_m (T, 2))`` with ``T = floor(horizon/step) + 1``.
    """
    if step_s <= 0:
        raise ValueError(f"step_s must be > 0, got {step_s!r}")
    if horizon_s < 0:
        raise ValueError(f"horizon_s must be >= 0, got {horizon_s!r}")
    path = np.asarray(path_m, dtype=float).reshape(-1, 2)
    times = np.arange(int(np.floor(horizon_s / step_s + 1e-9)) + 1) * step_s
    if len(path) == 1:
        return times, np.repeat(path, len(times), axis=0)
    seg = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.clip(times * max(speed_m_s, 0.0), 0.0, cum[-1])
    x = np.interp(s, cum, path[:, 0])
    y = np.interp(s, cum, path[:, 1])
    return times, np.stack([x, y], axis=1)
