"""Kinect-like depth noise and the 2-D measurement covariance of a detection.

Axial (along the ray) and lateral noise of a Kinect v1 point at depth ``z``
(Nguyen, Izadi, Lovell, "Modeling Kinect sensor noise for improved 3D
reconstruction and tracking", 3DIMPVT 2012):

    sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2          [m]
    sigma_L(z) = 0.8 px * z / fx                        [m]  (theta << 60 deg)

plus the disparity quantisation step ``0.00307 z^2`` m (uniform, variance
``step^2 / 12``). A detection is a cluster centroid, whose error is dominated
by the partial, view-dependent surface it sees, so a floor ``centroid_sigma_m``
is added in quadrature on both axes.
"""

from __future__ import annotations

import numpy as np

KINECT_FX_PX = 594.0
"""Kinect v1 focal length (px) at 640x480."""


def kinect_axial_sigma_m(z_m: np.ndarray | float) -> np.ndarray:
    """Axial (depth) noise standard deviation (m) at depth ``z_m`` (m).

    ``sigma_z = 0.0012 + 0.0019 (z - 0.4)^2`` (Nguyen et al. 2012, eq. 5),
    combined in quadrature with the disparity step ``0.00307 z^2 / sqrt(12)``.
    """
    z = np.asarray(z_m, dtype=float)
    sz = 0.0012 + 0.0019 * (z - 0.4) ** 2
    quant = 0.00307 * z**2 / np.sqrt(12.0)
    return np.sqrt(sz**2 + quant**2)


def kinect_lateral_sigma_m(z_m: np.ndarray | float, fx_px: float = KINECT_FX_PX,
                           sigma_px: float = 0.8) -> np.ndarray:
    """Lateral noise standard deviation (m) at depth ``z_m``: ``sigma_px * z / fx``."""
    if not fx_px > 0:
        raise ValueError(f"fx_px must be > 0, got {fx_px!r}")
    return sigma_px * np.asarray(z_m, dtype=float) / fx_px


def measurement_covariance(centroid_xy_m: np.ndarray, sensor_xy_m: np.ndarray,
                           centroid_sigma_m: float = 0.02,
                           fx_px: float = KINECT_FX_PX) -> np.ndarray:
    """2-D covariance (m^2) of a detection at ``centroid_xy_m`` seen from ``sensor_xy_m``.

    ``R = Rot(b) diag(s_a^2, s_l^2) Rot(b)^T`` with ``b`` the bearing from the
    sensor, ``s_a^2 = sigma_z(r)^2 + c^2``, ``s_l^2 = sigma_L(r)^2 + c^2``,
    ``r`` the planar range and ``c = centroid_sigma_m``.

    Parameters
    ----------
    centroid_xy_m: (2,) or (N, 2) world positions (m).
    sensor_xy_m: (2,) sensor position (m).

    Returns
    -------
    (2, 2) or (N, 2, 2) covariance (m^2).
    """
    c = np.asarray(centroid_xy_m, dtype=float)
    single = c.ndim == 1
    c = np.atleast_2d(c)
    d = c - np.asarray(sensor_xy_m, dtype=float).reshape(1, 2)
    r = np.hypot(d[:, 0], d[:, 1])
    b = np.arctan2(d[:, 1], d[:, 0])
    sa2 = kinect_axial_sigma_m(r) ** 2 + centroid_sigma_m**2
    sl2 = kinect_lateral_sigma_m(r, fx_px) ** 2 + centroid_sigma_m**2
    cb, sb = np.cos(b), np.sin(b)
    R = np.empty((len(c), 2, 2))
    R[:, 0, 0] = cb * cb * sa2 + sb * sb * sl2
    R[:, 1, 1] = sb * sb * sa2 + cb * cb * sl2
    R[:, 0, 1] = R[:, 1, 0] = cb * sb * (sa2 - sl2)
    return R[0] if single else R
