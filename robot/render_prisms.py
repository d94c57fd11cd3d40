"""Exact depth images of a 2.5-D world by column-wise ray casting (pure NumPy).

The simulated world is a floor (z = 0) with vertical prisms standing on it
(boxes with a yaw, upright cylinders). For a *level* pinhole camera (optical
axis horizontal) all the rays of one image column ``u`` lie in one vertical
plane, and, parametrised by their depth ``z`` along the optical axis, share
the same horizontal track::

    P_u(z) = C + z (f + a_u r),   a_u = (u - c_x) / f_x

(C camera position, f forward and r right unit vectors). The ray of pixel
``(u, v)`` is at height ``h(z) = h_c - z t_v`` with ``t_v = (v - c_y) / f_y``.
So each prism gives, per column, one interval ``[z_in, z_out]`` of its
footprint along the track (slab test for boxes, a quadratic for cylinders),
and, per pixel, the ray

* hits its side at ``z_in`` when ``0 <= h(z_in) <= height``,
* hits its top at ``z = (h_c - height) / t_v`` when it enters above the top and
  leaves below it,
* else misses it; the floor is hit at ``z = h_c / t_v`` (``t_v > 0``).

The depth is the minimum over all hits: exactly the depth a rasteriser
produces, at a cost of a few passes over the pixels each prism covers.
Prisms beyond ``far_m`` are culled (they cannot occlude anything nearer).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from apfnav.robot.camera import CameraIntrinsics


def column_intervals(cam_xy: np.ndarray, fwd: np.ndarray, right: np.ndarray, a_u: np.ndarray,
                     boxes: np.ndarray, cylinders: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Entry / exit depths of every column track through every prism footprint.

    Parameters
    ----------
    cam_xy: (2,) camera position (m). fwd, right: (2,) unit vectors.
    a_u: (W,) column slopes ``(u - c_x) / f_x``.
    boxes: (N, 6) ``(cx, cy, half_x, half_y, yaw, height)``.
    cylinders: (M, 4) ``(cx, cy, radius, height)``.

    Returns
    -------
    z_in, z_out: (N + M, W) depths along the optical axis (m); ``z_in = inf``
        where the track misses the footprint or starts inside it.
    heights: (N + M,) prism heights (m).
    """
    d = fwd[None, :] + a_u[:, None] * right[None, :]            # (W, 2)
    outs_in, outs_out, heights = [], [], []
    if len(boxes):
        cx, cy, hx, hy, yaw, hgt = boxes.T
        c, s = np.cos(yaw), np.sin(yaw)
        ox, oy = cam_xy[0] - cx, cam_xy[1] - cy
        # camera and direction in each box frame: R(-yaw) v
        lox = (c * ox + s * oy)[:, None]
        loy = (-s * ox + c * oy)[:, None]
        ldx = c[:, None] * d[None, :, 0] + s[:, None] * d[None, :, 1]
        ldy = -s[:, None] * d[None, :, 0] + c[:, None] * d[None, :, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            tx1 = (-hx[:, None] - lox) / ldx
            tx2 = (hx[:, None] - lox) / ldx
            ty1 = (-hy[:, None] - loy) / ldy
            ty2 = (hy[:, None] - loy) / ldy
        # a zero direction component: inside the slab for all z or never
        inx = np.abs(lox) <= hx[:, None]
        iny = np.abs(loy) <= hy[:, None]
        zx = ldx == 0
        zy = ldy == 0
        txmin = np.where(zx, np.where(inx, -np.inf, np.inf), np.minimum(tx1, tx2))
        txmax = np.where(zx, np.where(inx, np.inf, -np.inf), np.maximum(tx1, tx2))
        tymin = np.where(zy, np.where(iny, -np.inf, np.inf), np.minimum(ty1, ty2))
        tymax = np.where(zy, np.where(iny, np.inf, -np.inf), np.maximum(ty1, ty2))
        zin = np.maximum(txmin, tymin)
        zout = np.minimum(txmax, tymax)
        ok = (zout > zin) & (zin > 0)
        outs_in.append(np.where(ok, zin, np.inf))
        outs_out.append(np.where(ok, zout, np.inf))
        heights.append(hgt)
    if len(cylinders):
        cx, cy, r, hgt = cylinders.T
        ox = (cam_xy[0] - cx)[:, None]
        oy = (cam_xy[1] - cy)[:, None]
        a = (d[:, 0] ** 2 + d[:, 1] ** 2)[None, :]
        b = ox * d[None, :, 0] + oy * d[None, :, 1]                # half the linear term
        cc = ox ** 2 + oy ** 2 - (r ** 2)[:, None]
        disc = b * b - a * cc
        sq = np.sqrt(np.maximum(disc, 0.0))
        zin = (-b - sq) / a
        zout = (-b + sq) / a
        ok = (disc > 0) & (zin > 0)
        outs_in.append(np.where(ok, zin, np.inf))
        outs_out.append(np.where(ok, zout, np.inf))
        heights.append(hgt)
    if not outs_in:
        w = len(a_u)
        return np.empty((0, w)), np.empty((0, w)), np.empty(0)
    return np.vstack(outs_in), np.vstack(outs_out), np.concatenate(heights)


def _in_view(centers: np.ndarray, radii: np.ndarray, cam_xy: np.ndarray, fwd: np.ndarray,
             right: np.ndarray, a_max: float, far_m: float) -> np.ndarray:
    """Conservative culling of footprints (bounding circles) against the view wedge.

    Keep a prism unless its bounding circle lies wholly behind the camera,
    beyond ``far_m`` in depth, or outside the wedge ``|lateral| <= a_max * depth``.
    """
    rel = centers - cam_xy
    z = rel @ fwd
    x = rel @ right
    # distance from the centre to the wedge edge lines |x| = a_max z
    edge = (np.abs(x) - a_max * z) / math.sqrt(1.0 + a_max * a_max)
    return (z > -radii) & (z - radii < far_m) & (edge < radii)


def _view(intrinsics: CameraIntrinsics, cam_xyz: tuple[float, float, float],
          cam_yaw_rad: float, boxes: np.ndarray, cylinders: np.ndarray, far_m: float,
          floor: bool):
    """What :func:`render_depth` and :func:`render_depth_at` share: the row slopes
    ``t_v`` (H,) float32, the floor depth per row (H,) float32 (inf where none), and
    the culled prisms' column intervals and heights (:func:`column_intervals`)."""
    K = intrinsics
    h, w = K.height, K.width
    hc = float(cam_xyz[2])
    fwd = np.array([math.cos(cam_yaw_rad), math.sin(cam_yaw_rad)])
    right = np.array([fwd[1], -fwd[0]])
    a_u = (np.arange(w) - K.cx) / K.fx
    t_v = ((np.arange(h) - K.cy) / K.fy).astype(np.float32)          # (H,)
    if floor:
        with np.errstate(divide="ignore"):
            zf = np.where(t_v > 0, hc / t_v, np.inf).astype(np.float32)
        zf[zf > far_m] = np.inf
    else:
        zf = np.full(h, np.inf, dtype=np.float32)
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 6)
    cylinders = np.asarray(cylinders, dtype=float).reshape(-1, 4)
    cam_xy = np.array(cam_xyz[:2], dtype=float)
    a_max = max(abs(a_u[0]), abs(a_u[-1]))
    boxes = boxes[_in_view(boxes[:, :2], np.hypot(boxes[:, 2], boxes[:, 3]), cam_xy, fwd,
                           right, a_max, far_m)]
    cylinders = cylinders[_in_view(cylinders[:, :2], cylinders[:, 2], cam_xy, fwd, right,
                                   a_max, far_m)]
    return hc, t_v, zf, column_intervals(cam_xy, fwd, right, a_u, boxes, cylinders)


def _seen_columns(zin_all: np.ndarray, heights: np.ndarray, far_m: float
                  ) -> Iterator[tuple[int, np.ndarray, int, int, np.float32]]:
    """The prisms some column sees within ``far_m``: ``(k, zin, u0, u1, top)`` with
    ``zin = zin_all[k]`` (entry depth per column, m), ``[u0, u1)`` the columns from the
    first to the last that see it and ``top`` its height (float32, m)."""
    for k in range(len(heights)):
        zin = zin_all[k]
        cols = np.flatnonzero(zin < far_m)
        if cols.size:
            yield k, zin, int(cols[0]), int(cols[-1]) + 1, np.float32(heights[k])


def render_depth(intrinsics: CameraIntrinsics, cam_xyz: tuple[float, float, float],
                 cam_yaw_rad: float, boxes: np.ndarray, cylinders: np.ndarray,
                 far_m: float = 10.0, floor: bool = True) -> np.ndarray:
    """Ideal depth image of prisms on a floor seen by a level camera.

    Parameters
    ----------
    intrinsics: pinhole intrinsics (the optical axis is horizontal).
    cam_xyz: camera position (m), ``z`` = height above the floor.
    cam_yaw_rad: heading of the optical axis in the world.
    boxes: (N, 6) ``(cx, cy, half_x, half_y, yaw, height)`` (m, rad).
    cylinders: (M, 4) ``(cx, cy, radius, height)`` (m).
    far_m: depths beyond this are not computed (read inf).
    floor: include the floor plane z = 0.

    Returns
    -------
    (H, W) float32 depth along the optical axis (m); ``inf`` = nothing within ``far_m``.
    """
    w = intrinsics.width
    hc, t_v, zf, (zin_all, zout_all, heights) = _view(intrinsics, cam_xyz, cam_yaw_rad, boxes,
                                                      cylinders, far_m, floor)
    img = np.repeat(zf[:, None], w, axis=1)
    for k, zin, u0, u1, top in _seen_columns(zin_all, heights, far_m):
        zi = zin[u0:u1].astype(np.float32)                        # (w',) inf where missed
        zo = zout_all[k, u0:u1].astype(np.float32)
        # side: t_v in [(hc - top) / z_in, hc / z_in]  <=>  hc - top <= t z_in <= hc
        tz = t_v[:, None] * zi[None, :]                          # (H, w')
        side = (tz >= hc - top) & (tz <= hc)
        cand = np.where(side, zi[None, :], np.float32(np.inf))
        if top < hc:
            # top face: enters above the top (t z_in < hc - top), leaves at or below it
            tzo = t_v[:, None] * zo[None, :]
            topm = (tz < hc - top) & (tzo >= hc - top) & (t_v[:, None] > 0)
            with np.errstate(divide="ignore"):
                ztop = (hc - top) / t_v
            cand = np.where(topm, ztop[:, None], cand)
        np.minimum(img[:, u0:u1], cand, out=img[:, u0:u1])
    return img


def render_depth_at(intrinsics: CameraIntrinsics, cam_xyz: tuple[float, float, float],
                    cam_yaw_rad: float, boxes: np.ndarray, cylinders: np.ndarray,
                    v_px: np.ndarray, u_px: np.ndarray, far_m: float = 10.0,
                    floor: bool = True) -> np.ndarray:
    """``render_depth(...)[v_px, u_px]``, computing only those pixels.

    The same float32 operations on the same inputs as :func:`render_depth`, so
    the same values bit for bit, at a cost in proportion to the number of pixels
    (plus the per-column intervals, which are per column anyway).

    Parameters
    ----------
    v_px, u_px: integer pixel rows and columns of the same shape (any shape).
    Others: as :func:`render_depth`.

    Returns
    -------
    float32 depths (m) of the shape of ``v_px``; ``inf`` = nothing within ``far_m``.
    """
    v = np.asarray(v_px)
    u = np.asarray(u_px)
    hc, t_v, zf, (zin_all, zout_all, heights) = _view(intrinsics, cam_xyz, cam_yaw_rad, boxes,
                                                      cylinders, far_m, floor)
    out = zf[v]
    tv = t_v[v]
    with np.errstate(invalid="ignore"):
        for k, zin, u0, u1, top in _seen_columns(zin_all, heights, far_m):
            inside = (u >= u0) & (u < u1)            # render_depth touches only [u0, u1)
            zi = np.where(inside, zin.astype(np.float32)[u], np.float32(np.inf))
            tz = tv * zi
            side = (tz >= hc - top) & (tz <= hc)
            cand = np.where(side, zi, np.float32(np.inf))
            if top < hc:
                zo = zout_all[k].astype(np.float32)[u]
                tzo = tv * zo
                topm = (tz < hc - top) & (tzo >= hc - top) & (tv > 0) & inside
                with np.errstate(divide="ignore"):
                    ztop = (hc - top) / t_v
                cand = np.where(topm, ztop[v], cand)
            np.minimum(out, cand, out=out)
    return out
