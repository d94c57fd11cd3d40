"""The likelihood-field measurement model, precomputed from the map's distance transform.

Thrun, Burgard and Fox, *Probabilistic Robotics* (2005), sec. 6.4, table 6.3, in the
form AMCL uses (``nav2_amcl/src/sensors/laser/likelihood_field_model.cpp``): for
each beam with a return, its end point ``z`` in the map, ``d`` the distance from
``z`` to the nearest occupied cell (capped at ``laser_likelihood_max_dist``; off the
map ``d`` is the cap) and::

    pz = z_hit exp(-d^2 / (2 sigma_hit^2)) + z_rand / range_max

and the particle's weight is multiplied by ``p = 1 + sum_beams pz^3`` (AMCL's
ad-hoc combination: the cube sharpens, the sum keeps one bad beam from zeroing a
good particle). Since ``pz`` depends only on the cell, ``pz^3`` is stored per
cell (:attr:`LikelihoodField.pz3`) and one update is one gather.

``d`` is the distance to the obstacles' boundary from either side:
``scipy.ndimage.distance_transform_edt`` of the free cells (to the nearest occupied
cell centre) minus half a cell in free space, of the occupied cells (to the nearest
free cell centre) minus half a cell inside obstacles. A beam that ends inside a
solid obstacle scores by its depth in it (as on a SLAM map, whose obstacle
interiors are unknown), and the peak sits on the boundary where real beams end,
not half a cell inside the wall.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

try:
    from apfnav.localization import _native
except ImportError:     # no C compiler at install time: the NumPy twin runs
    _native = None

_CHUNK_ELEMENTS = 16384
"""Beam ends per chunk in :meth:`LikelihoodField._weights_numpy`."""


class LikelihoodField:
    """``pz^3`` per map cell, and the batched beam likelihood of many poses.

    Parameters
    ----------
    occupied : (rows, cols) bool occupancy (True = obstacle), row 0 at the top
        (the :class:`apfnav.nav.grid.GridMap` convention).
    resolution_m : cell size (m).
    origin_m : world (x, y) of the lower-left corner (m).
    z_hit, z_rand, sigma_hit, laser_likelihood_max_dist : the model (Nav2 names
        and defaults 0.5, 0.5, 0.2 m, 2.0 m).
    range_max_m : the sensor's maximum range (m), for ``z_rand / range_max``.
    """

    def __init__(self, occupied: np.ndarray, resolution_m: float,
                 origin_m: tuple[float, float] = (0.0, 0.0), *, z_hit: float = 0.5,
                 z_rand: float = 0.5, sigma_hit: float = 0.2,
                 laser_likelihood_max_dist: float = 2.0, range_max_m: float = 4.0) -> None:
        occ = np.asarray(occupied, dtype=bool)
        if occ.ndim != 2 or min(occ.shape) < 1:
            raise ValueError(f"occupied must be a non-empty 2-D array, got {occ.shape}")
        if not occ.any():
            raise ValueError("the map has no occupied cell: nothing to localize against")
        for name, v in (("resolution_m", resolution_m), ("sigma_hit", sigma_hit),
                        ("laser_likelihood_max_dist", laser_likelihood_max_dist),
                        ("range_max_m", range_max_m)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        if not (z_hit >= 0 and z_rand >= 0 and z_hit + z_rand > 0):
            raise ValueError(f"z_hit, z_rand must be >= 0 and not both 0, got {z_hit}, {z_rand}")
        self.occupied = occ
        self.resolution_m = float(resolution_m)
        self.origin_m = (float(origin_m[0]), float(origin_m[1]))
        self.rows, self.cols = occ.shape
        self.max_dist_m = float(laser_likelihood_max_dist)
        # distance to the obstacles' *boundary* (the edge between free and occupied
        # cells), from both sides: cell-centre distances minus half a cell. Measured
        # beams end on the boundary; the distance to occupied cell centres would put the
        # likelihood's peak half a cell inside the walls, and a rasterised map's solid
        # interior (a SLAM map's is unknown) would score d = 0 throughout
        half = 0.5 * self.resolution_m
        d_free = ndimage.distance_transform_edt(~occ) * self.resolution_m - half
        d_occ = ndimage.distance_transform_edt(occ) * self.resolution_m - half
        dist = np.maximum(np.where(occ, d_occ, d_free), 0.0) if (~occ).any() else d_occ * 0
        self.distance_m = np.minimum(dist, self.max_dist_m)
        """(rows, cols) distance to the nearest occupied cell, capped (m)."""
        rand = z_rand / float(range_max_m)

        def pz3(d: np.ndarray | float) -> np.ndarray:
            return (z_hit * np.exp(-np.square(d) / (2.0 * sigma_hit ** 2)) + rand) ** 3

        self.pz3 = pz3(self.distance_m).astype(np.float32)
        """(rows, cols) ``pz^3`` of a beam ending in the cell."""
        self.pz3_off_map = float(pz3(self.max_dist_m))
        # one flat table with the off-map value at the end: a gather without branches
        self._table = np.append(self.pz3.ravel(), np.float32(self.pz3_off_map))
        # bottom row first, one ring of the off-map value: index = floor(cell + 1)
        self._padded_up = np.ascontiguousarray(
            np.pad(self.pz3[::-1], 1, constant_values=np.float32(self.pz3_off_map)))
        self.free = ~occ
        """(rows, cols) cells a pose may be in (global localization samples them)."""

    def cells(self, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., 2) world (x, y) -> integer (col, row), not clipped."""
        xy = np.asarray(xy_m, dtype=float)
        col = np.floor((xy[..., 0] - self.origin_m[0]) / self.resolution_m).astype(np.int64)
        row = self.rows - 1 - np.floor((xy[..., 1] - self.origin_m[1])
                                       / self.resolution_m).astype(np.int64)
        return col, row

    def lookup_pz3(self, xy_m: np.ndarray) -> np.ndarray:
        """``pz^3`` at (..., 2) world points (off the map: the value at the cap)."""
        col, row = self.cells(xy_m)
        inside = (col >= 0) & (col < self.cols) & (row >= 0) & (row < self.rows)
        flat = np.where(inside, row * self.cols + col, self.rows * self.cols)
        return self._table[flat]

    def weights(self, poses: np.ndarray, ranges_m: np.ndarray, angles_rad: np.ndarray,
                sensor_in_base: tuple[float, float, float] = (0.0, 0.0, 0.0), *,
                use_native: bool | None = None) -> np.ndarray:
        """``p = 1 + sum_b pz^3`` for each pose (the module docstring's equation).

        The beam end of particle ``i`` is its sensor origin ``o_i`` plus the beam's end
        in the sensor frame ``e_b = r_b (cos a_b, sin a_b)`` rotated by the particle's
        heading: ``o_i + R(theta_i) e_b`` (no trigonometry per beam). Compiled in
        ``localization/_native.c`` (one pass, no (N, B) temporaries); NumPy twin
        :meth:`_weights_numpy` with the same float32 rounding.

        Parameters
        ----------
        poses : (N, 3) base poses ``(x_m, y_m, theta_rad)`` in the map frame.
        ranges_m, angles_rad : (B,) the beams to use (all with a valid return).
        sensor_in_base : the sensor's ``(x, y, yaw)`` in the base frame.
        use_native : force (True) or avoid (False) the compiled kernel; default: use
            it when built.

        Returns
        -------
        (N,) float64 likelihood factors, in ``[1, 1 + B (z_hit + z_rand/range_max)^3]``.
        """
        P = np.asarray(poses, dtype=float).reshape(-1, 3)
        r = np.asarray(ranges_m, dtype=float)
        a = np.asarray(angles_rad, dtype=float)
        if len(r) == 0 or len(P) == 0:
            return np.ones(len(P))
        ox, oy, c, s, bx, by = self._frames(P, r, a, sensor_in_base)
        native = _native is not None if use_native is None else use_native
        if native:
            if _native is None:
                raise RuntimeError("the compiled kernel apfnav.localization._native is "
                                   "not built")
            out = np.empty(len(P))
            _native.lf_weights(self._padded_up, self.rows + 2, self.cols + 2, ox, oy, c, s,
                               bx, by, out)
            return out
        return self._weights_numpy(ox, oy, c, s, bx, by)

    def _frames(self, P: np.ndarray, r: np.ndarray, a: np.ndarray,
                sensor_in_base: tuple[float, float, float]) -> tuple[np.ndarray, ...]:
        """Contiguous float32 ``(ox, oy, cos, sin)`` per particle and ``(bx, by)`` per
        beam, in cells; the origin offset by +1 into the padded table."""
        sx, sy, syaw = (float(v) for v in sensor_in_base)
        inv = 1.0 / self.resolution_m
        th = P[:, 2]
        c, s = np.cos(th), np.sin(th)
        f32 = np.float32
        ox = ((P[:, 0] + c * sx - s * sy - self.origin_m[0]) * inv + 1.0).astype(f32)
        oy = ((P[:, 1] + s * sx + c * sy - self.origin_m[1]) * inv + 1.0).astype(f32)
        bx = (r * inv * np.cos(a + syaw)).astype(f32)
        by = (r * inv * np.sin(a + syaw)).astype(f32)
        return ox, oy, c.astype(f32), s.astype(f32), bx, by

    def _weights_numpy(self, ox: np.ndarray, oy: np.ndarray, c: np.ndarray, s: np.ndarray,
                       bx: np.ndarray, by: np.ndarray) -> np.ndarray:
        """The NumPy twin of ``_native.lf_weights`` (same operations, same rounding)."""
        n, nb = len(ox), len(bx)
        out = np.empty(n)
        # chunks of particles keep the (chunk, B) temporaries in cache
        step = max(1, _CHUNK_ELEMENTS // nb)
        xmax, ymax = np.float32(self.cols + 1), np.float32(self.rows + 1)
        table = self._padded_up.ravel()
        wp = self.cols + 2
        for i in range(0, n, step):
            cc, ss = c[i:i + step, None], s[i:i + step, None]
            X = cc * bx
            X -= ss * by
            X += ox[i:i + step, None]
            Y = ss * bx
            Y += cc * by
            Y += oy[i:i + step, None]
            # fmax/fmin: a NaN reads the border, as in the C kernel
            ix = np.fmin(np.fmax(X, np.float32(0)), xmax).astype(np.intp)
            iy = np.fmin(np.fmax(Y, np.float32(0)), ymax).astype(np.intp)
            out[i:i + step] = 1.0 + table[iy * wp + ix].sum(axis=1, dtype=np.float64)
        return out

    def sample_free_poses(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) poses uniform over the free cells and uniform in heading (AMCL's
        ``uniformPoseGenerator``: a random free cell, then uniform inside it)."""
        rows, cols = np.nonzero(self.free)
        if len(rows) == 0:
            raise ValueError("the map has no free cell")
        k = rng.integers(0, len(rows), size=n)
        u = rng.random((n, 3))
        x = self.origin_m[0] + (cols[k] + u[:, 0]) * self.resolution_m
        y = self.origin_m[1] + (self.rows - 1 - rows[k] + u[:, 1]) * self.resolution_m
        th = (u[:, 2] * 2.0 - 1.0) * np.pi
        return np.column_stack([x, y, th])
