"""The PyBullet GUI (``--gui``): a camera that frames the world and follows the robot,
and debug lines that draw what the robot thinks. Nothing of it runs in DIRECT mode.

Camera geometry (pure NumPy, tested without a GUI). PyBullet's debug-visualizer
camera is given as ``(distance, yaw, pitch, target)``; its viewing direction is

    f = (-sin(yaw) cos(pitch), cos(yaw) cos(pitch), sin(pitch))

and the eye sits at ``target - distance * f`` (the same as
``computeViewMatrixFromYawPitchRoll(..., upAxisIndex=2)``). Its projection has
``P[1,1] = 1`` (a 90 degree vertical field of view, measured with
``getDebugVisualizerCamera`` under a virtual display) and ``P[0,0] = 1/aspect``.
A point ``p`` has camera depth ``z = (p - target) . f + distance`` and lateral
offsets ``x = (p - target) . r``, ``y = (p - target) . u`` that do not depend on
the distance, so the smallest distance that keeps every point inside the view,
shrunk by a margin ``m``, is in closed form:

    distance = max_p max(|x| / (tan(h/2) (1 - m)), |y| / (tan(v/2) (1 - m))) - (p - target) . f

Keys in the GUI window: ``f`` toggles following the robot, ``r`` frames the world
again. The debug items (lines and texts) are drawn at a few Hz of session time and
*replaced* in place (``replaceItemUniqueId``), never added per update. What they are
(endpoints, colours, texts) is computed without PyBullet by
:func:`apfnav.robot.debug_draw.draw_items`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet as p
from apfnav.robot.debug_draw import DrawItems, draw_items

GUI_VFOV_DEG = 90.0
"""Vertical field of view of PyBullet's debug visualizer (its projection's P[1,1] = 1)."""
DEFAULT_PITCH_DEG = -60.0
DEFAULT_ASPECT = 4.0 / 3.0
"""Width / height of PyBullet's default GUI window (1024 x 768)."""
FOLLOW_DISTANCE_M = 3.0
KEY_FOLLOW = ord("f")
KEY_REFRAME = ord("r")


@dataclass(frozen=True)
class CameraPose:
    """A debug-visualizer camera: ``resetDebugVisualizerCamera``'s four arguments."""

    distance_m: float
    yaw_deg: float
    pitch_deg: float
    target_m: tuple[float, float, float]


def camera_basis(yaw_deg: float, pitch_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(forward, right, up)`` unit vectors of the camera (see the module docstring)."""
    y, q = math.radians(yaw_deg), math.radians(pitch_deg)
    f = np.array([-math.sin(y) * math.cos(q), math.cos(y) * math.cos(q), math.sin(q)])
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    return f, r, np.cross(r, f)


def camera_eye(cam: CameraPose) -> np.ndarray:
    """(3,) eye position (m): ``target - distance * forward``."""
    f, _, _ = camera_basis(cam.yaw_deg, cam.pitch_deg)
    return np.asarray(cam.target_m, dtype=float) - cam.distance_m * f


def project_ndc(points_m: np.ndarray, cam: CameraPose, *, vfov_deg: float = GUI_VFOV_DEG,
                aspect: float = DEFAULT_ASPECT) -> tuple[np.ndarray, np.ndarray]:
    """Normalised device coordinates (N, 2) (-1..1 across the view) and depths (N,) (m)
    of (N, 3) world points seen by ``cam``."""
    f, r, u = camera_basis(cam.yaw_deg, cam.pitch_deg)
    d = np.asarray(points_m, dtype=float).reshape(-1, 3) - camera_eye(cam)
    z = d @ f
    tv = math.tan(math.radians(vfov_deg) / 2)
    ndc = np.stack([(d @ r) / (z * tv * aspect), (d @ u) / (z * tv)], axis=1)
    return ndc, z


def frame_points(points_m: np.ndarray, target_m: Sequence[float], yaw_deg: float,
                 pitch_deg: float, *, vfov_deg: float = GUI_VFOV_DEG,
                 aspect: float = DEFAULT_ASPECT, margin: float = 0.05,
                 min_distance_m: float = 0.5) -> CameraPose:
    """The closest camera looking at ``target_m`` along ``(yaw, pitch)`` that keeps every
    (N, 3) point inside the view shrunk by ``margin`` (closed form, module docstring)."""
    if not 0 <= margin < 1:
        raise ValueError(f"margin must be in [0, 1), got {margin!r}")
    f, r, u = camera_basis(yaw_deg, pitch_deg)
    d = np.asarray(points_m, dtype=float).reshape(-1, 3) - np.asarray(target_m, dtype=float)
    tv = math.tan(math.radians(vfov_deg) / 2) * (1 - margin)
    th = tv * aspect
    need = np.maximum(np.abs(d @ r) / th, np.abs(d @ u) / tv) - d @ f
    dist = max(float(need.max()) if len(need) else 0.0, min_distance_m)
    return CameraPose(dist, float(yaw_deg), float(pitch_deg),
                      tuple(float(v) for v in target_m))


def frame_bounds(lo_xy: Sequence[float], hi_xy: Sequence[float], *, height_m: float = 1.0,
                 pitch_deg: float = DEFAULT_PITCH_DEG, aspect: float = DEFAULT_ASPECT,
                 vfov_deg: float = GUI_VFOV_DEG, margin: float = 0.05) -> CameraPose:
    """Frame the box ``[lo, hi] x [0, height_m]`` (m): look at its floor centre, with the
    longer side of the floor along the longer side of the window (yaw 0: looking
    along +y, the x side across the window; yaw 90: looking along -x, the y side
    across)."""
    (x0, y0), (x1, y1) = lo_xy, hi_xy
    w, h = x1 - x0, y1 - y0
    # the orientation that needs the smaller view: max(across / aspect, depth)
    yaw = 0.0 if max(w / aspect, h) <= max(h / aspect, w) else 90.0
    corners = np.array([(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (0.0, height_m)])
    return frame_points(corners, (0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0), yaw, pitch_deg,
                        vfov_deg=vfov_deg, aspect=aspect, margin=margin)


def world_bounds(boxes: np.ndarray, cylinders: np.ndarray,
                 points_xy: Sequence[Sequence[float]] = ()) -> tuple[np.ndarray, np.ndarray]:
    """Floor bounding box ``(lo (2,), hi (2,))`` (m) of :meth:`SimWorld.prisms` rows --
    boxes ``(cx, cy, half_x, half_y, yaw, h)``, cylinders ``(cx, cy, r, h)`` -- and
    extra points (the robot's start)."""
    pts = [np.asarray(points_xy, dtype=float).reshape(-1, 2)]
    b = np.asarray(boxes, dtype=float).reshape(-1, 6)
    if len(b):
        c, s = np.abs(np.cos(b[:, 4])), np.abs(np.sin(b[:, 4]))
        ex = c * b[:, 2] + s * b[:, 3]      # half extents of the rotated box
        ey = s * b[:, 2] + c * b[:, 3]
        pts += [np.stack([b[:, 0] - ex, b[:, 1] - ey], 1),
                np.stack([b[:, 0] + ex, b[:, 1] + ey], 1)]
    cy = np.asarray(cylinders, dtype=float).reshape(-1, 4)
    if len(cy):
        pts += [cy[:, :2] - cy[:, 2:3], cy[:, :2] + cy[:, 2:3]]
    allp = np.vstack(pts)
    if len(allp) == 0:
        return np.zeros(2), np.ones(2)
    return allp.min(axis=0), allp.max(axis=0)


# ----------------------------------------------------------------- the live window

def is_gui(client: int) -> bool:
    """Whether a PyBullet client has the GUI (``False`` for DIRECT, or disconnected)."""
    try:
        info = p.getConnectionInfo(physicsClientId=client)
    except p.error:
        return False
    return bool(info.get("isConnected")) and info.get("connectionMethod") == p.GUI


def window_aspect(client: int) -> float:
    """Width / height of the GUI window (the default when it is not known yet)."""
    w, h = p.getDebugVisualizerCamera(physicsClientId=client)[:2]
    return w / h if w > 0 and h > 0 else DEFAULT_ASPECT


def key_actions(events: dict[int, int], follow: bool) -> tuple[bool, bool]:
    """``(follow, reframe)`` after one :func:`pybullet.getKeyboardEvents` reading. A key
    acts when it is let go (``KEY_WAS_RELEASED``), once per press: ``f`` toggles follow,
    ``r`` stops following and asks to frame the world again. Not on
    ``KEY_WAS_TRIGGERED``: when press and release fall into one GUI frame (a quick tap
    on a slow software renderer, seen under Xvfb + llvmpipe) PyBullet reports the
    release alone, and the press would be lost. A key held down does nothing yet."""
    reframe = bool(events.get(KEY_REFRAME, 0) & p.KEY_WAS_RELEASED)
    if events.get(KEY_FOLLOW, 0) & p.KEY_WAS_RELEASED:
        follow = not follow
    return (False if reframe else follow), reframe


def follow_camera(current: CameraPose, robot_xy: Sequence[float],
                  max_distance_m: float = FOLLOW_DISTANCE_M) -> CameraPose:
    """The camera that follows the robot: the user's yaw and pitch, looking at the robot
    on the floor from at most ``max_distance_m`` (closer if the user zoomed in)."""
    return CameraPose(min(current.distance_m, max_distance_m), current.yaw_deg,
                      current.pitch_deg, (float(robot_xy[0]), float(robot_xy[1]), 0.0))


def pool_slots(wanted: int, pooled: int) -> list[tuple[int, bool, bool]]:
    """The replace-in-place policy of :class:`DebugItems`: for each slot ``i``,
    ``(i, replace, hide)``: slots already in the pool are replaced (never removed and
    added again), new ones are added only when ``wanted`` exceeds the pool, and the
    pool's slots beyond ``wanted`` are hidden (kept for the next update). The pool never
    shrinks, so its size is the largest ``wanted`` so far."""
    return [(i, i < pooled, i >= wanted) for i in range(max(wanted, pooled))]


def current_camera(client: int) -> CameraPose:
    """The GUI's camera now (``getDebugVisualizerCamera``: yaw, pitch, distance, target)."""
    cam = p.getDebugVisualizerCamera(physicsClientId=client)
    return CameraPose(float(cam[10]), float(cam[8]), float(cam[9]),
                      tuple(float(v) for v in cam[11]))


def reset_camera(client: int, cam: CameraPose) -> None:
    p.resetDebugVisualizerCamera(cam.distance_m, cam.yaw_deg, cam.pitch_deg,
                                 list(cam.target_m), physicsClientId=client)


def redraw_due(t_s: float, last_t_s: float, period_s: float) -> bool:
    """Whether the debug items are due again: ``period_s`` of session time since the
    last redraw (at ``last_t_s``; ``-inf`` before the first), to 1 ns."""
    return t_s - last_t_s >= period_s - 1e-9


class DebugItems:
    """A pool of debug lines and texts, and one item of points, redrawn in place with
    ``replaceItemUniqueId``.

    :meth:`lines` draws ``n`` segments: the first ``n`` pooled items are replaced, new
    ones are added only when the pool is short, and the unused rest collapse to a point
    under the floor (kept for the next update, not removed and re-added). :meth:`show`
    hands one :class:`~apfnav.robot.debug_draw.DrawItems` over.

    Parameters
    ----------
    client : PyBullet client id. In DIRECT mode PyBullet accepts every call but keeps
        nothing and returns -1 for each item (tested); the pool then holds -1s, and a
        replace of -1 is an add, which DIRECT ignores too.
    api : the module whose ``addUserDebugLine`` / ``addUserDebugText`` /
        ``addUserDebugPoints`` are called: :mod:`pybullet`, or a wrapper that records
        the calls before passing them on (the tests).
    """

    HIDDEN = ([0.0, 0.0, -10.0], [0.0, 0.0, -10.0])

    def __init__(self, client: int, *, api: Any = p) -> None:
        self.client = client
        self.api = api
        self._lines: list[int] = []
        self._texts: list[int] = []
        self._points: int | None = None

    def lines(self, segments: Sequence[tuple[Sequence[float], Sequence[float]]],
              colors: Sequence[Sequence[float]], width: float = 3.0) -> None:
        for i, replace, hide in pool_slots(len(segments), len(self._lines)):
            a, b = self.HIDDEN if hide else segments[i]
            kw = {"replaceItemUniqueId": self._lines[i]} if replace else {}
            uid = self.api.addUserDebugLine(list(a), list(b),
                                     lineColorRGB=list((0, 0, 0) if hide else colors[i]),
                                     lineWidth=width, lifeTime=0, physicsClientId=self.client,
                                     **kw)
            if not replace:
                self._lines.append(uid)

    def texts(self, labels: Sequence[tuple[str, Sequence[float], Sequence[float]]]) -> None:
        for i, replace, hide in pool_slots(len(labels), len(self._texts)):
            text, at, rgb = ("", self.HIDDEN[0], (0, 0, 0)) if hide else labels[i]
            kw = {"replaceItemUniqueId": self._texts[i]} if replace else {}
            uid = self.api.addUserDebugText(text, list(at), textColorRGB=list(rgb), textSize=1.2,
                                     lifeTime=0, physicsClientId=self.client, **kw)
            if not replace:
                self._texts.append(uid)

    def points(self, xyz: np.ndarray, colors: np.ndarray, size: float = 6.0) -> None:
        """All ``(N, 3)`` points in one debug item (one call, replaced in place)."""
        pts = np.asarray(xyz, dtype=float).reshape(-1, 3)
        rgb = np.asarray(colors, dtype=float).reshape(-1, 3)
        if len(pts) == 0:
            pts, rgb = np.array([self.HIDDEN[0]]), np.zeros((1, 3))
        kw = {"replaceItemUniqueId": self._points} if self._points is not None else {}
        uid = self.api.addUserDebugPoints(pts.tolist(), rgb.tolist(), pointSize=size, lifeTime=0,
                                   physicsClientId=self.client, **kw)
        if self._points is None:
            self._points = uid

    def show(self, items: DrawItems, width: float = 3.0, point_size: float = 6.0) -> None:
        """Hand every item of ``items`` to PyBullet: one line call per pool slot, one text
        call per pool slot, one points call."""
        self.lines([(ln.start_m, ln.end_m) for ln in items.lines],
                   [ln.rgb for ln in items.lines], width=width)
        self.texts([(t.text, t.at_m, t.rgb) for t in items.texts])
        self.points(np.array([q.at_m for q in items.points], dtype=float).reshape(-1, 3),
                    np.array([q.rgb for q in items.points], dtype=float).reshape(-1, 3),
                    size=point_size)

    @property
    def count(self) -> int:
        return len(self._lines) + len(self._texts) + (self._points is not None)


class SimGui:
    """The live view of a GUI client: world framing, follow mode, debug drawing.

    Parameters
    ----------
    client : a PyBullet client connected with ``p.GUI`` (raises ``ValueError`` otherwise).
    rate_hz : debug redraws per second of session time.
    """

    def __init__(self, client: int, *, rate_hz: float = 5.0, follow: bool = False) -> None:
        if not is_gui(client):
            raise ValueError(f"PyBullet client {client} has no GUI (DIRECT mode)")
        if rate_hz <= 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        self.client = client
        self.period_s = 1.0 / rate_hz
        self.follow = follow
        self.items = DebugItems(client)
        self.home: CameraPose | None = None
        self._last_t = -math.inf
        self.updates = 0
        self.last_items: DrawItems | None = None
        """What the latest :meth:`draw` handed to PyBullet (None before the first)."""

    def frame(self, lo_xy: Sequence[float], hi_xy: Sequence[float], height_m: float = 1.0
              ) -> CameraPose:
        """Point the camera at the whole floor ``[lo, hi]`` and remember it as home."""
        self.home = frame_bounds(lo_xy, hi_xy, height_m=height_m,
                                 aspect=window_aspect(self.client))
        reset_camera(self.client, self.home)
        return self.home

    def poll_keys(self, robot_xy: Sequence[float] | None = None) -> None:
        """``f`` toggles follow, ``r`` goes back to the framed world (:func:`key_actions`)."""
        events = p.getKeyboardEvents(physicsClientId=self.client)
        self.follow, reframe = key_actions(events, self.follow)
        if reframe and self.home is not None:
            reset_camera(self.client, self.home)

    def _follow(self, robot_xy: Sequence[float]) -> None:
        reset_camera(self.client, follow_camera(current_camera(self.client), robot_xy))

    def tick(self, t_s: float, robot_xy: Sequence[float]) -> bool:
        """Every tick: read the keys, move the camera when following; returns whether a
        redraw is due (at most every ``1 / rate_hz`` s of session time)."""
        self.poll_keys()
        if self.follow:
            self._follow(robot_xy)
        return redraw_due(t_s, self._last_t, self.period_s)

    def draw(self, t_s: float, *, plan_xy: np.ndarray | None = None,
             midpoints_xy: np.ndarray | None = None, tracks: Sequence[Sequence[float]] = (),
             futures_xy: Sequence[np.ndarray] = (), collision_xy: Sequence[float] | None = None,
             occupied_xy: np.ndarray | None = None,
             forecast_cells_xy: np.ndarray | None = None) -> None:
        """Redraw the debug items: :func:`apfnav.robot.debug_draw.draw_items` of the
        arguments (kept as :attr:`last_items`), handed over by :meth:`DebugItems.show`.

        plan_xy (K, 2), midpoints_xy (M, 2), tracks ``(id, x, y, vx, vy, radius)``,
        futures_xy: one (T, 2) predicted mean path per moving track,
        forecast_cells_xy (F, 2): the predictor's likely cells, collision_xy (2,),
        occupied_xy (N, 2): costmap cells to mark (m).
        """
        self._last_t = t_s
        self.last_items = draw_items(plan_xy=plan_xy, midpoints_xy=midpoints_xy,
                                     tracks=tracks, futures_xy=futures_xy,
                                     collision_xy=collision_xy, occupied_xy=occupied_xy,
                                     forecast_cells_xy=forecast_cells_xy)
        # without rendering while the items change: each call would wait for a frame
        p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 0, physicsClientId=self.client)
        try:
            self.items.show(self.last_items)
        finally:
            p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 1, physicsClientId=self.client)
        self.updates += 1
