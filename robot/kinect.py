"""Kinect v1 depth noise model (pure NumPy).

Applied to an ideal metric depth image (depth along the optical axis, m):

1. lateral noise: every pixel takes its value from a neighbour displaced by a
   random whole-pixel offset in u and v, drawn from a discrete Gaussian of
   standard deviation ``lateral_px`` (0.8 px, the constant term of Nguyen et al.;
   the angle-dependent term needs surface normals and is left out). On flat
   surfaces this changes nothing; at depth edges it frays the boundary, as on the
   real sensor;
2. axial noise: ``z + N(0, sigma_z(z)^2)`` with
   ``sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2`` m -- C. V. Nguyen, S. Izadi and
   D. Lovell, "Modeling Kinect Sensor Noise for Improved 3D Reconstruction and
   Tracking", 3DIMPVT 2012, eq. (9) (surface angle below 60 degrees);
3. disparity quantisation: the Kinect measures 11-bit disparity ``d ~ 1/z``, so
   depth comes in steps ``dz ~ q z^2`` with ``q = 0.00307`` m^-1 (about 1.2 cm at
   2 m); modelled as rounding the inverse depth to multiples of ``q``;
4. range: readings outside ``[range_min_m, range_max_m]`` (and pixels with no
   surface) read 0, as the Kinect SDK reports them.

Cost on 640x480: one 32-bit random draw per pixel (16 bits index a table of
normal quantiles, 16 bits a table of (du, dv) offset pairs), a gather and a
few element-wise float32 passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def sigma_z(z_m: np.ndarray | float) -> np.ndarray | float:
    """Axial noise standard deviation (m) at depth ``z_m`` (m): 0.0012 + 0.0019 (z - 0.4)^2."""
    return 0.0012 + 0.0019 * (np.asarray(z_m) - 0.4) ** 2 if isinstance(z_m, np.ndarray) \
        else 0.0012 + 0.0019 * (float(z_m) - 0.4) ** 2


@dataclass(frozen=True)
class KinectParams:
    """Frame size, rate and field of view of a Kinect v1 (px, Hz, degrees): the
    defaults of :class:`apfnav.robot.sim_kinect.SimKinect` and of the config's
    ``robot.kinect`` section (Kinect v1: 640x480 @ 30 Hz, 57 x 43 deg)."""

    width: int = 640
    height: int = 480
    rate_hz: float = 30.0
    hfov_deg: float = 57.0
    vfov_deg: float = 43.0


class KinectModel:
    """Noise and range model of a Kinect v1 depth image.

    Parameters
    ----------
    range_min_m, range_max_m: valid depth range (m); outside reads 0.
    lateral_px: standard deviation of the lateral pixel displacement (px); 0 disables.
    axial_noise: add the axial noise ``sigma_z(z)``.
    noise: False turns both random parts off (no lateral displacement, no axial
        noise; quantisation and range stay): the config's ``robot.kinect.noise``.
    disparity_step_inv_m: inverse-depth quantum ``q`` (1/m) so that ``dz = q z^2``;
        0 disables quantisation.
    """

    def __init__(self, range_min_m: float = 0.8, range_max_m: float = 4.0,
                 lateral_px: float = 0.8, axial_noise: bool = True,
                 disparity_step_inv_m: float = 0.00307, noise: bool = True) -> None:
        for name, value in (("range_min_m", range_min_m), ("range_max_m", range_max_m)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")
        if range_min_m >= range_max_m:
            raise ValueError(f"range_min_m={range_min_m!r} must be < range_max_m={range_max_m!r}")
        if not (math.isfinite(lateral_px) and lateral_px >= 0):
            raise ValueError(f"lateral_px must be >= 0, got {lateral_px!r}")
        if not (math.isfinite(disparity_step_inv_m) and disparity_step_inv_m >= 0):
            raise ValueError(f"disparity_step_inv_m must be >= 0, got {disparity_step_inv_m!r}")
        self.range_min_m = float(range_min_m)
        self.range_max_m = float(range_max_m)
        self.lateral_px = float(lateral_px)
        self.axial_noise = bool(axial_noise)
        self.disparity_step_inv_m = float(disparity_step_inv_m)
        self.noise = bool(noise)
        self._offset_lut = _discrete_gaussian_lut(self.lateral_px if self.noise else 0.0)
        self._kmax = 0 if self._offset_lut is None else int(np.abs(self._offset_lut).max())
        self._flat_cache: dict[tuple[int, int], np.ndarray] = {}
        self._pad_cache: dict[tuple[int, int], np.ndarray] = {}
        self._pair_cache: dict[int, np.ndarray] = {}

    def sigma_z(self, z_m: np.ndarray | float) -> np.ndarray | float:
        """Axial noise standard deviation (m); see :func:`sigma_z`."""
        return sigma_z(z_m)

    def apply(self, depth_true_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy Kinect reading of an ideal depth image.

        Parameters
        ----------
        depth_true_m: (H, W) ideal depth along the optical axis (m); 0, inf or NaN = no surface.
        rng: the random generator (the only source of randomness).

        Returns
        -------
        (H, W) float32 depth (m), 0 where there is no valid reading.
        """
        depth = np.asarray(depth_true_m, dtype=np.float32)
        if depth.ndim != 2:
            raise ValueError(f"depth_true_m must be 2-D (H, W), got shape {depth.shape}")
        return self.apply_codes(depth, self.draw(depth.shape, rng))

    def draw(self, shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
        """The random codes of one frame: (H * W,) uint32, one 32-bit draw per pixel.

        Each draw is read as two 16-bit halves (little-endian order does not
        matter: both are uniform): one picks the axial normal deviate, the other
        the (du, dv) lateral offset pair. :meth:`apply` is ``apply_codes(depth,
        draw(depth.shape, rng))``; drawing first and applying later (or to part of
        the image, :meth:`apply_codes_block`) consumes the generator identically.
        """
        h, w = shape
        n = h * w
        bg = rng.bit_generator
        if type(bg) is np.random.PCG64 and n % 2 == 0 and not bg.state["has_uint32"]:
            # the same numbers, about twice as fast: PCG64 serves full-range uint32 draws
            # as the low then the high half of each 64-bit output (no half left over
            # here: nothing buffered before, an even count), and little-endian order
            # matches that
            return bg.random_raw(n // 2).view("<u4")
        return rng.integers(0, 1 << 32, size=n, dtype=np.uint32)

    def apply_codes(self, depth_true_m: np.ndarray, codes: np.ndarray) -> np.ndarray:
        """:meth:`apply` with the frame's random codes from :meth:`draw` given.

        ``depth_true_m`` is (H, W) float32; returns (H, W) float32 (m), 0 = no reading.
        """
        depth = depth_true_m
        h, w = depth.shape
        bits = codes.view(np.uint16)
        normal_codes, offset_codes = bits[0::2], bits[1::2]
        if self._offset_lut is not None:
            # gather from an edge-replicated copy padded by the largest offset k, so
            # offsets never leave the image (border pixels repeat, as a clamp would)
            k = self._kmax
            pad = self._padded(h, w)
            pad[k:k + h, k:k + w] = depth
            pad[:k, k:k + w] = depth[:1]
            pad[k + h:, k:k + w] = depth[-1:]
            pad[:, :k] = pad[:, k:k + 1]
            pad[:, k + w:] = pad[:, k + w - 1:k + w]
            idx = self._pair_lut(w).take(offset_codes)
            idx += self._flat_index(h, w)
            z = pad.ravel().take(idx)
        else:
            z = depth.ravel().copy()
        return self.axial_range(z, normal_codes).reshape(h, w)

    def block_sources(self, shape: tuple[int, int], codes: np.ndarray, rows: slice,
                      cols: slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where the pixels of the block ``[rows, cols]`` take their true depth from.

        Returns ``(v, u, normal_codes)``: (h', w') int source rows and columns (the
        lateral offsets of :meth:`apply_codes`, clamped to the image, which is what
        its edge-replicated pad amounts to) and the block's (h' * w',) uint16 codes
        of the axial deviates, so that
        ``axial_range(depth[v, u].ravel(), normal_codes).reshape(v.shape)`` is
        ``apply_codes(depth, codes)[rows, cols]`` bit for bit.
        """
        h, w = shape
        bits = codes.view(np.uint16).reshape(h, w, 2)[rows, cols]
        normal_codes, offset_codes = bits[..., 0].ravel(), bits[..., 1]
        v = np.arange(h)[rows][:, None]
        u = np.arange(w)[cols][None, :]
        if self._offset_lut is None:
            return np.broadcast_to(v, offset_codes.shape), np.broadcast_to(u, offset_codes.shape), \
                normal_codes
        du = self._offset_lut[offset_codes & 0xFF]
        dv = self._offset_lut[offset_codes >> 8]
        return np.clip(v + dv, 0, h - 1), np.clip(u + du, 0, w - 1), normal_codes

    def apply_codes_block(self, depth_true_m: np.ndarray, codes: np.ndarray, rows: slice,
                          cols: slice) -> np.ndarray:
        """``apply_codes(depth_true_m, codes)[rows, cols]``, computing only that block
        (the same values bit for bit; see :meth:`block_sources`)."""
        v, u, normal_codes = self.block_sources(depth_true_m.shape, codes, rows, cols)
        return self.axial_range(depth_true_m[v, u].ravel(), normal_codes).reshape(v.shape)

    def axial_range(self, z: np.ndarray, normal_codes: np.ndarray) -> np.ndarray:
        """Steps 2-4 of the model (axial noise, quantisation, range) on the laterally
        displaced true depths ``z`` ((N,) float32, m; overwritten); ``normal_codes``
        (N,) uint16 index the normal table. Returns (N,) float32 (m), 0 = no reading."""
        z = np.where(z < np.inf, z, np.float32(0.0))     # inf / NaN: no surface
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.noise and self.axial_noise:
                sd = (z - np.float32(0.4)) ** 2
                sd *= np.float32(0.0019)
                sd += np.float32(0.0012)
                sd *= _NORMAL_LUT.take(normal_codes)
                z += sd
            if self.disparity_step_inv_m > 0:
                q = np.float32(self.disparity_step_inv_m)
                z = 1.0 / (np.maximum(np.rint(1.0 / (z * q)), np.float32(1.0)) * q)
        z *= (z >= self.range_min_m) & (z <= self.range_max_m)
        return z

    def _flat_index(self, h: int, w: int) -> np.ndarray:
        """Flat indices of the image pixels inside the padded buffer (int32, cached)."""
        key = (h, w)
        if key not in self._flat_cache:
            k = self._kmax
            pw = w + 2 * k
            v, u = np.mgrid[0:h, 0:w]
            self._flat_cache[key] = ((v + k) * pw + (u + k)).astype(np.int32).ravel()
        return self._flat_cache[key]

    def _pair_lut(self, w: int) -> np.ndarray:
        """65536-entry int32 table: 16-bit code -> flat offset ``du + dv (w + 2k)`` in the pad.

        Low byte -> ``du``, high byte -> ``dv``, each through the 256-entry
        discrete-Gaussian table, so ``du`` and ``dv`` are independent.
        """
        if w not in self._pair_cache:
            codes = np.arange(65536)
            du = self._offset_lut[codes & 0xFF]
            dv = self._offset_lut[codes >> 8]
            self._pair_cache[w] = (du + dv * (w + 2 * self._kmax)).astype(np.int32)
        return self._pair_cache[w]

    def _padded(self, h: int, w: int) -> np.ndarray:
        key = (h, w)
        if key not in self._pad_cache:
            k = self._kmax
            self._pad_cache[key] = np.empty((h + 2 * k, w + 2 * k), dtype=np.float32)
        return self._pad_cache[key]


def _norm_ppf(p: np.ndarray) -> np.ndarray:
    """Inverse standard-normal CDF, P. J. Acklam's rational approximation (rel. error 1.2e-9).

    Valid for 0 < p < 1; the lower and upper tails use the same expression by symmetry.
    """
    a = (-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
         1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00)
    b = (-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
         6.680131188771972e+01, -1.328068155288572e+01)
    c = (-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
         -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00)
    d = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
         3.754408661907416e+00)
    p = np.asarray(p, dtype=np.float64)
    out = np.empty_like(p)
    lo = p < 0.02425
    hi = p > 1 - 0.02425
    mid = ~(lo | hi)
    q = p[mid] - 0.5
    r = q * q
    out[mid] = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q / \
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1)
    for mask, sign, pp in ((lo, 1.0, p[lo]), (hi, -1.0, 1 - p[hi])):
        q = np.sqrt(-2 * np.log(pp))
        out[mask] = sign * (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) / \
            ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1)
    return out


def _normal_lut() -> np.ndarray:
    """65536 standard-normal quantiles at the mid-points of equal-probability bins (float32).

    Indexing it with uniform 16-bit integers draws N(0, 1) deviates (to the
    table's resolution, tails cut at about 4.3 sigma), about 4x cheaper than
    ``Generator.standard_normal`` on a 640x480 image.
    """
    p = (np.arange(65536, dtype=np.float64) + 0.5) / 65536.0
    lut = _norm_ppf(p)
    lut /= lut.std()                                  # unit variance exactly
    return lut.astype(np.float32)


_NORMAL_LUT = _normal_lut()


def _discrete_gaussian_lut(std_px: float) -> np.ndarray | None:
    """256-entry int32 table mapping a uniform byte to a pixel offset ~ discrete Gaussian.

    Offsets ``k`` in ``[-4 std, 4 std]`` with ``P(k) ~ exp(-k^2 / (2 s^2))``, where ``s``
    is chosen so the discrete distribution's standard deviation equals ``std_px``
    (to the 1/256 resolution of the table).
    """
    if std_px <= 0:
        return None
    kmax = max(1, int(math.ceil(4 * std_px)))
    k = np.arange(-kmax, kmax + 1)

    def table(s: float) -> np.ndarray:
        p = np.exp(-0.5 * (k / s) ** 2)
        counts = np.floor(p / p.sum() * 256).astype(int)
        counts[kmax] += 256 - counts.sum()          # rest to offset 0
        return np.repeat(k, counts)

    lo, hi = 0.05, 4.0 * std_px + 1.0               # bisect the shape parameter
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if table(mid).std() < std_px:
            lo = mid
        else:
            hi = mid
    return table(0.5 * (lo + hi)).astype(np.int32)
