"""Supercover lines and line of sight on a grid.

The supercover line between two cell centres is every cell whose closed square
meets the segment; where the segment passes exactly through a cell corner both
side cells are included (Dedu's variant of Bresenham: E. Dedu, "Bresenham-based
supercover line algorithm"). A supercover line free of blocked cells is a
4-connected chain of free cells, so a robot following the segment never cuts an
obstacle corner -- the same rule as the 8-connected, no-corner-cutting moves of
the planners. Cost O(|dx| + |dy|) per line.
"""

from __future__ import annotations

import numpy as np

try:
    from apfnav.nav import _native
except ImportError:  # pragma: no cover
    _native = None


def supercover(p: tuple[int, int], q: tuple[int, int]) -> np.ndarray:
    """Cells (col, row) of the supercover line from ``p`` to ``q``, in order.

    Returns
    -------
    (M, 2) int64 array, first row ``p``, last row ``q``.
    """
    x, y = int(p[0]), int(p[1])
    dx, dy = int(q[0]) - x, int(q[1]) - y
    xs, ys = (1 if dx >= 0 else -1), (1 if dy >= 0 else -1)
    dx, dy = abs(dx), abs(dy)
    ddx, ddy = 2 * dx, 2 * dy
    out = [(x, y)]
    if ddx >= ddy:
        err = errprev = dx
        for _ in range(dx):
            x += xs
            err += ddy
            if err > ddx:
                y += ys
                err -= ddx
                if err + errprev < ddx:
                    out.append((x, y - ys))
                elif err + errprev > ddx:
                    out.append((x - xs, y))
                else:
                    out.append((x, y - ys))
                    out.append((x - xs, y))
            out.append((x, y))
            errprev = err
    else:
        err = errprev = dy
        for _ in range(dy):
            y += ys
            err += ddx
            if err > ddy:
                x += xs
                err -= ddy
                if err + errprev < ddy:
                    out.append((x - xs, y))
                elif err + errprev > ddy:
                    out.append((x, y - ys))
                else:
                    out.append((x - xs, y))
                    out.append((x, y - ys))
            out.append((x, y))
            errprev = err
    return np.asarray(out, dtype=np.int64)


def _blocked_u8(blocked: np.ndarray) -> np.ndarray:
    if blocked.dtype == np.uint8 and blocked.flags.c_contiguous:
        return blocked
    return np.ascontiguousarray(blocked, dtype=np.uint8)


def line_min(blocked: np.ndarray, p: tuple[int, int], q: tuple[int, int],
             values: np.ndarray | None = None, *, use_native: bool | None = None) -> float:
    """Walk the supercover line from ``p`` to ``q``.

    Parameters
    ----------
    blocked : (rows, cols) bool/uint8, nonzero = blocked. Cells outside count as blocked.
    values : optional (rows, cols) float32 field (e.g. obstacle distance).

    Returns
    -------
    -1.0 if the line meets a blocked cell; otherwise the minimum of ``values`` over
    the line's cells (0.0 when ``values`` is None).
    """
    native = _native is not None if use_native is None else use_native
    rows, cols = blocked.shape
    if native:
        v = None if values is None else np.ascontiguousarray(values, dtype=np.float32)
        return _native.line_min(_blocked_u8(blocked), v, rows, cols,
                                int(p[0]), int(p[1]), int(q[0]), int(q[1]))
    cells = supercover(p, q)
    c, r = cells[:, 0], cells[:, 1]
    if (c < 0).any() or (r < 0).any() or (c >= cols).any() or (r >= rows).any():
        return -1.0
    if np.asarray(blocked)[r, c].any():
        return -1.0
    return 0.0 if values is None else float(np.min(values[r, c]))


def line_free(blocked: np.ndarray, p: tuple[int, int], q: tuple[int, int]) -> bool:
    """True when the supercover line from ``p`` to ``q`` has no blocked cell."""
    return line_min(blocked, p, q) >= 0.0
