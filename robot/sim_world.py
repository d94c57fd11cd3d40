"""The PyBullet world: floor, walls, boxes, cylinders, grid walls, movers and the robot.

One PyBullet client per world (``physicsClientId=`` on every call), DIRECT by
default, fixed 240 Hz physics stepped in lockstep: simulated time advances only
in :meth:`SimWorld.step`.

Every obstacle is a vertical prism standing on the floor (box with a yaw, or
cylinder). The world keeps their exact geometry (:meth:`SimWorld.prisms`), which
the fast depth renderer (:mod:`apfnav.robot.render_prisms`) uses instead of
rasterising.

Spec (plain mapping, all keys optional; metres, radians)::

    walls:     [{start_m: [x0, y0], end_m: [x1, y1], thickness_m: 0.1, height_m: 1.0}]
    boxes:     [{center_m: [x, y], size_m: [sx, sy, sz], yaw_rad: 0.0}]
    cylinders: [{center_m: [x, y], radius_m: r, height_m: h}]
    occupancy: {cells: (rows, cols) bool, resolution_m: r, origin_m: [x, y], height_m: 1.0}
    movers:    [{radius_m: 0.25, height_m: 1.7, waypoints_m: [[x, y], ...],
                 speed_m_s: 0.8, mode: loop|pingpong|once, start_time_s: 0.0,
                 name: None, behaviour: scripted|dwell|reactive,
                 dwell: {at: [i, ...], duration_s: s}, speed_band_m_s: [lo, hi],
                 start_time_jitter_s: 0.0, offset_jitter_m: [jx, jy]}]
    robot_start: {xy_m: [x, y], yaw_rad: 0.0}

Walls are boxes from ``start_m`` to ``end_m`` extended by half their thickness
at both ends, so walls meeting at a corner close it. Grid walls follow the
``nav.grid`` convention (row 0 at the top, ``origin_m`` = lower-left corner);
runs of occupied cells are merged into few boxes (:mod:`apfnav.robot.sim_occupancy`).

Movers are kinematic bodies placed every physics step where their behaviour
(:mod:`apfnav.robot.movers`) puts them; the behaviours see the robot's true
position and velocity, and a walker the robot touches steps back. Their
per-seed draws (speed band, start-time and route jitter) come from one child
generator of the world's, spawned only when some mover varies, so worlds
without variation keep their random streams; :meth:`SimWorld.mover_params`
gives the realised values.

Ground truth (robot pose and velocity, mover states, collisions) is read from
here; the robot itself senses only through its encoders and its camera.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pybullet as p
from apfnav.robot.drive import PHYSICS_RATE_HZ
from apfnav.robot.movers import (
    Agent,
    Crowd,
    Dwell,
    MoverParams,
    MoverState,
    make_walker,
    realise,
)
from apfnav.robot.sim_occupancy import grid_rectangles, rectangles_to_boxes

MOVER_KEYS = ("radius_m", "height_m", "waypoints_m", "speed_m_s", "mode", "start_time_s",
              "name", "behaviour", "dwell", "speed_band_m_s", "start_time_jitter_s",
              "offset_jitter_m")
SPEC_KEYS = ("walls", "boxes", "cylinders", "occupancy", "movers", "robot_start")
CAMERA_LINK = "camera_link"
WHEEL_JOINTS = ("wheel_left_joint", "wheel_right_joint")
CASTER_LINKS = ("caster_front_link", "caster_back_link")
_FLOOR_TILE_HALF_M = 10.0
_GRID_TILE_CELLS = 32
SOLVER_ITERATIONS = 20
"""Constraint-solver iterations per physics step (PyBullet's default is 50). 20
keeps the contact and motor results within the tests' tolerances (odometry
against ground truth, collisions) at 70 % of the step cost."""


def _load_egl_plugin(client: int) -> bool:
    """Load the EGL renderer plugin (the ``eglRenderer`` module shipped with pybullet).

    ``importlib.util.find_spec`` is the non-deprecated form of
    ``pkgutil.get_loader('eglRenderer').get_filename()``. True if it loaded.
    """
    spec = importlib.util.find_spec("eglRenderer")
    if spec is None or not spec.origin:
        return False
    try:
        plugin_id = p.loadPlugin(spec.origin, "_eglRendererPlugin", physicsClientId=client)
    except p.error:
        return False
    return plugin_id >= 0


def default_urdf_path() -> Path:
    """Path of the bundled Kobuki URDF (package data ``robot/urdf/kobuki.urdf``)."""
    return Path(str(resources.files("apfnav.robot").joinpath("urdf", "kobuki.urdf")))


@dataclass
class _Prism:
    """Exact geometry of one obstacle body (a vertical prism on the floor)."""

    kind: str                 # "box" or "cylinder"
    x_m: float
    y_m: float
    half_x_m: float           # box half size x, or cylinder radius
    half_y_m: float           # box half size y, or cylinder radius
    yaw_rad: float
    height_m: float


def _num(value: Any, name: str, *, positive: bool = False, nonneg: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and v <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonneg and v < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


def _vec(value: Any, n: int, name: str, *, positive: bool = False) -> list[float]:
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)) \
            or len(value) != n:
        raise ValueError(f"{name} must be a list of {n} numbers, got {value!r}")
    return [_num(v, f"{name}[{i}]", positive=positive) for i, v in enumerate(value)]


def _items(spec: Mapping, key: str) -> list[Mapping]:
    items = spec.get(key) or []
    if not isinstance(items, Sequence) or isinstance(items, (str, bytes)):
        raise ValueError(f"{key} must be a list, got {items!r}")
    for i, item in enumerate(items):
        if not isinstance(item, Mapping):
            raise ValueError(f"{key}[{i}] must be a mapping, got {item!r}")
    return list(items)


def _check_keys(item: Mapping, allowed: Sequence[str], where: str) -> None:
    for k in item:
        if k not in allowed:
            raise ValueError(f"{where}: unknown key {k!r} (allowed: {', '.join(allowed)})")


class SimWorld:
    """A PyBullet world with the Kobuki-class robot and its obstacles.

    Parameters
    ----------
    spec: world description (see the module docstring).
    rng: the random generator; components attached to the world draw
        independent child generators from it (:meth:`spawn_rng`).
    gui: open the PyBullet GUI instead of DIRECT.
    urdf_path: robot URDF (default: the bundled Kobuki).
    egl: load PyBullet's EGL renderer plugin into the client *before* any body is
        created (the plugin only sees bodies created after it loads); needed for
        ``SimKinect(renderer="egl")``. :attr:`egl_loaded` tells whether it loaded.
    """

    def __init__(self, spec: Mapping | None = None, *, rng: np.random.Generator,
                 gui: bool = False, urdf_path: str | Path | None = None,
                 egl: bool = False) -> None:
        spec = dict(spec or {})
        _check_keys(spec, SPEC_KEYS, "world spec")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {rng!r}")
        path = Path(urdf_path) if urdf_path is not None else default_urdf_path()
        if not path.is_file():
            raise ValueError(f"urdf_path: no such file {str(path)!r}")
        self.rng = rng
        self.dt_s = 1.0 / PHYSICS_RATE_HZ
        self._steps = 0
        self._prisms: dict[int, _Prism] = {}
        self._compounds: dict[int, list[_Prism]] = {}   # grid-wall bodies: many boxes each
        self._static_cache: tuple[np.ndarray, np.ndarray] | None = None
        self._movers: list[tuple[int, float]] = []  # (body, radius), in crowd order
        self._crowd = Crowd([])
        self._mover_params: list[MoverParams] = []
        self._robot_radius_m = 0.0
        self._callbacks: list[Callable[[], None]] = []
        self._pre_callbacks: list[Callable[[], None]] = []
        self._contacts: set[int] = set()
        self.collisions = 0
        """Number of contact events: a new contact between the robot and a non-floor body."""
        self._shape_cache: dict[tuple, tuple[int, int]] = {}
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if self.client < 0:
            raise OSError("could not connect to the PyBullet physics server")
        self.gui = gui
        self.egl_loaded = False
        try:
            if egl and not gui:
                self.egl_loaded = _load_egl_plugin(self.client)
            self._build(spec, path)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ build
    def _build(self, spec: Mapping, urdf_path: Path) -> None:
        c = self.client
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(self.dt_s, physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt_s, numSubSteps=0,
                                    numSolverIterations=SOLVER_ITERATIONS,
                                    deterministicOverlappingPairs=1, physicsClientId=c)
        if self.gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=c)
            # no redraw per created body (minutes on a software renderer); on below
            p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 0, physicsClientId=c)
        # Floor: an infinite collision plane (cheaper contacts than a box); its visual
        # is added after the obstacles as tiles of at most 20 m (rasterisers lose
        # depth precision on huge triangles).
        col = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        # (a tiny visual deep below: without one the EGL plugin draws the collision
        # shape, and with a plane and no visual it crashed)
        hidden = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.01] * 3,
                                     visualFramePosition=[0, 0, -5.0], physicsClientId=c)
        self.floor_id = p.createMultiBody(0, col, hidden, [0, 0, 0], physicsClientId=c)
        p.changeDynamics(self.floor_id, -1, lateralFriction=1.0, physicsClientId=c)

        for i, w in enumerate(_items(spec, "walls")):
            where = f"walls[{i}]"
            _check_keys(w, ("start_m", "end_m", "thickness_m", "height_m"), where)
            a = np.array(_vec(w.get("start_m"), 2, f"{where}.start_m"))
            b = np.array(_vec(w.get("end_m"), 2, f"{where}.end_m"))
            t = _num(w.get("thickness_m", 0.1), f"{where}.thickness_m", positive=True)
            h = _num(w.get("height_m", 1.0), f"{where}.height_m", positive=True)
            length = float(np.hypot(*(b - a)))
            if length <= 0:
                raise ValueError(f"{where}: start_m and end_m coincide ({a.tolist()})")
            mid = 0.5 * (a + b)
            yaw = math.atan2(b[1] - a[1], b[0] - a[0])
            self.add_box(mid, (length + t, t, h), yaw, _where=where)

        for i, bx in enumerate(_items(spec, "boxes")):
            where = f"boxes[{i}]"
            _check_keys(bx, ("center_m", "size_m", "yaw_rad"), where)
            center = _vec(bx.get("center_m"), 2, f"{where}.center_m")
            size = _vec(bx.get("size_m"), 3, f"{where}.size_m", positive=True)
            yaw = _num(bx.get("yaw_rad", 0.0), f"{where}.yaw_rad")
            self.add_box(center, size, yaw, _where=where)

        for i, cy in enumerate(_items(spec, "cylinders")):
            where = f"cylinders[{i}]"
            _check_keys(cy, ("center_m", "radius_m", "height_m"), where)
            center = _vec(cy.get("center_m"), 2, f"{where}.center_m")
            r = _num(cy.get("radius_m"), f"{where}.radius_m", positive=True)
            h = _num(cy.get("height_m", 1.0), f"{where}.height_m", positive=True)
            self.add_cylinder(center, r, h)

        occ = spec.get("occupancy")
        if occ is not None:
            self._build_occupancy(occ)

        self._build_movers(_items(spec, "movers"))

        self._floor_tiles(spec)

        start = spec.get("robot_start") or {}
        if not isinstance(start, Mapping):
            raise ValueError(f"robot_start must be a mapping, got {start!r}")
        _check_keys(start, ("xy_m", "yaw_rad"), "robot_start")
        xy = _vec(start.get("xy_m", [0.0, 0.0]), 2, "robot_start.xy_m")
        yaw = _num(start.get("yaw_rad", 0.0), "robot_start.yaw_rad")
        self.robot_id = p.loadURDF(
            str(urdf_path), [xy[0], xy[1], 0.0], p.getQuaternionFromEuler([0, 0, yaw]),
            flags=p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_IMPLICIT_CYLINDER, physicsClientId=c)
        self._links = {}
        self.joints = {}
        for j in range(p.getNumJoints(self.robot_id, physicsClientId=c)):
            info = p.getJointInfo(self.robot_id, j, physicsClientId=c)
            self.joints[info[1].decode()] = j
            self._links[info[12].decode()] = j
        for name in WHEEL_JOINTS:
            if name not in self.joints:
                raise ValueError(f"urdf_path: {str(urdf_path)!r} has no joint {name!r}")
        self.wheel_joints = tuple(self.joints[n] for n in WHEEL_JOINTS)
        for j in self.wheel_joints:
            p.changeDynamics(self.robot_id, j, lateralFriction=1.0, physicsClientId=c)
            # no passive motor: the drive base sets VELOCITY_CONTROL
        for name in CASTER_LINKS:
            if name in self._links:
                p.changeDynamics(self.robot_id, self._links[name], lateralFriction=0.0,
                                 rollingFriction=0.0, spinningFriction=0.0,
                                 physicsClientId=c)
        dyn = p.getDynamicsInfo(self.robot_id, -1, physicsClientId=c)
        self._inertial_inv = p.invertTransform(dyn[3], dyn[4])
        lo, hi = p.getAABB(self.robot_id, -1, physicsClientId=c)
        self._robot_radius_m = 0.5 * max(hi[0] - lo[0], hi[1] - lo[1])
        self._robot_urdf = urdf_path
        self.view = None
        """:class:`apfnav.robot.sim_gui.SimGui` with the GUI (the world framed), else ``None``."""
        if self.gui:
            from apfnav.robot.sim_gui import SimGui, world_bounds
            self.view = SimGui(c)
            self.view.frame(*world_bounds(*self.prisms(), [xy]))
            p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 1, physicsClientId=c)

    def _build_movers(self, items: list[Mapping]) -> None:
        """Realise each mover's per-seed parameters, make its walker and its body."""
        varied = any(m.get("speed_band_m_s") is not None or m.get("start_time_jitter_s")
                     or any(m.get("offset_jitter_m") or ()) for m in items)
        rng = self.spawn_rng() if varied else None
        walkers = []
        for i, m in enumerate(items):
            where = f"movers[{i}]"
            _check_keys(m, MOVER_KEYS, where)
            r = _num(m.get("radius_m", 0.25), f"{where}.radius_m", positive=True)
            h = _num(m.get("height_m", 1.7), f"{where}.height_m", positive=True)
            speed = _num(m.get("speed_m_s", 0.8), f"{where}.speed_m_s", positive=True)
            start = _num(m.get("start_time_s", 0.0), f"{where}.start_time_s", nonneg=True)
            band = m.get("speed_band_m_s")
            if band is not None:
                band = _vec(band, 2, f"{where}.speed_band_m_s", positive=True)
                if band[0] > band[1]:
                    raise ValueError(f"{where}.speed_band_m_s must be [lo, hi] with lo <= hi, "
                                     f"got {band!r}")
            jit_t = _num(m.get("start_time_jitter_s", 0.0), f"{where}.start_time_jitter_s",
                         nonneg=True)
            jit_xy = _vec(m.get("offset_jitter_m", [0.0, 0.0]), 2, f"{where}.offset_jitter_m")
            if min(jit_xy) < 0:
                raise ValueError(f"{where}.offset_jitter_m must be >= 0, got {jit_xy!r}")
            wps = m.get("waypoints_m", [])
            if not isinstance(wps, (Sequence, np.ndarray)) or len(wps) < 2:
                raise ValueError(f"{where}.waypoints_m needs at least 2 [x, y] points, got "
                                 f"{wps!r}")
            wps = [_vec(q, 2, f"{where}.waypoints_m[{j}]") for j, q in enumerate(wps)]
            behaviour = m.get("behaviour", "scripted")
            params = realise(i, waypoints_m=wps, speed_m_s=speed, start_time_s=start,
                             speed_band_m_s=band, start_time_jitter_s=jit_t,
                             offset_jitter_m=jit_xy, rng=rng, name=m.get("name"),
                             behaviour=behaviour, mode=m.get("mode", "loop"), radius_m=r)
            dwell = None
            if m.get("dwell") is not None:
                d = m["dwell"]
                if not isinstance(d, Mapping):
                    raise ValueError(f"{where}.dwell must be a mapping {{at, duration_s}}, "
                                     f"got {d!r}")
                _check_keys(d, ("at", "duration_s"), f"{where}.dwell")
                at = d.get("at", [])
                at = [at] if isinstance(at, (int, np.integer)) else list(at)
                dwell = Dwell(tuple(int(a) for a in at),
                              _num(d.get("duration_s", 0.0), f"{where}.dwell.duration_s",
                                   nonneg=True))
            walker = make_walker(behaviour, params, dwell=dwell)
            walkers.append(walker)
            body = self._create_prism_body("cylinder", (r, h), (walker.x_m, walker.y_m), 0.0,
                                           rgba=(0.8, 0.3, 0.2, 1))
            self._prisms[body] = _Prism("cylinder", walker.x_m, walker.y_m, r, r, 0.0, h)
            self._movers.append((body, r))
            self._mover_params.append(params)
        self._crowd = Crowd(walkers)

    def _floor_tiles(self, spec: Mapping) -> None:
        """Visual floor tiles (no collision) covering the obstacles and the start +- 10 m."""
        c = self.client
        xs, ys = [0.0], [0.0]
        for q in [*self._prisms.values(), *(q for g in self._compounds.values() for q in g)]:
            xs.append(q.x_m)
            ys.append(q.y_m)
        for m in _items(spec, "movers"):
            for wp in m.get("waypoints_m", []):
                xs.append(float(wp[0]))
                ys.append(float(wp[1]))
        start = spec.get("robot_start") or {}
        if isinstance(start, Mapping) and "xy_m" in start:
            xs.append(float(start["xy_m"][0]))
            ys.append(float(start["xy_m"][1]))
        half = _FLOOR_TILE_HALF_M
        x0, x1 = min(xs) - 10.0, max(xs) + 10.0
        y0, y1 = min(ys) - 10.0, max(ys) + 10.0
        nx = max(1, int(math.ceil((x1 - x0) / (2 * half))))
        ny = max(1, int(math.ceil((y1 - y0) / (2 * half))))
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[half, half, 0.05],
                                  rgbaColor=[0.85, 0.85, 0.8, 1], physicsClientId=c)
        self._floor_tile_ids = []
        for i in range(nx):
            for j in range(ny):
                pos = [x0 + (2 * i + 1) * half, y0 + (2 * j + 1) * half, -0.05]
                self._floor_tile_ids.append(
                    p.createMultiBody(0, -1, vis, pos, physicsClientId=c))

    def _build_occupancy(self, occ: Any) -> None:
        if not isinstance(occ, Mapping):
            raise ValueError(f"occupancy must be a mapping, got {occ!r}")
        _check_keys(occ, ("cells", "resolution_m", "origin_m", "height_m"), "occupancy")
        if "cells" not in occ:
            raise ValueError("occupancy.cells is required (a 2-D bool array)")
        cells = np.asarray(occ["cells"])
        if cells.ndim != 2 or min(cells.shape) < 1:
            raise ValueError(f"occupancy.cells must be a non-empty 2-D array, got shape "
                             f"{cells.shape}")
        res = _num(occ.get("resolution_m", 1.0), "occupancy.resolution_m", positive=True)
        origin = _vec(occ.get("origin_m", [0.0, 0.0]), 2, "occupancy.origin_m")
        h = _num(occ.get("height_m", 1.0), "occupancy.height_m", positive=True)
        rects = grid_rectangles(cells.astype(bool))
        boxes = rectangles_to_boxes(rects, cells.shape[0], res, (origin[0], origin[1]))
        # One compound body per tile of 32 x 32 cells: PyBullet's per-body cost
        # dominates stepping with thousands of bodies (1800 boxes: 1.4 ms per
        # step as bodies, 0.05 ms as 100 compounds).
        tiles: dict[tuple[int, int], list[tuple[float, float, float, float]]] = {}
        for (r0, c0, _, _), box in zip(rects, boxes, strict=True):
            tiles.setdefault((r0 // _GRID_TILE_CELLS, c0 // _GRID_TILE_CELLS), []).append(box)
        for tile_boxes in tiles.values():
            self._add_compound([(cx, cy, 0.5 * sx, 0.5 * sy, h) for cx, cy, sx, sy in tile_boxes])

    def _add_compound(self, boxes: list[tuple[float, float, float, float, float]]) -> int:
        """One static body made of axis-aligned boxes ``(cx, cy, half_x, half_y, height)``."""
        c = self.client
        n = len(boxes)
        half = [[hx, hy, 0.5 * h] for _, _, hx, hy, h in boxes]
        pos = [[cx, cy, 0.5 * h] for cx, cy, _, _, h in boxes]
        col = p.createCollisionShapeArray([p.GEOM_BOX] * n, halfExtents=half,
                                          collisionFramePositions=pos, physicsClientId=c)
        vis = p.createVisualShapeArray([p.GEOM_BOX] * n, halfExtents=half,
                                       visualFramePositions=pos, physicsClientId=c)
        # (no rgbaColors: it is buggy for arrays, bullet3 #4298, and crashed here)
        body = p.createMultiBody(0, col, vis, [0, 0, 0], physicsClientId=c)
        self._compounds[body] = [_Prism("box", cx, cy, hx, hy, 0.0, h)
                                 for cx, cy, hx, hy, h in boxes]
        self._static_cache = None
        return body

    def _create_prism_body(self, kind: str, dims: tuple, xy: Sequence[float], yaw: float,
                           rgba: Sequence[float] = (0.55, 0.6, 0.7, 1)) -> int:
        c = self.client
        key = (kind, *(round(d, 9) for d in dims), tuple(rgba))
        if key not in self._shape_cache:
            if kind == "box":
                half = [0.5 * d for d in dims]
                col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
                vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=list(rgba),
                                          physicsClientId=c)
            else:
                r, h = dims
                col = p.createCollisionShape(p.GEOM_CYLINDER, radius=r, height=h,
                                             physicsClientId=c)
                vis = p.createVisualShape(p.GEOM_CYLINDER, radius=r, length=h,
                                          rgbaColor=list(rgba), physicsClientId=c)
            self._shape_cache[key] = (col, vis)
        col, vis = self._shape_cache[key]
        height = dims[2] if kind == "box" else dims[1]
        return p.createMultiBody(0, col, vis, [xy[0], xy[1], 0.5 * height],
                                 p.getQuaternionFromEuler([0, 0, yaw]), physicsClientId=c)

    # ------------------------------------------------------------- obstacles
    def add_box(self, center_m: Sequence[float], size_m: Sequence[float], yaw_rad: float = 0.0,
                *, _where: str = "add_box") -> int:
        """Add a static box standing on the floor; return its body id.

        ``center_m``: (x, y) of its centre (m); ``size_m``: (sx, sy, sz) full sizes (m);
        ``yaw_rad``: rotation about z.
        """
        center = _vec(center_m, 2, f"{_where}.center_m")
        size = _vec(size_m, 3, f"{_where}.size_m", positive=True)
        yaw = _num(yaw_rad, f"{_where}.yaw_rad")
        body = self._create_prism_body("box", tuple(size), center, yaw)
        self._prisms[body] = _Prism("box", center[0], center[1], 0.5 * size[0], 0.5 * size[1],
                                    yaw, size[2])
        self._static_cache = None
        return body

    def add_cylinder(self, center_m: Sequence[float], radius_m: float, height_m: float = 1.0
                     ) -> int:
        """Add a static upright cylinder standing on the floor; return its body id."""
        center = _vec(center_m, 2, "add_cylinder.center_m")
        r = _num(radius_m, "add_cylinder.radius_m", positive=True)
        h = _num(height_m, "add_cylinder.height_m", positive=True)
        body = self._create_prism_body("cylinder", (r, h), center, 0.0)
        self._prisms[body] = _Prism("cylinder", center[0], center[1], r, r, 0.0, h)
        self._static_cache = None
        return body

    def remove_body(self, body_id: int) -> None:
        """Remove an obstacle (e.g. a door that opens); ValueError for unknown ids."""
        if body_id not in self._prisms and body_id not in self._compounds:
            raise ValueError(f"body_id {body_id!r} is not an obstacle of this world")
        p.removeBody(body_id, physicsClientId=self.client)
        self._prisms.pop(body_id, None)
        self._compounds.pop(body_id, None)
        for i in [i for i, m in enumerate(self._movers) if m[0] == body_id]:
            del self._movers[i]
            self._crowd.remove(i)
        self._static_cache = None
        self._contacts.discard(body_id)

    # ------------------------------------------------------------- stepping
    def add_step_callback(self, fn: Callable[[], None], *, before: bool = False) -> None:
        """Call ``fn()`` at every physics step, before or (default) after ``stepSimulation``."""
        (self._pre_callbacks if before else self._callbacks).append(fn)

    def step(self, n_steps: int = 1) -> None:
        """Advance ``n_steps`` physics steps of 1/240 s: movers, physics, contacts, callbacks."""
        if not isinstance(n_steps, (int, np.integer)) or n_steps < 0:
            raise ValueError(f"n_steps must be an integer >= 0, got {n_steps!r}")
        c = self.client
        for _ in range(int(n_steps)):
            t_next = (self._steps + 1) * self.dt_s
            if self._movers:
                self._step_movers(t_next)
            for fn in self._pre_callbacks:
                fn()
            p.stepSimulation(physicsClientId=c)
            self._steps += 1
            self._update_contacts()
            for fn in self._callbacks:
                fn()

    def _step_movers(self, t_s: float) -> None:
        """Advance the walkers to ``t_s`` and place their kinematic bodies there."""
        c = self.client
        crowd = self._crowd
        if crowd.needs_robot:
            if self._static_cache is None or crowd.obstacles[0] is not self._static_cache[0]:
                self.prisms()
                crowd.obstacles = self._static_cache
            crowd.step(t_s, self.dt_s, self._robot_agent())
        else:
            crowd.step(t_s, self.dt_s, None)
        for (body, _r), w in zip(self._movers, crowd.walkers, strict=True):
            pr = self._prisms[body]
            p.resetBasePositionAndOrientation(body, [w.x_m, w.y_m, 0.5 * pr.height_m],
                                              [0, 0, 0, 1], physicsClientId=c)
            pr.x_m, pr.y_m = w.x_m, w.y_m

    def _robot_agent(self) -> Agent:
        """The robot as the walkers see it: true centre, world velocity, body radius."""
        pos, _ = self._base_link_pose()
        lin, _ = p.getBaseVelocity(self.robot_id, physicsClientId=self.client)
        return Agent(float(pos[0]), float(pos[1]), float(lin[0]), float(lin[1]),
                     self._robot_radius_m)

    def _update_contacts(self) -> None:
        now = set()
        for cp in p.getContactPoints(bodyA=self.robot_id, physicsClientId=self.client):
            other = cp[2]
            if other != self.floor_id and other != self.robot_id:
                now.add(other)
        self.collisions += len(now - self._contacts)
        self._contacts = now
        if now and self._movers:
            touched = [i for i, (body, _r) in enumerate(self._movers) if body in now]
            if touched:
                pos, _ = self._base_link_pose()
                for i in touched:
                    self._crowd.touch(i, self.time_s, (float(pos[0]), float(pos[1])))

    @property
    def time_s(self) -> float:
        """Simulated time (s): physics steps taken / 240."""
        return self._steps * self.dt_s

    @property
    def steps(self) -> int:
        return self._steps

    def in_contact(self) -> bool:
        """True while the robot touches any non-floor body."""
        return bool(self._contacts)

    def contact_bodies(self) -> frozenset[int]:
        return frozenset(self._contacts)

    def spawn_rng(self) -> np.random.Generator:
        """An independent child generator of the world's generator (deterministic order)."""
        return self.rng.spawn(1)[0]

    # ---------------------------------------------------------- ground truth
    def robot_pose(self) -> tuple[float, float, float]:
        """True planar pose ``(x_m, y_m, yaw_rad)`` of ``base_link`` (floor, between wheels)."""
        pos, orn = self._base_link_pose()
        yaw = p.getEulerFromQuaternion(orn, physicsClientId=self.client)[2]
        return float(pos[0]), float(pos[1]), float(yaw)

    def _base_link_pose(self):
        c = self.client
        pos, orn = p.getBasePositionAndOrientation(self.robot_id, physicsClientId=c)
        return p.multiplyTransforms(pos, orn, *self._inertial_inv, physicsClientId=c)

    def robot_velocity(self) -> tuple[float, float, float]:
        """True body-frame velocity ``(v_forward_m_s, v_left_m_s, yaw_rate_rad_s)``."""
        lin, ang = p.getBaseVelocity(self.robot_id, physicsClientId=self.client)
        yaw = self.robot_pose()[2]
        cs, sn = math.cos(yaw), math.sin(yaw)
        return (cs * lin[0] + sn * lin[1], -sn * lin[0] + cs * lin[1], float(ang[2]))

    def mover_states(self) -> list[MoverState]:
        """True mover states ``MoverState(id, x_m, y_m, vx_m_s, vy_m_s, radius_m)`` now
        (``id`` = body id; a plain tuple in that order)."""
        return [MoverState(body, w.x_m, w.y_m, w.vx_m_s, w.vy_m_s, r)
                for (body, r), w in zip(self._movers, self._crowd.walkers, strict=True)]

    def mover_params(self) -> list[MoverParams]:
        """The movers' realised parameters (speed, start time, route offset after the
        per-seed draws), in spec order; ``.to_dict()`` for the log."""
        return list(self._mover_params)

    def mover_contacts(self) -> list[int]:
        """Per mover, the number of contact reactions (step-backs) it started."""
        return [w.contacts for w in self._crowd.walkers]

    def link_pose(self, link_name: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """World pose (position, quaternion) of a robot link's URDF frame."""
        if link_name not in self._links:
            raise ValueError(f"link_name {link_name!r} not in the robot URDF")
        st = p.getLinkState(self.robot_id, self._links[link_name],
                            computeForwardKinematics=True, physicsClientId=self.client)
        return tuple(st[4]), tuple(st[5])

    @property
    def urdf_path(self) -> Path:
        return self._robot_urdf

    @property
    def _mover_ids(self) -> set[int]:
        return {m[0] for m in self._movers}

    def prisms(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact obstacle geometry now (movers at their current place).

        Returns
        -------
        boxes: (N, 6) rows ``(cx_m, cy_m, half_x_m, half_y_m, yaw_rad, height_m)``.
        cylinders: (M, 4) rows ``(cx_m, cy_m, radius_m, height_m)``.
        """
        if self._static_cache is None:
            static = [q for b, q in self._prisms.items() if b not in self._mover_ids]
            static += [q for group in self._compounds.values() for q in group]
            boxes = [(q.x_m, q.y_m, q.half_x_m, q.half_y_m, q.yaw_rad, q.height_m)
                     for q in static if q.kind == "box"]
            cyls = [(q.x_m, q.y_m, q.half_x_m, q.height_m)
                    for q in static if q.kind == "cylinder"]
            self._static_cache = (np.array(boxes, dtype=float).reshape(-1, 6),
                                  np.array(cyls, dtype=float).reshape(-1, 4))
        boxes, cyls = self._static_cache
        if not self._movers:
            return boxes.copy(), cyls.copy()
        movers = np.array([(self._prisms[b].x_m, self._prisms[b].y_m, r,
                            self._prisms[b].height_m) for b, r in self._movers])
        return boxes.copy(), np.vstack([cyls, movers])

    # ------------------------------------------------------------- lifetime
    def close(self) -> None:
        """Disconnect the PyBullet client. Idempotent."""
        if getattr(self, "client", -1) >= 0:
            try:
                p.disconnect(physicsClientId=self.client)
            except p.error:
                pass
            self.client = -1

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass
