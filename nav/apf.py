"""Classic artificial potential field baseline (Khatib 1986), gradient descent.

    U(x) = 1/2 k_att |x - goal|^2 + 1/2 eta (1/D(x) - 1/D0)^2   (D(x) < D0, else 0)

with ``D`` the distance to the nearest (inflated) obstacle. The robot follows
``-grad U`` in fixed steps of ``step_cells``; the repulsive gradient comes from the
distance field (central differences, bilinear interpolation). Known failure
modes are reported, not hidden: ``found=False`` with ``reason`` "local minimum"
(gradient vanishes away from the goal), "oscillation" (no net progress over a
window of steps), "collision" (a step would enter a blocked cell) or "step limit".
"""

from __future__ import annotations

import time

import numpy as np
from apfnav.nav.grid import GridMap
from apfnav.nav.lines import line_free
from apfnav.nav.planner import PlanResult, make_result, open_query
from apfnav.nav.potential import InflatedMap


class ClassicAPFPlanner:
    """Attractive + repulsive gradient descent (name "apf").

    Parameters
    ----------
    k_att : attractive gain (1/cells^2 units of U).
    eta : repulsive gain.
    d0_cells : influence distance of obstacles (cells).
    step_cells : step length (cells).
    max_steps : step limit (default: 4 x (rows + cols)).
    window : steps over which net progress below ``2 step_cells`` is an oscillation.
    """

    name = "apf"

    def __init__(self, k_att: float = 1.0, eta: float = 2000.0, d0_cells: float = 8.0,
                 step_cells: float = 0.5, max_steps: int | None = None,
                 window: int = 40) -> None:
        for nm, v in (("k_att", k_att), ("eta", eta), ("d0_cells", d0_cells),
                      ("step_cells", step_cells)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{nm} must be > 0, got {v!r}")
        self.k_att, self.eta, self.d0 = float(k_att), float(eta), float(d0_cells)
        self.step = float(step_cells)
        self.max_steps = max_steps
        self.window = int(window)

    def plan(self, grid: GridMap, start: tuple[int, int], goal: tuple[int, int], *,
             robot_radius_cells: float = 0.0, field: InflatedMap | None = None,
             allowed: np.ndarray | None = None) -> PlanResult:
        t0, a, b, field, failed = open_query(self.name, grid, start, goal, robot_radius_cells,
                                             field, allowed)
        if failed is not None:
            return failed
        rows, cols = field.shape
        d = np.where(field.blocked, 0.0, field.clearance.astype(np.float64))
        d = np.minimum(d, 4 * self.d0)
        # repulsive potential gradient on the grid: dU/dD * grad D
        with np.errstate(divide="ignore"):
            inv = 1.0 / np.maximum(d, 0.5)
        du_dd = np.where(d < self.d0, -self.eta * (inv - 1.0 / self.d0) * inv**2, 0.0)
        gy, gx = np.gradient(d)
        rep = np.stack([du_dd * gx, du_dd * gy], axis=-1)  # (rows, cols, 2) = dU_rep/d(x, y)
        blocked = field.blocked_u8
        goal_v = np.array(b, dtype=float)
        x = np.array(a, dtype=float)
        traj = [tuple(a)]
        cells = [a]
        max_steps = self.max_steps or 4 * (rows + cols)
        reason = "step limit"
        hist: list[np.ndarray] = [x.copy()]
        for _ in range(max_steps):
            if np.hypot(*(x - goal_v)) <= 1.0:
                cur = (int(round(x[0])), int(round(x[1])))
                if cur != b and line_free(blocked, cur, b):
                    cells.append(b)
                if cells[-1] == b:
                    reason = ""
                    break
            grad = self.k_att * (x - goal_v) + _bilinear(rep, x)
            norm = float(np.hypot(*grad))
            if norm < 1e-9:
                reason = "local minimum"
                break
            x = x - self.step * grad / norm
            x[0] = min(max(x[0], 0.0), cols - 1.0)
            x[1] = min(max(x[1], 0.0), rows - 1.0)
            cell = (int(round(x[0])), int(round(x[1])))
            if cell != cells[-1]:
                if blocked[cell[1], cell[0]] or not line_free(blocked, cells[-1], cell):
                    reason = "collision"
                    break
                cells.append(cell)
            hist.append(x.copy())
            if len(hist) > self.window:
                if np.hypot(*(hist[-1] - hist[-1 - self.window])) < 2 * self.step:
                    reason = ("local minimum" if np.hypot(*(x - hist[-2])) < 1e-6
                              else "oscillation")
                    break
        del traj
        now = time.perf_counter()
        if reason:
            return make_result(grid, field, None, found=False, t0=t0, now=now,
                               planner=self.name, reason=reason)
        return make_result(grid, field, np.asarray(cells), found=True, t0=t0, now=now,
                           planner=self.name)


def _bilinear(f: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of a (rows, cols, 2) field at point (col, row)."""
    rows, cols = f.shape[:2]
    c0 = min(int(np.floor(x[0])), cols - 2) if cols > 1 else 0
    r0 = min(int(np.floor(x[1])), rows - 2) if rows > 1 else 0
    tc, tr = x[0] - c0, x[1] - r0
    c1, r1 = min(c0 + 1, cols - 1), min(r0 + 1, rows - 1)
    return ((1 - tr) * ((1 - tc) * f[r0, c0] + tc * f[r0, c1])
            + tr * ((1 - tc) * f[r1, c0] + tc * f[r1, c1]))
