"""Moving obstacles: constant-speed motion along a waypoint polyline (pure NumPy).

A :class:`WaypointPath` gives the ground-truth position and velocity of a
mover at any simulated time, so the simulator can place its kinematic body
exactly (no integration drift) and evaluation can query it.

Modes
-----
``loop``: after the last waypoint, go straight back to the first and repeat
(the closing segment is part of the path). ``pingpong``: back and forth along
the polyline. ``once``: stop at the last waypoint. Before ``start_time_s`` the
mover waits at the first waypoint.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

import numpy as np

MODES = ("loop", "pingpong", "once")


class WaypointPath:
    """Constant-speed motion along a polyline.

    Parameters
    ----------
    waypoints_m: (K, 2) waypoints (m), K >= 2.
    speed_m_s: speed along the path (m/s), > 0.
    mode: ``loop``, ``pingpong`` or ``once``.
    start_time_s: time at which the motion starts (s), >= 0.
    name: prefix for error messages (e.g. ``movers[2]``).
    """

    def __init__(self, waypoints_m: Sequence[Sequence[float]], speed_m_s: float,
                 mode: str = "loop", start_time_s: float = 0.0, name: str = "mover") -> None:
        pts = np.asarray(waypoints_m, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
            raise ValueError(f"{name}.waypoints_m needs at least 2 [x, y] points, got "
                             f"{np.asarray(waypoints_m).tolist()!r}")
        if not np.all(np.isfinite(pts)):
            raise ValueError(f"{name}.waypoints_m must be finite, got {pts.tolist()!r}")
        if not (isinstance(speed_m_s, (int, float)) and math.isfinite(speed_m_s)
                and speed_m_s > 0):
            raise ValueError(f"{name}.speed_m_s must be > 0, got {speed_m_s!r}")
        if mode not in MODES:
            raise ValueError(f"{name}.mode must be one of {MODES}, got {mode!r}")
        if not (math.isfinite(start_time_s) and start_time_s >= 0):
            raise ValueError(f"{name}.start_time_s must be >= 0, got {start_time_s!r}")
        if mode == "loop":
            pts = np.vstack([pts, pts[:1]])
        elif mode == "pingpong":
            pts = np.vstack([pts, pts[-2::-1]])
        seg = np.diff(pts, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        if seg_len.sum() <= 0:
            raise ValueError(f"{name}.waypoints_m has zero length: {pts.tolist()!r}")
        self.mode = mode
        self.speed_m_s = float(speed_m_s)
        self.start_time_s = float(start_time_s)
        self._pts = pts
        self._seg = seg
        self._seg_len = seg_len
        self._cum = np.concatenate([[0.0], np.cumsum(seg_len)])
        self.length_m = float(self._cum[-1])
        # plain-float copies: state() runs every physics step, scalar numpy is slow
        self._cum_list = self._cum.tolist()
        self._len_list = seg_len.tolist()
        self._pts_list = [tuple(q) for q in pts.tolist()]
        self._seg_list = [tuple(q) for q in seg.tolist()]
        self._n_seg = len(self._len_list)
        """Length of one cycle of the path (m) (for ``once``: of the whole path)."""

    @property
    def period_s(self) -> float:
        """Duration of one cycle (s)."""
        return self.length_m / self.speed_m_s

    def state(self, time_s: float) -> tuple[float, float, float, float]:
        """Position and velocity ``(x_m, y_m, vx_m_s, vy_m_s)`` at ``time_s``."""
        s = (time_s - self.start_time_s) * self.speed_m_s
        if s <= 0.0:
            return float(self._pts[0, 0]), float(self._pts[0, 1]), 0.0, 0.0
        if self.mode == "once":
            if s >= self.length_m:
                return float(self._pts[-1, 0]), float(self._pts[-1, 1]), 0.0, 0.0
        else:
            s = s % self.length_m
        i = bisect.bisect_right(self._cum_list, s) - 1
        i = min(max(i, 0), self._n_seg - 1)
        while self._len_list[i] == 0.0 and i < self._n_seg - 1:
            i += 1
        (x0, y0), (dx, dy), length = self._pts_list[i], self._seg_list[i], self._len_list[i]
        if length <= 0.0:
            return x0, y0, 0.0, 0.0
        frac = (s - self._cum_list[i]) / length
        k = self.speed_m_s / length
        return x0 + frac * dx, y0 + frac * dy, dx * k, dy * k
