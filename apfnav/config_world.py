"""The config's world as data: the SimWorld spec, rasterised grids and cross-checks.

Geometry (all in the world frame, metres):

* a wall is the rectangle of length ``|end - start| + thickness_m`` and width
  ``thickness_m`` around its segment (as SimWorld builds it); a box the
  rectangle ``size_m[:2]`` rotated by ``yaw_rad`` about its centre; a cylinder
  the disc of ``radius_m``;
* the perimeter (``world.enclose``) is four walls lying just inside
  ``[0, w] x [0, h]``;
* a map file's occupied cells are placed with :class:`apfnav.nav.grid.GridMap`'s
  convention (``origin_m`` = lower-left corner).

Rasterising marks a cell when its centre lies in a shape; shapes thinner than
a cell are widened to one cell so they never vanish from the grid.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from apfnav.config_yaml import Loc, did_you_mean
from apfnav.errors import InputError
from apfnav.nav.grid import GridMap

if TYPE_CHECKING:
    from apfnav.config import BoxSpec, CylinderSpec, ExperimentConfig, MoverSpec, WallSpec

    Shape = WallSpec | BoxSpec | CylinderSpec
    """An inline static object of ``world`` (or a perimeter wall as a :class:`WallSpec`)."""

MAX_GRID_CELLS = 16_000_000
"""Refuse world grids larger than this (4000 x 4000)."""


# --------------------------------------------------------------------------- shapes

def _wall_rect(w: WallSpec) -> tuple[np.ndarray, float, float, float]:
    """Wall -> (centre (2,), half_length, half_width, yaw).

    Like :class:`apfnav.robot.sim_world.SimWorld`, the wall box extends half its
    thickness beyond each end point (so walls meeting at a corner close it).
    """
    p0, p1 = np.asarray(w.start_m, float), np.asarray(w.end_m, float)
    d = p1 - p0
    return (0.5 * (p0 + p1), 0.5 * float(np.hypot(*d)) + 0.5 * w.thickness_m,
            0.5 * w.thickness_m, math.atan2(d[1], d[0]))


def wall_as_box(wall: dict[str, Any]) -> dict[str, Any]:
    """A world_spec wall as the equivalent box item (what SimWorld builds for it)."""
    p0, p1 = np.asarray(wall["start_m"], float), np.asarray(wall["end_m"], float)
    d = p1 - p0
    t = float(wall["thickness_m"])
    return {"center_m": [float(x) for x in 0.5 * (p0 + p1)],
            "size_m": [float(np.hypot(*d)) + t, t, float(wall["height_m"])],
            "yaw_rad": math.atan2(d[1], d[0])}


def _box_rect(b: BoxSpec) -> tuple[np.ndarray, float, float, float]:
    return np.asarray(b.center_m, float), 0.5 * b.size_m[0], 0.5 * b.size_m[1], b.yaw_rad


def _rect_distance(xy: np.ndarray, centre: np.ndarray, hx: float, hy: float,
                   yaw: float) -> np.ndarray:
    """Euclidean distance from points (..., 2) to a rotated rectangle (0 inside)."""
    c, s = math.cos(yaw), math.sin(yaw)
    q = np.asarray(xy, float) - centre
    lx = np.abs(q[..., 0] * c + q[..., 1] * s) - hx
    ly = np.abs(-q[..., 0] * s + q[..., 1] * c) - hy
    return np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))


def _shape_distance(kind: str, obj: Shape, xy: np.ndarray) -> np.ndarray:
    if kind == "wall":
        return _rect_distance(xy, *_wall_rect(obj))
    if kind == "box":
        return _rect_distance(xy, *_box_rect(obj))
    d = np.hypot(*(np.asarray(xy, float) - np.asarray(obj.center_m, float)).T).T
    return np.maximum(d - obj.radius_m, 0.0)


def enclosure_walls(cfg: ExperimentConfig) -> list[dict[str, Any]]:
    """The four perimeter walls (world_spec form), lying inside [0, w] x [0, h]."""
    if not cfg.world.enclose:
        return []
    w, h = cfg.size_m
    t, z = cfg.world.wall_thickness_m, cfg.world.wall_height_m
    e = 0.5 * t
    segs = [((0.0, e), (w, e)), ((w - e, 0.0), (w - e, h)), ((w, h - e), (0.0, h - e)),
            ((e, h), (e, 0.0))]
    return [{"start_m": [a[0], a[1]], "end_m": [b[0], b[1]], "thickness_m": t, "height_m": z}
            for a, b in segs]


def _perimeter_walls(cfg: ExperimentConfig) -> list[WallSpec]:
    """The perimeter walls of :func:`enclosure_walls` as :class:`WallSpec`."""
    from apfnav.config import WallSpec  # lazy: apfnav.config imports this module lazily

    return [WallSpec(name="perimeter", **w) for w in enclosure_walls(cfg)]


def _spec_item(kind: str, obj: Shape) -> dict[str, Any]:
    if kind == "wall":
        return {"start_m": list(obj.start_m), "end_m": list(obj.end_m),
                "thickness_m": obj.thickness_m, "height_m": obj.height_m}
    if kind == "box":
        return {"center_m": list(obj.center_m), "size_m": list(obj.size_m),
                "yaw_rad": obj.yaw_rad}
    return {"center_m": list(obj.center_m), "radius_m": obj.radius_m, "height_m": obj.height_m}


_KIND_LIST = {"wall": "walls", "box": "boxes", "cylinder": "cylinders"}


def _inline_objects(cfg: ExperimentConfig) -> list[tuple[str, int, Shape]]:
    """(kind, index in its config list, spec) for every inline static object."""
    out = []
    for kind, attr in _KIND_LIST.items():
        for i, obj in enumerate(getattr(cfg.world, attr)):
            out.append((kind, i, obj))
    return out


# --------------------------------------------------------------------------- map file

def load_map_grid(cfg: ExperimentConfig) -> GridMap:
    """Load ``world.map.file`` with :func:`apfnav.nav.maps.load_map` and place it.

    ``.yaml``/``.yml`` (ROS map_server) keep their own resolution and origin
    unless the config overrides them; other formats take ``map.resolution_m``
    (default ``world.resolution_m``) and ``map.origin_m`` (default [0, 0]).
    """
    spec = cfg.world.map
    assert spec is not None
    path = cfg.resolve_path(spec.file)
    if not path.is_file():
        raise InputError(f"no such map file: {path}")
    from apfnav.nav.maps import MapError, load_map  # lazy: only configs with a map need it

    try:
        loaded = load_map(path)
    except MapError as exc:
        raise InputError(f"cannot load map file {path}: {exc}") from None
    occ, res, origin = loaded.occupied, loaded.resolution_m, loaded.origin_m
    if Path(path).suffix.lower() not in (".yaml", ".yml"):
        res, origin = cfg.world.resolution_m, (0.0, 0.0)
    if spec.resolution_m is not None:
        res = spec.resolution_m
    if spec.origin_m is not None:
        origin = spec.origin_m
    return GridMap(occ, res, origin)


# --------------------------------------------------------------------------- spec

def world_spec(cfg: ExperimentConfig) -> dict[str, Any]:
    """The plain mapping SimWorld takes. See :meth:`ExperimentConfig.world_spec`."""
    walls = enclosure_walls(cfg) + [_spec_item("wall", w) for w in cfg.world.walls]
    grid = cfg.map_grid()
    occupancy = None
    if grid is not None:
        occupancy = {"cells": grid.occupied.copy(), "resolution_m": grid.resolution_m,
                     "origin_m": list(grid.origin_m), "height_m": cfg.world.map.height_m}
    movers = [mover_spec(m, cfg.world.mover_behaviour) for m in cfg.world.movers]
    s = cfg.session.start
    return {
        "walls": walls,
        "boxes": [_spec_item("box", b) for b in cfg.world.boxes],
        "cylinders": [_spec_item("cylinder", c) for c in cfg.world.cylinders],
        "occupancy": occupancy,
        "movers": movers,
        "robot_start": {"xy_m": list(s.xy_m), "yaw_rad": s.yaw_rad},
    }


def mover_spec(m: MoverSpec, behaviour_override: str | None = None) -> dict[str, Any]:
    """One ``world.movers`` entry as the SimWorld mover mapping.

    The keys of today's scripted movers only, plus the behaviour and variation
    keys when they differ from their defaults (so existing specs are unchanged).
    ``behaviour_override`` is ``world.mover_behaviour``.
    """
    behaviour = m.behaviour
    if behaviour_override == "reactive":
        behaviour = "reactive"
    elif behaviour_override == "scripted" and behaviour == "reactive":
        behaviour = "dwell" if m.dwell is not None else "scripted"
    d: dict[str, Any] = {"radius_m": m.radius_m, "height_m": m.height_m,
                         "waypoints_m": [list(p) for p in m.waypoints_m],
                         "speed_m_s": m.speed_m_s, "mode": m.mode,
                         "start_time_s": m.start_time_s}
    if m.name is not None:
        d["name"] = m.name
    if behaviour != "scripted":
        d["behaviour"] = behaviour
    if m.dwell is not None:
        d["dwell"] = {"at": list(m.dwell.at), "duration_s": m.dwell.duration_s}
    if m.speed_band_m_s is not None:
        d["speed_band_m_s"] = list(m.speed_band_m_s)
    if m.start_time_jitter_s:
        d["start_time_jitter_s"] = m.start_time_jitter_s
    if any(m.offset_jitter_m):
        d["offset_jitter_m"] = list(m.offset_jitter_m)
    return d


def _find_named(cfg: ExperimentConfig, name: str) -> tuple[str, int] | None:
    for kind, i, obj in _inline_objects(cfg):
        if obj.name == name:
            return kind, i
    return None


def scheduled_changes(cfg: ExperimentConfig) -> list[dict[str, Any]]:
    """See :meth:`ExperimentConfig.scheduled_changes`."""
    n_perimeter = len(enclosure_walls(cfg))
    out = []
    for ch in sorted(cfg.world.changes, key=lambda c: c.at_s):
        if ch.remove is not None:
            kind, i = _find_named(cfg, ch.remove)  # existence checked by cross_check
            index = i + n_perimeter if kind == "wall" else i
            out.append({"at_s": ch.at_s, "action": "remove", "kind": kind, "index": index,
                        "name": ch.remove, "spec": _spec_item(kind, getattr(
                            cfg.world, _KIND_LIST[kind])[i])})
            continue
        for kind in ("box", "wall", "cylinder"):
            obj = getattr(ch, f"add_{kind}")
            if obj is not None:
                out.append({"at_s": ch.at_s, "action": "add", "kind": kind, "index": None,
                            "name": obj.name, "spec": _spec_item(kind, obj)})
    for ch in out:
        if ch["kind"] == "wall":
            ch["box"] = wall_as_box(ch["spec"])
    return out


def _objects_at(cfg: ExperimentConfig, t_s: float | None) -> list[tuple[str, Shape]]:
    """Inline static objects present at time ``t_s`` (``None``: initially)."""
    objs: list[tuple[str, Shape]] = [(kind, obj) for kind, _, obj in _inline_objects(cfg)]
    if t_s is None:
        return objs
    removed: set[str] = set()
    for ch in sorted(cfg.world.changes, key=lambda c: c.at_s):
        if ch.at_s > t_s:
            break
        if ch.remove is not None:
            removed.add(ch.remove)
        for kind in ("box", "wall", "cylinder"):
            obj = getattr(ch, f"add_{kind}")
            if obj is not None:
                objs.append((kind, obj))
    return [(k, o) for k, o in objs if o.name is None or o.name not in removed]


# --------------------------------------------------------------------------- grids

def _empty_grid(cfg: ExperimentConfig, resolution_m: float | None) -> GridMap:
    res = resolution_m or cfg.world.resolution_m
    w, h = cfg.size_m
    cols, rows = max(1, int(round(w / res))), max(1, int(round(h / res)))
    if rows * cols > MAX_GRID_CELLS:
        raise InputError(f"world grid {cols}x{rows} at {res} m is too large "
                         f"(> {MAX_GRID_CELLS} cells); raise world.resolution_m")
    return GridMap(np.zeros((rows, cols), bool), res, (0.0, 0.0))


def _cell_centres(grid: GridMap) -> np.ndarray:
    cols, rows = np.meshgrid(np.arange(grid.cols), np.arange(grid.rows))
    return grid.cell_to_world(np.stack([cols, rows], axis=-1))


def _paint(grid: GridMap, centres: np.ndarray, kind: str, obj: Shape) -> None:
    """Mark the cells whose centre lies in the shape (widened to >= one cell)."""
    half_cell = 0.5 * grid.resolution_m
    if kind in ("wall", "box"):
        c, hx, hy, yaw = _wall_rect(obj) if kind == "wall" else _box_rect(obj)
        r = max(hx, hy) + grid.resolution_m
        d = _window_distance(grid, centres, c, r,
                             lambda p: _rect_distance(p, c, max(hx, half_cell),
                                                      max(hy, half_cell), yaw))
    else:
        c = np.asarray(obj.center_m, float)
        rad = max(obj.radius_m, half_cell)
        d = _window_distance(grid, centres, c, rad + grid.resolution_m,
                             lambda p: np.maximum(np.hypot(p[..., 0] - c[0], p[..., 1] - c[1])
                                                  - rad, 0.0))
    if d is not None:
        (r0, r1, c0, c1), dist = d
        grid.occupied[r0:r1, c0:c1] |= dist <= 1e-9


def _window_distance(grid: GridMap, centres: np.ndarray, c: np.ndarray, r: float,
                     fn: Callable[[np.ndarray], np.ndarray]
                     ) -> tuple[tuple[int, int, int, int], np.ndarray] | None:
    """Evaluate ``fn`` only on the cells of the bounding square of radius ``r`` around ``c``."""
    lo = grid.world_to_cell(np.array([c[0] - r, c[1] + r]))
    hi = grid.world_to_cell(np.array([c[0] + r, c[1] - r]))
    c0, r0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
    c1, r1 = min(int(hi[0]) + 1, grid.cols), min(int(hi[1]) + 1, grid.rows)
    if c0 >= c1 or r0 >= r1:
        return None
    return (r0, r1, c0, c1), fn(centres[r0:r1, c0:c1])


def _paint_map(grid: GridMap, centres: np.ndarray, m: GridMap) -> None:
    cells = m.world_to_cell(centres)
    ok = (cells[..., 0] >= 0) & (cells[..., 0] < m.cols) & (cells[..., 1] >= 0) & (
        cells[..., 1] < m.rows)
    occ = np.zeros(grid.shape, bool)
    occ[ok] = m.occupied[cells[..., 1][ok], cells[..., 0][ok]]
    grid.occupied |= occ


def _raster(cfg: ExperimentConfig, objects: list[tuple[str, Shape]], with_map: bool,
            with_perimeter: bool, resolution_m: float | None) -> GridMap:
    grid = _empty_grid(cfg, resolution_m)
    centres = _cell_centres(grid)
    if with_perimeter:
        for w in _perimeter_walls(cfg):
            _paint(grid, centres, "wall", w)
    if with_map and cfg.map_grid() is not None:
        _paint_map(grid, centres, cfg.map_grid())
    for kind, obj in objects:
        _paint(grid, centres, kind, obj)
    return grid


def static_grid(cfg: ExperimentConfig, t_s: float | None = None,
                resolution_m: float | None = None) -> GridMap:
    """Ground-truth static world as a grid, at time ``t_s`` (``None`` = initially)."""
    return _raster(cfg, _objects_at(cfg, t_s), True, True, resolution_m)


def known_grid(cfg: ExperimentConfig, rng: np.random.Generator) -> GridMap:
    """The prior map the robot starts with (``world.knowledge``); all-free for ``unknown``."""
    k = cfg.world.knowledge
    if k.mode == "known":
        return static_grid(cfg)
    if k.mode == "unknown":
        return _empty_grid(cfg, None)
    objs = [(kind, obj) for kind, _, obj in _inline_objects(cfg)]
    if k.objects:
        chosen = [(kind, o) for kind, o in objs if o.name in set(k.objects)]
    else:
        n = int(round(k.fraction * len(objs)))
        idx = np.sort(rng.choice(len(objs), size=n, replace=False)) if objs else []
        chosen = [objs[i] for i in idx]
    return _raster(cfg, chosen, True, True, None)


# --------------------------------------------------------------------------- checks

def _loc_of(kind: str, i: int) -> Loc:
    return ("world", _KIND_LIST[kind], i)


def cross_check(cfg: ExperimentConfig) -> list[tuple[Loc, str]]:
    """Checks that span fields; returns ``[(key path, message)]`` (empty = fine)."""
    errs: list[tuple[Loc, str]] = []
    if cfg.world.map is not None:
        try:
            cfg.map_grid()
        except InputError as exc:
            errs.append((("world", "map", "file"), str(exc)))
            return errs
        except ImportError as exc:
            errs.append((("world", "map", "file"), f"map loading unavailable: {exc}"))
            return errs
    w, h = cfg.size_m
    res = cfg.world.resolution_m
    if w / res * (h / res) > MAX_GRID_CELLS:
        errs.append((("world", "resolution_m"), f"{res} m gives a grid of "
                     f"{int(w / res)}x{int(h / res)} cells (> {MAX_GRID_CELLS}); use a "
                     "coarser resolution"))
        return errs
    if min(w, h) < 2 * res:
        errs.append((("world", "size_m"), f"{[w, h]} m is smaller than two cells of "
                     f"{res} m"))
        return errs

    # names: unique, and references resolve
    names: dict[str, Loc] = {}
    for kind, i, obj in _inline_objects(cfg):
        if obj.name is None:
            continue
        if obj.name in names:
            errs.append((_loc_of(kind, i) + ("name",), f"duplicate name {obj.name!r} "
                         f"(also {'.'.join(map(str, names[obj.name]))})"))
        names[obj.name] = _loc_of(kind, i)
    for i, ch in enumerate(cfg.world.changes):
        if ch.remove is not None and ch.remove not in names:
            errs.append((("world", "changes", i, "remove"), f"no inline wall, box or cylinder "
                         f"named {ch.remove!r}{did_you_mean(ch.remove, names)}"))
    for i, nm in enumerate(cfg.world.knowledge.objects):
        if nm not in names:
            errs.append((("world", "knowledge", "objects", i), f"no inline object named "
                         f"{nm!r}{did_you_mean(nm, names)}"))

    # start and goals: inside the world, clear of static obstacles by the robot radius
    r = cfg.robot.radius_m
    points: list[tuple[Loc, tuple[float, float]]] = [
        (("session", "start", "xy_m"), cfg.session.start.xy_m)]
    if cfg.session.goals_xy_m:
        points += [(("session", "goals_xy_m", i), g) for i, g in enumerate(cfg.session.goals_xy_m)]
    elif cfg.session.goal_xy_m is not None:
        points.append((("session", "goal_xy_m"), cfg.session.goal_xy_m))
    else:
        points.append((("session",), cfg.goals[0]))
    grid = cfg.map_grid()
    perimeter = _perimeter_walls(cfg)
    for loc, p in points:
        what = "start" if loc[1:2] == ("start",) else "goal"
        if loc == ("session",):
            what = f"default goal {list(p)} (set session.goal_xy_m)"
        if not (0.0 <= p[0] <= w and 0.0 <= p[1] <= h):
            errs.append((loc, f"{what} {list(p)} is outside the world [0, {w:g}] x [0, {h:g}] m"))
            continue
        hit = None
        for wall in perimeter:
            if float(_shape_distance("wall", wall, np.asarray(p))) < r:
                hit = "the perimeter wall"
        for kind, i, obj in _inline_objects(cfg):
            if hit is None and float(_shape_distance(kind, obj, np.asarray(p))) < r:
                label = f" {obj.name!r}" if obj.name else ""
                hit = f"{kind}{label} (world.{_KIND_LIST[kind]}.{i})"
        if hit is None and grid is not None and _map_blocked(grid, p, r):
            hit = "an occupied cell of the map file"
        if hit is not None:
            errs.append((loc, f"{what} {list(p)} is inside or within the robot radius "
                         f"({r} m) of {hit}"))

    for i, m in enumerate(cfg.world.movers):
        outside = False
        for j, p in enumerate(m.waypoints_m):
            if not (0.0 <= p[0] <= w and 0.0 <= p[1] <= h):
                outside = True
                errs.append((("world", "movers", i, "waypoints_m", j),
                             f"waypoint {list(p)} is outside the world [0, {w:g}] x [0, {h:g}] m"))
        jx, jy = m.offset_jitter_m
        if not outside and (jx or jy):
            for sx, sy in ((-1, -1), (-1, 1), (1, -1), (1, 1)):
                dx, dy = sx * jx, sy * jy
                if any(not (0.0 <= p[0] + dx <= w and 0.0 <= p[1] + dy <= h)
                       for p in m.waypoints_m):
                    outside = True
                    errs.append((("world", "movers", i, "offset_jitter_m"),
                                 f"shifted by [{dx:g}, {dy:g}] m the route leaves the world "
                                 f"[0, {w:g}] x [0, {h:g}] m"))
                    break
        if not outside:
            shifts = [(0.0, 0.0)] + ([(sx * jx, sy * jy) for sx in (-1, 1) for sy in (-1, 1)]
                                     if (jx or jy) else [])
            for dx, dy in shifts:
                hit = _mover_path_hit(cfg, m, perimeter, (dx, dy))
                if hit is not None:
                    key = "waypoints_m" if (dx, dy) == (0.0, 0.0) else "offset_jitter_m"
                    at = "" if key == "waypoints_m" else f" shifted by [{dx:g}, {dy:g}] m"
                    errs.append((("world", "movers", i, key),
                                 f"the mover (radius {m.radius_m} m){at} would pass through "
                                 f"{hit}"))
                    break

    v_pred = cfg.tracking.prediction.max_speed_m_s
    for i, m in enumerate(cfg.world.movers):
        top = m.top_speed_m_s
        key = "speed_m_s" if m.speed_band_m_s is None else "speed_band_m_s"
        if cfg.tracking.enabled and top > v_pred + 1e-12:
            errs.append((("world", "movers", i, key), f"{top} m/s is faster than the "
                         f"predictor represents: raise tracking.prediction.max_speed_m_s "
                         f"(now {v_pred:g}) to at least {top:g}, keeping "
                         f"tracking.prediction.cell_m / step_s >= it"))

    # rates and limits
    rate = cfg.session.control_rate_hz
    if cfg.nav.replan_rate_hz > rate:
        errs.append((("nav", "replan_rate_hz"), f"{cfg.nav.replan_rate_hz} Hz is above the "
                     f"control rate ({rate:g} Hz)"))
    if cfg.robot.kinect.rate_hz > rate or abs(rate / cfg.robot.kinect.rate_hz
                                             - round(rate / cfg.robot.kinect.rate_hz)) > 1e-9:
        errs.append((("robot", "kinect", "rate_hz"), f"{cfg.robot.kinect.rate_hz:g} Hz must "
                     f"divide the control rate session.control_rate_hz={rate:g}"))
    if cfg.robot.lidar.enabled and cfg.robot.lidar.rate_hz > rate:
        errs.append((("robot", "lidar", "rate_hz"), f"{cfg.robot.lidar.rate_hz:g} Hz is above "
                     f"the control rate session.control_rate_hz={rate:g}"))
    wheel = cfg.robot.wheel
    v_max = wheel.max_wheel_speed_rad_s * wheel.radius_m
    if cfg.nav.max_speed_m_s * cfg.avoidance.speed_scale_max > v_max + 1e-12:
        errs.append((("nav", "max_speed_m_s"), f"{cfg.nav.max_speed_m_s} m/s x "
                     f"avoidance.speed_scale_max {cfg.avoidance.speed_scale_max} exceeds the "
                     f"wheels' top speed {v_max:.3g} m/s (robot.wheel)"))
    omega_max = 2.0 * v_max / wheel.separation_m
    if cfg.nav.max_omega_rad_s > omega_max + 1e-12:
        errs.append((("nav", "max_omega_rad_s"), f"{cfg.nav.max_omega_rad_s} rad/s exceeds "
                     f"the wheels' top yaw rate {omega_max:.3g} rad/s"))
    if cfg.avoidance.lead_time_s > cfg.tracking.prediction.horizon_s:
        errs.append((("avoidance", "lead_time_s"), f"{cfg.avoidance.lead_time_s} s is longer "
                     f"than the prediction horizon tracking.prediction.horizon_s="
                     f"{cfg.tracking.prediction.horizon_s}"))
    if cfg.robot.kinect.range_max_m <= cfg.robot.radius_m:
        errs.append((("robot", "kinect", "range_max_m"), "must exceed robot.radius_m"))

    ser = cfg.driver.serial
    if cfg.driver.kind == "serial" and not ser.virtual_base and not ser.port:
        errs.append((("driver", "serial", "port"), "required when driver.kind is serial and "
                     "virtual_base is false"))
    if cfg.robot.urdf is not None and not cfg.resolve_path(cfg.robot.urdf).is_file():
        errs.append((("robot", "urdf"), f"no such URDF file: {cfg.resolve_path(cfg.robot.urdf)}"))
    return errs


def _mover_path_hit(cfg: ExperimentConfig, mover: MoverSpec, perimeter: list[WallSpec],
                    shift_m: tuple[float, float] = (0.0, 0.0)) -> str | None:
    """What static object (if any) the mover's disc overlaps along its route shifted
    by ``shift_m`` (sampled every 5 cm, closing the loop for ``mode: loop``)."""
    pts = np.asarray(mover.waypoints_m, float) + np.asarray(shift_m, float)
    if mover.mode == "loop":
        pts = np.vstack([pts, pts[:1]])
    samples = [pts[-1:]]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        n = max(int(math.ceil(float(np.hypot(*(b - a))) / 0.05)), 1)
        samples.append(a + (b - a) * (np.arange(n) / n)[:, None])
    xy = np.vstack(samples)
    r = mover.radius_m
    for wall in perimeter:
        if (_shape_distance("wall", wall, xy) < r).any():
            return "the perimeter wall"
    for kind, i, obj in _inline_objects(cfg):
        if (_shape_distance(kind, obj, xy) < r).any():
            label = f" {obj.name!r}" if obj.name else ""
            return f"{kind}{label} (world.{_KIND_LIST[kind]}.{i})"
    grid = cfg.map_grid()
    if grid is not None and any(_map_blocked(grid, tuple(p), r) for p in xy[::4]):
        return "occupied cells of the map file"
    return None


def _map_blocked(grid: GridMap, p: tuple[float, float], r: float) -> bool:
    """Any occupied map cell whose centre is within ``r`` of ``p``."""
    n = int(math.ceil(r / grid.resolution_m)) + 1
    c = grid.world_to_cell(np.asarray(p))
    cols = np.arange(c[0] - n, c[0] + n + 1)
    rows = np.arange(c[1] - n, c[1] + n + 1)
    cc, rr = np.meshgrid(cols, rows)
    ok = (cc >= 0) & (cc < grid.cols) & (rr >= 0) & (rr < grid.rows)
    cc, rr = cc[ok], rr[ok]
    occ = grid.occupied[rr, cc]
    if not occ.any():
        return False
    xy = grid.cell_to_world(np.stack([cc[occ], rr[occ]], axis=-1))
    return bool((np.hypot(xy[:, 0] - p[0], xy[:, 1] - p[1]) < r).any())
