"""The experiment config: one YAML file describes one drive session.

Every field has a default, so a five-line file works::

    world:
      size_m: [8, 6]
    session:
      start: {xy_m: [1, 1], yaw_rad: 0}
      goal_xy_m: [7, 5]

Sections (all lengths in metres, angles in radians unless the name says
``_deg``, rates in Hz, times in seconds):

``world``    size, grid resolution, perimeter walls, a map file or inline walls,
             boxes and cylinders, moving obstacles, scheduled changes and how
             much of the map the robot knows in advance;
``robot``    radius, wheels and encoders, Kinect, odometry noise;
``driver``   ``sim`` or ``serial`` (port, baud, timeouts, lockstep,
             ``virtual_base`` to serve the simulator on a pty);
``nav``      planner (``midpoint``/``astar``/``apf``, ``g``, ``gamma``), inflation,
             replanning, costmap, local controller and limits;
``tracking`` detector, tracker life cycle and Markov prediction;
``avoidance`` velocity scaling bounds, lead time, local replanning window;
``safety``   collision monitor zones (stop, slowdown, approach) and point memory;
``anticipation`` occlusion-aware speed (phantom walkers, learned lanes);
``session``  start pose, goal(s), timeout, control rate, seed;
``output``   directory, plot, GIF, log.

Validation is pydantic v2 (``extra="forbid"``), plus cross-field checks done
here (start/goal inside the world and free of static obstacles inflated by the
robot radius, rates dividing the 240 Hz physics rate, speed limits the wheels
can reach). Every error becomes one :class:`apfnav.errors.InputError` whose
lines read ``FILE:LINE: key.path: message`` (see :mod:`apfnav.config_yaml`).

Reference for the schema shape: ir-sim's YAML-first experiments; pydantic's
``ValidationError.errors()`` gives ``loc`` tuples that are mapped to lines.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
import typing
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from apfnav.config_yaml import (
    Loc,
    SourceMap,
    apply_override,
    did_you_mean,
    dotted,
    load_yaml_with_lines,
    parse_override,
)
from apfnav.errors import InputError
from apfnav.localization.amcl import AmclParams
from apfnav.nav.anticipation import AnticipationParams, LaneParams
from apfnav.nav.avoidance import AvoidanceParams, LocalReplanParams
from apfnav.nav.controller import CONTROLLERS, ControllerParams
from apfnav.nav.costmap import Costmap
from apfnav.nav.costmap_planner import CostmapPlannerParams
from apfnav.nav.flank import FlankParams
from apfnav.nav.following import FollowParams
from apfnav.nav.looking import LookParams
from apfnav.nav.recovery import ProgressChecker, RecoveryParams
from apfnav.nav.registry import PLANNERS
from apfnav.nav.safety import RecentPoints, SafetyParams
from apfnav.robot.drive import PHYSICS_RATE_HZ, WheelParams, check_control_rate
from apfnav.robot.gyro import GyroParams
from apfnav.robot.kinect import KinectModel, KinectParams
from apfnav.robot.lidar import LidarModel, LidarMount
from apfnav.robot.movers import WALKERS
from apfnav.robot.odometry import Odometry
from apfnav.robot.odometry_errors import OdometryErrors
from apfnav.tracking.cv import ConstantVelocityPredictor
from apfnav.tracking.detect import DetectorParams
from apfnav.tracking.markov import MarkovPredictor
from apfnav.tracking.predictors import PREDICTORS
from apfnav.tracking.tracker import TrackerParams

if typing.TYPE_CHECKING:
    from apfnav.nav.grid import GridMap

PosFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
Fraction = Annotated[float, Field(ge=0, le=1)]
XY = tuple[float, float]


class _Section(BaseModel):
    """Base of every section: unknown keys are errors; values are checked on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


def registered(name: str, registry: Iterable[str], what: str) -> str:
    """``name`` if it is in ``registry``, else ``ValueError`` listing the registered
    names (inside a validator this becomes ``FILE:LINE: key: unknown ...``, exit 2)."""
    names = list(registry)
    if name not in names:
        raise ValueError(f"unknown {what} {name!r}; choose one of {', '.join(sorted(names))}")
    return name


# --------------------------------------------------------------------------- defaults
# Defaults are stated once, in the library's parameter classes; a section field that
# mirrors a library parameter reads its default from there (``_WHEEL.radius_m``).
# MIRRORS lists each pair; tests/test_config.py checks every shared field against it.

def defaults_of(owner: Any) -> SimpleNamespace:
    """The defaults of a parameter class, as attributes.

    Parameters
    ----------
    owner:
        A dataclass (its fields' defaults; ``default_factory`` is called) or any
        callable (its parameters that have a default, e.g. a class's ``__init__``).

    Returns
    -------
    SimpleNamespace
        ``name -> default`` for every field or parameter that has one.
    """
    if dataclasses.is_dataclass(owner):
        out = {}
        for f in dataclasses.fields(owner):
            if f.default is not dataclasses.MISSING:
                out[f.name] = f.default
            elif f.default_factory is not dataclasses.MISSING:
                out[f.name] = f.default_factory()
        return SimpleNamespace(**out)
    return SimpleNamespace(**{n: p.default for n, p in inspect.signature(owner).parameters.items()
                              if p.default is not inspect.Parameter.empty})


@dataclasses.dataclass(frozen=True)
class Mirror:
    """A config section whose fields take their defaults from a library parameter class.

    ``rename``: config field -> library name where they differ; ``to_config``: config
    field -> conversion of the library default (e.g. ``math.degrees`` for ``_deg``
    fields of a ``_rad`` parameter); ``derived``: fields whose ``None`` default means
    "from another section" (the library's own default serves direct library use);
    ``unrelated``: fields that share a name with the library but not its meaning."""

    section: str
    owner: Any
    rename: dict[str, str] = dataclasses.field(default_factory=dict)
    to_config: dict[str, Callable[[Any], Any]] = dataclasses.field(default_factory=dict)
    derived: tuple[str, ...] = ()
    unrelated: tuple[str, ...] = ()


_WHEEL = defaults_of(WheelParams)
_KINECT = defaults_of(KinectParams)
_KINECT_MODEL = defaults_of(KinectModel)
_LIDAR_MODEL = defaults_of(LidarModel)
_LIDAR_MOUNT = defaults_of(LidarMount)
_ODOMETRY = defaults_of(Odometry)
_ODOMETRY_ERRORS = defaults_of(OdometryErrors)
_COSTMAP = defaults_of(Costmap)
_CONTROLLER = defaults_of(ControllerParams)
_COSTMAP_PLANNER = defaults_of(CostmapPlannerParams)
_RECOVERY = defaults_of(RecoveryParams)
_PROGRESS = defaults_of(ProgressChecker)
_DETECTOR = defaults_of(DetectorParams)
_TRACKER = defaults_of(TrackerParams)
_MARKOV = defaults_of(MarkovPredictor)
_CV = defaults_of(ConstantVelocityPredictor)
_AVOIDANCE = defaults_of(AvoidanceParams)
_LOCAL_REPLAN = defaults_of(LocalReplanParams)
_SAFETY = defaults_of(SafetyParams)
_RECENT_POINTS = defaults_of(RecentPoints)
_ANTICIPATION = defaults_of(AnticipationParams)
_LANE = defaults_of(LaneParams)
_LOOK = defaults_of(LookParams)
_FLANK = defaults_of(FlankParams)
_GYRO = defaults_of(GyroParams)
_AMCL = defaults_of(AmclParams)
_FOLLOW = defaults_of(FollowParams)

MIRRORS: tuple[Mirror, ...] = (
    Mirror("robot.wheel", WheelParams),
    Mirror("robot.kinect", KinectParams),
    Mirror("robot.kinect", KinectModel),
    Mirror("robot.lidar", LidarModel),
    Mirror("robot.lidar", LidarMount),
    Mirror("robot.odometry", Odometry),
    Mirror("robot.odometry_errors", OdometryErrors),
    Mirror("robot.gyro", GyroParams, rename={"bias_deg_s": "bias_rad_s",
                                             "noise_density_deg_s_rthz": "noise_density_rad_s_rthz",
                                             "bias_walk_deg_s_rts": "bias_walk_rad_s_rts"},
           to_config=dict.fromkeys(("bias_deg_s", "noise_density_deg_s_rthz",
                                    "bias_walk_deg_s_rts"), math.degrees)),
    Mirror("nav", ControllerParams),
    Mirror("nav", CostmapPlannerParams),
    Mirror("nav.costmap", Costmap),
    Mirror("nav.controller", ControllerParams),
    Mirror("nav.recovery", RecoveryParams, rename={"spin_angle_deg": "spin_angle_rad"},
           to_config={"spin_angle_deg": math.degrees}),
    Mirror("nav.recovery", ProgressChecker),
    Mirror("tracking.detector", DetectorParams),
    Mirror("tracking.tracker", TrackerParams),
    Mirror("tracking.prediction", MarkovPredictor),
    Mirror("tracking.prediction", ConstantVelocityPredictor),
    Mirror("avoidance", AvoidanceParams),
    Mirror("avoidance.local_replan", LocalReplanParams),
    Mirror("safety", SafetyParams,
           derived=("footprint_radius_m", "max_decel_m_s2", "reaction_s")),
    Mirror("safety.memory", RecentPoints, rename={"bin_deg": "bin_rad"},
           to_config={"bin_deg": math.degrees}),
    Mirror("anticipation", AnticipationParams, derived=("decel_m_s2",)),
    Mirror("anticipation.lane", LaneParams),
    Mirror("anticipation.look", LookParams),
    Mirror("anticipation.flank", FlankParams),
    Mirror("localization.amcl", AmclParams),
    Mirror("anticipation.follow", FollowParams, derived=("distance_m",)),
)
"""Each config section (dotted path) and the library class its defaults come from."""


# --------------------------------------------------------------------------- world

class WallSpec(_Section):
    """A straight wall: a box of ``thickness_m`` around the segment start -> end."""

    name: str | None = None
    start_m: XY
    end_m: XY
    thickness_m: PosFloat = 0.1
    height_m: PosFloat = 1.0


class BoxSpec(_Section):
    """A box standing on the floor, ``size_m = [sx, sy, sz]`` before the yaw rotation."""

    name: str | None = None
    center_m: XY
    size_m: tuple[PosFloat, PosFloat, PosFloat] = (0.5, 0.5, 0.75)
    yaw_rad: float = 0.0


class CylinderSpec(_Section):
    """An upright cylinder (table leg, pillar, bin)."""

    name: str | None = None
    center_m: XY
    radius_m: PosFloat = 0.2
    height_m: PosFloat = 0.75


class DwellSpec(_Section):
    """Stops of a ``dwell`` (or ``reactive``) walker: ``duration_s`` standing still at
    each arrival at a waypoint whose index (into ``waypoints_m``) is in ``at``."""

    at: list[Annotated[int, Field(ge=0)]] = Field(min_length=1)
    duration_s: NonNegFloat = 4.0

    @field_validator("at", mode="before")
    @classmethod
    def _one_index(cls, v: Any) -> Any:
        return [v] if isinstance(v, int) else v


class MoverSpec(_Section):
    """A moving obstacle: an upright cylinder following ``waypoints_m`` at ``speed_m_s``.

    ``mode``: ``loop`` (back to the first waypoint and round again),
    ``pingpong`` (back and forth), ``once`` (stop at the last waypoint).
    It waits at the first waypoint until ``start_time_s``.

    ``behaviour`` (see :mod:`apfnav.robot.movers`): ``scripted`` (exact
    constant-speed route, never reacts), ``dwell`` (the route with stops, needs
    ``dwell``), ``reactive`` (social-force walker that sees the robot). Every
    behaviour steps back when the robot touches it.

    Per-seed variation (drawn from the session seed): ``speed_band_m_s: [lo, hi]``
    replaces ``speed_m_s`` by a uniform draw; the start is drawn from
    ``[start_time_s, start_time_s + start_time_jitter_s]``; the whole route is
    shifted by ``(dx, dy)``, ``|dx| <= offset_jitter_m[0]``, ``|dy| <= offset_jitter_m[1]``.
    """

    name: str | None = None
    radius_m: PosFloat = 0.25
    height_m: PosFloat = 1.7
    waypoints_m: list[XY] = Field(min_length=2)
    speed_m_s: PosFloat = 0.5
    mode: Literal["loop", "pingpong", "once"] = "loop"
    start_time_s: NonNegFloat = 0.0
    behaviour: str = "scripted"
    """A name in :data:`apfnav.robot.movers.WALKERS`."""
    dwell: DwellSpec | None = None
    speed_band_m_s: tuple[PosFloat, PosFloat] | None = None
    start_time_jitter_s: NonNegFloat = 0.0
    offset_jitter_m: tuple[NonNegFloat, NonNegFloat] = (0.0, 0.0)

    @field_validator("behaviour")
    @classmethod
    def _registered_behaviour(cls, v: str) -> str:
        return registered(v, WALKERS, "mover behaviour")

    @property
    def top_speed_m_s(self) -> float:
        """The fastest this mover can walk: the band's top, else ``speed_m_s``."""
        return self.speed_band_m_s[1] if self.speed_band_m_s is not None else self.speed_m_s

    @model_validator(mode="after")
    def _behaviour(self) -> MoverSpec:
        if self.speed_band_m_s is not None and self.speed_band_m_s[0] > self.speed_band_m_s[1]:
            raise ValueError(f"speed_band_m_s {list(self.speed_band_m_s)} must be [lo, hi] "
                             "with lo <= hi")
        if self.behaviour == "dwell" and self.dwell is None:
            raise ValueError("behaviour 'dwell' needs dwell: {at: [waypoint index, ...], "
                             "duration_s: s}")
        if self.dwell is not None:
            if self.behaviour == "scripted":
                raise ValueError("dwell is for behaviour 'dwell' or 'reactive', not 'scripted'")
            for a in self.dwell.at:
                if a >= len(self.waypoints_m):
                    raise ValueError(f"dwell.at: waypoint index {a} out of range "
                                     f"0..{len(self.waypoints_m) - 1}")
        return self


class MapSpec(_Section):
    """An occupancy map file: MovingAI ``.map``, ROS map_server ``map.yaml``, ``.npy``.

    ``file`` is resolved relative to the config file. ``resolution_m`` and
    ``origin_m`` default to the values in a ROS ``map.yaml``; for ``.map`` and
    ``.npy`` (which carry none) to ``world.resolution_m`` and ``[0, 0]``.
    Each occupied cell becomes a wall block ``height_m`` tall.
    """

    file: str
    resolution_m: PosFloat | None = None
    origin_m: XY | None = None
    height_m: PosFloat = 1.0


class ChangeSpec(_Section):
    """A scheduled change of the static world at ``at_s`` (one action per entry).

    ``add_box`` / ``add_wall`` / ``add_cylinder`` place a new object (e.g. a
    door closing); ``remove`` takes away a named inline object.
    """

    at_s: NonNegFloat
    add_box: BoxSpec | None = None
    add_wall: WallSpec | None = None
    add_cylinder: CylinderSpec | None = None
    remove: str | None = None

    @model_validator(mode="after")
    def _one_action(self) -> ChangeSpec:
        n = sum(x is not None for x in (self.add_box, self.add_wall, self.add_cylinder,
                                        self.remove))
        if n != 1:
            raise ValueError("give exactly one of add_box, add_wall, add_cylinder, remove "
                             f"(got {n})")
        return self


class KnowledgeSpec(_Section):
    """What the robot knows of the static world before it starts.

    ``known``: the whole initial static world; ``unknown``: nothing (only what
    the Kinect sees); ``partial``: the perimeter, the map file, and either the
    inline objects named in ``objects`` or, when ``objects`` is empty, a random
    ``fraction`` of them (drawn with the session seed).
    """

    mode: Literal["known", "partial", "unknown"] = "known"
    fraction: Fraction = 0.5
    objects: list[str] = Field(default_factory=list)


class WorldSection(_Section):
    """The static world, moving obstacles and scheduled changes."""

    size_m: tuple[PosFloat, PosFloat] | None = None
    """(width, height); default: the map file's extent, else [8, 6]."""
    resolution_m: PosFloat = 0.05
    """Cell size of the costmap and planning grid."""
    enclose: bool = True
    """Perimeter walls around [0, w] x [0, h]."""
    wall_thickness_m: PosFloat = 0.1
    wall_height_m: PosFloat = 1.0
    map: MapSpec | None = None
    walls: list[WallSpec] = Field(default_factory=list)
    boxes: list[BoxSpec] = Field(default_factory=list)
    cylinders: list[CylinderSpec] = Field(default_factory=list)
    movers: list[MoverSpec] = Field(default_factory=list)
    mover_behaviour: Literal["scripted", "reactive"] | None = None
    """Override every mover's behaviour (e.g. a sweep variant): ``reactive`` makes all
    walkers see the robot (dwells kept); ``scripted`` makes reactive walkers blind
    (dwell walkers keep their stops). ``None``: each mover's own ``behaviour``."""
    changes: list[ChangeSpec] = Field(default_factory=list)
    knowledge: KnowledgeSpec = Field(default_factory=KnowledgeSpec)

    @field_validator("knowledge", mode="before")
    @classmethod
    def _knowledge_shorthand(cls, v: Any) -> Any:
        return {"mode": v} if isinstance(v, str) else v


# --------------------------------------------------------------------------- robot

class WheelSection(_Section):
    """Wheels and encoders (defaults: Kobuki). Maps onto :class:`apfnav.robot.drive.WheelParams`."""

    radius_m: PosFloat = _WHEEL.radius_m
    separation_m: PosFloat = _WHEEL.separation_m
    ticks_per_rev: PosFloat = _WHEEL.ticks_per_rev
    max_wheel_speed_rad_s: PosFloat = _WHEEL.max_wheel_speed_rad_s
    max_wheel_accel_rad_s2: PosFloat = _WHEEL.max_wheel_accel_rad_s2
    slip_noise: NonNegFloat = 0.0
    """Relative std of per-tick wheel slip (0 = none)."""

    def params(self) -> WheelParams:
        return WheelParams(self.radius_m, self.separation_m, self.ticks_per_rev,
                           self.max_wheel_speed_rad_s, self.max_wheel_accel_rad_s2)


class KinectSection(_Section):
    """The depth camera (defaults: Kinect v1)."""

    width: Annotated[int, Field(gt=0, le=4096)] = _KINECT.width
    height: Annotated[int, Field(gt=0, le=4096)] = _KINECT.height
    rate_hz: PosFloat = _KINECT.rate_hz
    hfov_deg: Annotated[float, Field(gt=0, lt=180)] = _KINECT.hfov_deg
    vfov_deg: Annotated[float, Field(gt=0, lt=180)] = _KINECT.vfov_deg
    range_min_m: PosFloat = _KINECT_MODEL.range_min_m
    range_max_m: PosFloat = _KINECT_MODEL.range_max_m
    noise: bool = _KINECT_MODEL.noise
    """False: no lateral or axial noise (quantisation and range stay), see
    :class:`apfnav.robot.kinect.KinectModel`."""
    stride: Annotated[int, Field(ge=1, le=64)] | None = None
    """Use every ``stride``-th pixel (in u and v) when back-projecting a frame;
    default: about 160 columns whatever the resolution (4 at 640x480)."""
    enabled: bool = True
    """False: no camera (blind driving on the prior map, e.g. on real hardware)."""
    renderer: Literal["auto", "prism", "egl", "tiny", "raster"] = "auto"
    """Depth renderer of the simulated Kinect (see :mod:`apfnav.robot.sim_kinect`):
    ``auto``/``prism`` exact column ray casting; ``egl``/``tiny``/``raster`` PyBullet's
    OpenGL or CPU rasteriser (reference, slower)."""

    @property
    def effective_stride(self) -> int:
        return self.stride if self.stride is not None else max(1, self.width // 160)

    @field_validator("rate_hz")
    @classmethod
    def _rate(cls, v: float) -> float:
        check_control_rate(v, "rate_hz")
        return v

    @model_validator(mode="after")
    def _range(self) -> KinectSection:
        if self.range_min_m >= self.range_max_m:
            raise ValueError(f"range_min_m ({self.range_min_m}) must be < range_max_m "
                             f"({self.range_max_m})")
        return self


class OdometrySection(_Section):
    """Probabilistic Robotics odometry motion model noise (alpha1..alpha4)."""

    alphas: tuple[NonNegFloat, NonNegFloat, NonNegFloat, NonNegFloat] = _ODOMETRY.alphas
    heading: Literal["wheels", "gyro"] = _ODOMETRY.heading
    """``gyro``: heading from the yaw gyro, distance from the wheels (needs
    ``robot.gyro.enabled``)."""


class LidarSection(_Section):
    """Optional planar 360-degree lidar (RPLidar A1 class), see :mod:`apfnav.robot.lidar`."""

    enabled: bool = False
    range_min_m: PosFloat = _LIDAR_MODEL.range_min_m
    range_max_m: PosFloat = _LIDAR_MODEL.range_max_m
    angle_step_deg: Annotated[float, Field(gt=0, le=45)] = _LIDAR_MODEL.angle_step_deg
    rate_hz: Annotated[float, Field(gt=0, le=40)] = _LIDAR_MOUNT.rate_hz
    """Scan rate; the A1's motor gives 1-10 Hz (typically 5.5 Hz)."""
    height_m: PosFloat = _LIDAR_MOUNT.height_m
    """Height of the scan plane above the floor."""
    noise: bool = _LIDAR_MODEL.noise
    """Range noise and quantisation of :class:`apfnav.robot.lidar.LidarModel`."""

    def model(self) -> LidarModel:
        """The :class:`apfnav.robot.lidar.LidarModel` of these settings (for
        ``SimLidar(world, rate_hz=rate_hz, height_m=height_m, model=...)``)."""
        return LidarModel(range_min_m=self.range_min_m, range_max_m=self.range_max_m,
                          angle_step_deg=self.angle_step_deg, noise=self.noise)

    @model_validator(mode="after")
    def _range(self) -> LidarSection:
        if self.range_min_m >= self.range_max_m:
            raise ValueError(f"range_min_m ({self.range_min_m}) must be < range_max_m "
                             f"({self.range_max_m})")
        return self


class OdometryErrorsSection(_Section):
    """Systematic odometry errors of the simulated base (UMBmark types, Borenstein &
    Feng 1996); see :class:`apfnav.robot.odometry_errors.OdometryErrors`. Off by default; the
    values are the uncalibrated small-base defaults used when enabled."""

    enabled: bool = False
    wheel_diameter_ratio: Annotated[float, Field(gt=0.5, lt=2.0)] = (
        _ODOMETRY_ERRORS.wheel_diameter_ratio)
    """``E_d = D_R / D_L``."""
    wheelbase_ratio: Annotated[float, Field(gt=0.5, lt=2.0)] = _ODOMETRY_ERRORS.wheelbase_ratio
    """``E_b = b_actual / b_nominal``."""
    scale: Annotated[float, Field(gt=0.5, lt=2.0)] = _ODOMETRY_ERRORS.scale
    slip_turn_per_rad_s: NonNegFloat = _ODOMETRY_ERRORS.slip_turn_per_rad_s

    def errors(self) -> OdometryErrors | None:
        """:class:`apfnav.robot.odometry_errors.OdometryErrors`, or ``None`` when disabled."""
        if not self.enabled:
            return None
        return OdometryErrors(self.wheel_diameter_ratio, self.wheelbase_ratio, self.scale,
                              self.slip_turn_per_rad_s)


class GyroSection(_Section):
    """The base's yaw gyro (:mod:`apfnav.robot.gyro`; MEMS datasheet-class defaults)."""

    enabled: bool = False
    bias_deg_s: float = math.degrees(_GYRO.bias_rad_s)
    noise_density_deg_s_rthz: NonNegFloat = math.degrees(_GYRO.noise_density_rad_s_rthz)
    bias_walk_deg_s_rts: NonNegFloat = math.degrees(_GYRO.bias_walk_rad_s_rts)

    def params(self) -> GyroParams | None:
        """:class:`apfnav.robot.gyro.GyroParams`, or ``None`` when disabled."""
        if not self.enabled:
            return None
        from apfnav.robot.gyro import GyroParams
        return GyroParams(math.radians(self.bias_deg_s),
                          math.radians(self.noise_density_deg_s_rthz),
                          math.radians(self.bias_walk_deg_s_rts))


class RobotSection(_Section):
    urdf: str | None = None
    """Custom URDF (resolved relative to the config file); default: the bundled base."""
    radius_m: PosFloat = 0.18
    wheel: WheelSection = Field(default_factory=WheelSection)
    kinect: KinectSection = Field(default_factory=KinectSection)
    odometry: OdometrySection = Field(default_factory=OdometrySection)
    lidar: LidarSection = Field(default_factory=LidarSection)
    odometry_errors: OdometryErrorsSection = Field(default_factory=OdometryErrorsSection)
    gyro: GyroSection = Field(default_factory=GyroSection)


# --------------------------------------------------------------------------- driver

class SimDriverSection(_Section):
    gui: bool = False


class SerialDriverSection(_Section):
    """The serial motor base. With ``virtual_base: true`` the session starts the
    simulated base behind a pty itself (hardware-in-the-loop without hardware)."""

    port: str | None = None
    baud: Annotated[int, Field(gt=0)] = 115200
    read_timeout_s: PosFloat = 0.05
    command_timeout_s: PosFloat = 0.6
    """Device watchdog: wheels stop without a command for this long."""
    link_timeout_s: PosFloat = 1.0
    """Host side: no fresh feedback for this long (s) = link down: the session commands
    the wheels to stop."""
    reconnect_s: NonNegFloat = 5.0
    """After the link went down, wait this long (s) for it to come back (wheels stopped)
    before ending the session with ``end_reason: link_lost``."""
    lockstep: bool = True
    lockstep_reply_timeout_s: PosFloat = 5.0
    """Lockstep: the wall-clock budget of one exchange (s; retransmitting every 50 ms).
    In lockstep the link timeout is one exchange left unanswered this long, not
    ``link_timeout_s``: the device does not move until it answers (docs/protocol.md)."""
    virtual_base: bool = False


class DriverSection(_Section):
    kind: Literal["sim", "serial"] = "sim"
    sim: SimDriverSection = Field(default_factory=SimDriverSection)
    serial: SerialDriverSection = Field(default_factory=SerialDriverSection)


# --------------------------------------------------------------------------- nav

class ReplanSection(_Section):
    on_blocked: bool = True
    """Replan when a newly seen obstacle blocks the current path."""
    on_map_change: bool = True
    """Replan when the costmap's occupied set changed."""


class CostmapSection(_Section):
    """Log-odds occupancy update (Thrun et al., Probabilistic Robotics, 9.2)."""

    hit_log_odds: PosFloat = _COSTMAP.hit_log_odds
    miss_log_odds: Annotated[float, Field(lt=0)] = _COSTMAP.miss_log_odds
    occupied_log_odds: float = _COSTMAP.occupied_log_odds
    min_log_odds: float = _COSTMAP.min_log_odds
    max_log_odds: float = _COSTMAP.max_log_odds
    height_min_m: NonNegFloat = 0.05
    height_max_m: PosFloat = 1.5
    decay_half_life_s: NonNegFloat = 0.0
    """Sensed evidence halves every this many seconds (0 = never); see
    :meth:`apfnav.nav.costmap.Costmap.decay`."""
    prior_k_sigma: NonNegFloat = _COSTMAP.prior_k_sigma
    """End points within ``prior_k_sigma * pose_sigma`` (+ half a cell) of a known cell
    are the known wall seen from a drifted pose and mark nothing (issue 14)."""
    pose_sigma_m: NonNegFloat = 0.0
    """Pose standard deviation used for that test when no localizer reports one
    (an odometry drift bound, e.g. 0.1); 0 = off. See
    :meth:`apfnav.nav.costmap.Costmap.update`."""

    @model_validator(mode="after")
    def _order(self) -> CostmapSection:
        if not self.min_log_odds < self.occupied_log_odds < self.max_log_odds:
            raise ValueError("need min_log_odds < occupied_log_odds < max_log_odds")
        if self.height_min_m >= self.height_max_m:
            raise ValueError("height_min_m must be < height_max_m")
        return self


class ControllerSection(_Section):
    """Local controller and its gains (see :mod:`apfnav.nav.controller`)."""

    kind: str = "pure_pursuit"
    """A name in :data:`apfnav.nav.controller.CONTROLLERS`. ``pure_pursuit``: pure
    pursuit with a corridor-aware, bounded APF correction (no weaving in corridors,
    docs/navigation.md); ``apf``: heading from the APF forces (the paper's controller)."""
    lookahead_m: PosFloat = _CONTROLLER.lookahead_m
    k_att: PosFloat = _CONTROLLER.k_att
    k_rep: NonNegFloat = _CONTROLLER.k_rep
    influence_m: PosFloat = _CONTROLLER.influence_m
    """Repulsion range from the robot's surface (m)."""
    k_heading: PosFloat = _CONTROLLER.k_heading
    max_deviation_rad: Annotated[float, Field(gt=0, le=math.pi / 2)] = _CONTROLLER.max_deviation_rad
    turn_in_place_rad: Annotated[float, Field(gt=0, le=math.pi)] = _CONTROLLER.turn_in_place_rad
    slow_radius_m: PosFloat = _CONTROLLER.slow_radius_m
    stop_margin_m: NonNegFloat = _CONTROLLER.stop_margin_m
    """Brake to stand this far short of an obstacle straight ahead."""
    across_gain: NonNegFloat = _CONTROLLER.across_gain
    """pure_pursuit: share of the across-path repulsion that shifts the target (m per
    unit force); above ~0.05 the correction loop starts to weave."""
    max_correction_m: NonNegFloat = _CONTROLLER.max_correction_m
    """pure_pursuit: bound of that sideways shift."""
    pursuit_lookahead_m: PosFloat = _CONTROLLER.pursuit_lookahead_m
    """pure_pursuit: lookahead (``lookahead_m`` is the APF controller's)."""
    along_brake_gain: NonNegFloat = _CONTROLLER.along_brake_gain
    """pure_pursuit: how strongly the along-path repulsion (an obstacle ahead) slows."""
    correction_filter_s: NonNegFloat = _CONTROLLER.correction_filter_s
    """pure_pursuit: low-pass time constant of the shift."""
    heading_damping_s: NonNegFloat = _CONTROLLER.heading_damping_s
    """pure_pursuit: optional first-order lag on the yaw rate (0 = none)."""
    min_turn_radius_m: NonNegFloat = _CONTROLLER.min_turn_radius_m
    """pure_pursuit: arcs tighter than this radius are driven proportionally slower."""

    @field_validator("kind")
    @classmethod
    def _registered_kind(cls, v: str) -> str:
        return registered(v, CONTROLLERS, "controller")


class RecoverySection(_Section):
    """Recovery behaviours when planning fails or progress stalls (Nav2 style round
    robin, see :mod:`apfnav.nav.recovery`)."""

    enabled: bool = True
    behaviours: list[Literal["clear_costmap", "move_to_safe", "spin", "wait"]] = Field(
        default_factory=lambda: ["clear_costmap", "move_to_safe", "spin", "wait"],
        min_length=1)
    """Round-robin order: attempt k runs behaviour (k - 1) mod len."""
    max_attempts: Annotated[int, Field(ge=0)] = _RECOVERY.max_attempts
    """Attempts per goal before the session ends with ``end_reason: stuck``."""
    required_movement_m: PosFloat = _PROGRESS.required_movement_m
    """Progress checker: this much progress ..."""
    time_allowance_s: PosFloat = _PROGRESS.time_allowance_s
    """... within this long, else no progress."""
    clear_radius_m: PosFloat = _RECOVERY.clear_radius_m
    """clear_costmap: learned cells within this radius are forgotten (prior kept)."""
    safe_clearance_m: NonNegFloat = _RECOVERY.safe_clearance_m
    """move_to_safe: the target cell's clearance to the nearest obstacle."""
    safe_search_m: PosFloat = _RECOVERY.safe_search_m
    backup_distance_m: PosFloat = _RECOVERY.backup_distance_m
    """move_to_safe without a safe pose: straight back-up distance (at least)."""
    look_back_range_m: NonNegFloat = _RECOVERY.look_back_range_m
    """move_to_safe's straight back-up brings the unobserved cells ahead this far away
    (the depth sensor's minimum range, Kinect v1 0.8 m) so they can be seen; 0 = off."""
    backup_speed_m_s: PosFloat = _RECOVERY.backup_speed_m_s
    spin_angle_deg: PosFloat = math.degrees(_RECOVERY.spin_angle_rad)
    spin_rate_rad_s: PosFloat = _RECOVERY.spin_rate_rad_s
    wait_s: NonNegFloat = _RECOVERY.wait_s
    reset_after_s: NonNegFloat = _RECOVERY.reset_after_s
    """Plan and progress fine this long: attempts back to 0."""

    def params(self, max_omega_rad_s: float = 1.0) -> RecoveryParams:
        """:class:`apfnav.nav.recovery.RecoveryParams` from this section."""
        return RecoveryParams(
            behaviours=tuple(self.behaviours), max_attempts=self.max_attempts,
            clear_radius_m=self.clear_radius_m, safe_clearance_m=self.safe_clearance_m,
            safe_search_m=self.safe_search_m, backup_distance_m=self.backup_distance_m,
            look_back_range_m=self.look_back_range_m,
            backup_speed_m_s=self.backup_speed_m_s, max_omega_rad_s=max_omega_rad_s,
            spin_angle_rad=math.radians(self.spin_angle_deg),
            spin_rate_rad_s=self.spin_rate_rad_s, wait_s=self.wait_s,
            reset_after_s=self.reset_after_s, progress_grace_s=self.time_allowance_s)

    def progress_checker(self) -> ProgressChecker:
        """A fresh :class:`apfnav.nav.recovery.ProgressChecker` from this section."""
        return ProgressChecker(self.required_movement_m, self.time_allowance_s)


class NavSection(_Section):
    planner: str = "midpoint"
    """A name in :data:`apfnav.nav.registry.PLANNERS` (``midpoint``, ``astar``, ``apf``)."""
    g: PosFloat = 1.0
    gamma: NonNegFloat = 1.0
    relax: NonNegFloat = 0.0
    """Midpoint planner's clearance-vs-length trade-off (``MidpointPlanner(relax=...)``):
    0 keeps the route in the strict widest-path cluster (clearance first, near
    people); the planner's own default 0.25 gives shorter paths."""
    inflation_m: NonNegFloat | None = None
    """Obstacle inflation; default: robot.radius_m + one cell."""
    replan_rate_hz: NonNegFloat = 1.0
    """Periodic replanning (0 = only on triggers)."""
    plan_budget_ms: PosFloat = _COSTMAP_PLANNER.plan_budget_ms
    """Budget of one global plan. The midpoint planner is anytime: past the budget
    the robot takes the latest partial refinement whose first leg is free (the
    first midpoint already gives a direction) and finishes the plan on the next
    tick."""
    plan_budget_clock: Literal["work", "wall"] = _COSTMAP_PLANNER.plan_budget_clock
    """How the budget is measured: ``work`` counts threshold searches (0.5 ms each,
    deterministic: same seed, same run on any machine load); ``wall`` uses the wall
    clock (real hardware)."""
    nearest_free_cells: Annotated[int, Field(ge=0, le=200)] = _COSTMAP_PLANNER.nearest_free_cells
    """A robot or goal standing in an inflated cell plans from (to) the nearest free
    cell within this many cells (:func:`apfnav.nav.grid.nearest_free_cell`)."""
    local_nearest_free_cells: Annotated[int, Field(ge=0, le=200)] = (
        _COSTMAP_PLANNER.local_nearest_free_cells)
    """The same for the entry and exit points of a local replanning window."""
    replan: ReplanSection = Field(default_factory=ReplanSection)
    costmap: CostmapSection = Field(default_factory=CostmapSection)
    controller: ControllerSection = Field(default_factory=ControllerSection)
    recovery: RecoverySection = Field(default_factory=RecoverySection)
    goal_fallback: Literal["none", "nearest_free"] = _COSTMAP_PLANNER.goal_fallback
    """A goal inside an obstacle (or its inflation, beyond the nearest-free search):
    ``none`` reports it (reason ``goal in obstacle``); ``nearest_free`` plans to the
    nearest reachable free cell instead (:func:`apfnav.nav.grid.nearest_free_cell`)."""
    max_detour: NonNegFloat = _COSTMAP_PLANNER.max_detour
    """Without a prior map (``world.knowledge: unknown``), the global plan keeps to the
    ellipse of this many times the shortest path length (0 = off; not for ``astar``):
    the widest path through unexplored (unknown = free) space is otherwise a long
    detour (:mod:`apfnav.nav.costmap_planner`)."""
    max_speed_m_s: PosFloat = _CONTROLLER.max_speed_m_s
    max_omega_rad_s: PosFloat = _CONTROLLER.max_omega_rad_s
    max_accel_m_s2: PosFloat = _CONTROLLER.max_accel_m_s2
    max_alpha_rad_s2: PosFloat = _CONTROLLER.max_alpha_rad_s2
    goal_tolerance_m: PosFloat = _CONTROLLER.goal_tolerance_m

    @field_validator("planner")
    @classmethod
    def _registered_planner(cls, v: str) -> str:
        return registered(v, PLANNERS, "planner")


# --------------------------------------------------------------------------- tracking

class DetectorSection(_Section):
    """Detection from depth (see :class:`apfnav.tracking.detect.DetectorParams`)."""

    height_min_m: NonNegFloat = _DETECTOR.height_min_m
    """Height band kept (floor and ceiling removed), lower edge."""
    height_max_m: PosFloat = _DETECTOR.height_max_m
    static_margin_m: NonNegFloat = _DETECTOR.static_margin_m
    """Points this close to an occupied map cell are static, not movers."""
    cluster_cell_m: PosFloat = _DETECTOR.cluster_cell_m
    min_points: Annotated[int, Field(ge=1)] = _DETECTOR.min_points
    max_extent_m: PosFloat = _DETECTOR.max_extent_m
    min_radius_m: NonNegFloat = _DETECTOR.min_radius_m
    centroid_sigma_m: NonNegFloat = _DETECTOR.centroid_sigma_m
    prior_sigma_k: NonNegFloat = _DETECTOR.prior_sigma_k
    """With a static prior and the pose uncertainty: points within ``static_margin_m +
    prior_sigma_k (pose_sigma_m + range pose_sigma_rad)`` of a prior occupied cell are
    static (see :func:`apfnav.tracking.detect.detect`)."""

    pose_sigma_m: NonNegFloat = 0.05
    """Bound on the pose uncertainty (m) for the static-prior test: a detection
    within the pose uncertainty of the prior map's walls is no mover candidate."""
    pose_sigma_deg: NonNegFloat = 1.0
    """The same for the heading (deg)."""

    @model_validator(mode="after")
    def _band(self) -> DetectorSection:
        if self.height_min_m >= self.height_max_m:
            raise ValueError(f"height_min_m ({self.height_min_m}) must be < height_max_m "
                             f"({self.height_max_m})")
        return self


class TrackerSection(_Section):
    """Kalman multi-target tracker (see :class:`apfnav.tracking.tracker.TrackerParams`)."""

    process_noise_m_s2: PosFloat = _TRACKER.process_noise_m_s2
    """White-acceleration standard deviation of the constant-velocity model."""
    gate_probability: Annotated[float, Field(gt=0, lt=1)] = _TRACKER.gate_probability
    confirm_hits: Annotated[int, Field(ge=1)] = _TRACKER.confirm_hits
    """M: hits before a tentative track is confirmed."""
    tentative_max_misses: Annotated[int, Field(ge=1)] = _TRACKER.tentative_max_misses
    delete_misses: Annotated[int, Field(ge=1)] = _TRACKER.delete_misses
    """K: consecutive misses that delete a confirmed track."""
    max_cov_trace_m2: PosFloat = _TRACKER.max_cov_trace_m2
    """Delete a track when the trace of its position covariance exceeds this."""
    init_speed_sigma_m_s: PosFloat = _TRACKER.init_speed_sigma_m_s
    reacquire_dist_m: NonNegFloat = _TRACKER.reacquire_dist_m
    coast_process_noise_m_s2: PosFloat = _TRACKER.coast_process_noise_m_s2
    """White-acceleration standard deviation while a confirmed track coasts unseen
    (must be >= process_noise_m_s2): its uncertainty grows instead of a confident line.
    Default: no inflation (1.0 is the physical value; see docs/tracking.md, Coasting)."""
    motion_window_s: PosFloat = _TRACKER.motion_window_s
    """Motion test: window T over which a track must move to count as a mover."""
    min_displacement_m: NonNegFloat = _TRACKER.min_displacement_m
    """Motion test: displacement over T a mover must exceed."""
    motion_sigma_k: NonNegFloat = _TRACKER.motion_sigma_k
    """Motion test: the displacement must also exceed k standard deviations of the noise."""
    min_speed_m_s: NonNegFloat = _TRACKER.min_speed_m_s
    """Motion test: a mover's filtered speed must also exceed this."""

    @model_validator(mode="after")
    def _coast(self) -> TrackerSection:
        if self.coast_process_noise_m_s2 < self.process_noise_m_s2:
            raise ValueError(f"coast_process_noise_m_s2 ({self.coast_process_noise_m_s2}) must "
                             f"be >= process_noise_m_s2 ({self.process_noise_m_s2})")
        return self


class PredictionSection(_Section):
    """Motion prediction (see :mod:`apfnav.tracking.predictors`): the Markov chain
    (:class:`apfnav.tracking.markov.MarkovPredictor`), its constant-velocity peer, or none."""

    model: str = "markov"
    """A name in :data:`apfnav.tracking.predictors.PREDICTORS`: ``markov`` (learned
    chains), ``cv`` (constant velocity, Gaussian), ``none``."""
    cell_m: PosFloat = _MARKOV.cell_m
    step_s: PosFloat = _MARKOV.step_s
    horizon_s: PosFloat = 4.0
    collision_probability: Annotated[float, Field(gt=0, le=1)] = 0.3
    """Collision probability that counts as a predicted collision."""
    smoothing: NonNegFloat = _MARKOV.smoothing
    """Dirichlet pseudo-count per 3x3 stencil neighbour."""
    prior_strength: NonNegFloat = _MARKOV.prior_strength
    """Pseudo-counts of the Kalman-velocity prior."""
    global_weight: NonNegFloat = _MARKOV.global_weight
    """Weight of the all-movers chain mixed into each track's."""
    max_speed_m_s: PosFloat = _MARKOV.max_speed_m_s
    """Fastest mover represented; needs cell_m / step_s >= max_speed_m_s."""
    window_quantile: Annotated[float, Field(gt=0, le=0.5)] = _MARKOV.window_quantile
    """Conflict window (t_in, t_out): quantile q of first entry and 1 - q of leaving."""
    window_extra_s: NonNegFloat = _MARKOV.window_extra_s
    """The conflict window looks this far past horizon_s."""
    cv_process_noise_m_s2: PosFloat = _CV.cv_process_noise_m_s2
    """``model: cv``: white-acceleration standard deviation of the prediction."""

    @field_validator("model")
    @classmethod
    def _registered_model(cls, v: str) -> str:
        return registered(v, PREDICTORS, "prediction model")

    @model_validator(mode="after")
    def _steps(self) -> PredictionSection:
        if self.step_s > self.horizon_s:
            raise ValueError(f"step_s ({self.step_s}) must be <= horizon_s ({self.horizon_s})")
        if self.cell_m / self.step_s < self.max_speed_m_s - 1e-12:
            raise ValueError(f"cell_m / step_s = {self.cell_m / self.step_s:g} m/s must be >= "
                             f"max_speed_m_s ({self.max_speed_m_s}): a mover may move at most "
                             "one cell per step")
        return self


class TrackingSection(_Section):
    enabled: bool = True
    detector: DetectorSection = Field(default_factory=DetectorSection)
    tracker: TrackerSection = Field(default_factory=TrackerSection)
    prediction: PredictionSection = Field(default_factory=PredictionSection)


# --------------------------------------------------------------------------- avoidance

class LocalReplanSection(_Section):
    """Sub-map window around a predicted collision point (see :mod:`apfnav.nav.avoidance`)."""

    enabled: bool = _LOCAL_REPLAN.enabled
    along_factor: PosFloat = _LOCAL_REPLAN.along_factor
    """Window half-length along the mover's motion, in (mover + robot) diameters."""
    across_factor: PosFloat = _LOCAL_REPLAN.across_factor
    """Window half-width across the motion, in (mover + robot) diameters."""
    min_half_m: PosFloat = _LOCAL_REPLAN.min_half_m
    max_half_m: PosFloat = _LOCAL_REPLAN.max_half_m

    @model_validator(mode="after")
    def _order(self) -> LocalReplanSection:
        if self.min_half_m > self.max_half_m:
            raise ValueError("min_half_m must be <= max_half_m")
        return self


class AvoidanceSection(_Section):
    enabled: bool = True
    lead_time_s: PosFloat = _AVOIDANCE.lead_time_s
    speed_scale_min: Annotated[float, Field(ge=0, le=1)] = _AVOIDANCE.speed_scale_min
    speed_scale_max: Annotated[float, Field(ge=1)] = _AVOIDANCE.speed_scale_max
    clearance_m: NonNegFloat = _AVOIDANCE.clearance_m
    """Extra margin added to robot + mover radius for the occupancy window."""
    local_replan: LocalReplanSection = Field(default_factory=LocalReplanSection)


# --------------------------------------------------------------------------- safety

class SafetyMemorySection(_Section):
    """Short point memory for the Kinect's blind range (see
    :class:`apfnav.nav.safety.RecentPoints`)."""

    enabled: bool = True
    memory_s: NonNegFloat = _RECENT_POINTS.memory_s
    """Points are kept this long after they were last seen."""
    blind_memory_s: NonNegFloat = _RECENT_POINTS.blind_memory_s
    """... and this long while in view but closer than the Kinect's range_min (a box
    right in front; a person who left the blind range can hold a stop this long)."""
    cell_m: PosFloat = _RECENT_POINTS.cell_m
    see_through_tol_m: NonNegFloat = _RECENT_POINTS.see_through_tol_m
    """A remembered point this far short of a newer frame's return is dropped."""
    keep_within_m: PosFloat = _RECENT_POINTS.keep_within_m
    """Forget points farther than this from the sensor."""
    bin_deg: Annotated[float, Field(gt=0, le=10)] = math.degrees(_RECENT_POINTS.bin_rad)
    """Bearing bin of the see-through test."""


class SafetySection(_Section):
    """Collision monitor, last in the command chain (see :mod:`apfnav.nav.safety`)."""

    enabled: bool = True
    footprint_radius_m: PosFloat | None = None
    """Round footprint; default ``robot.radius_m``."""
    stop_margin_m: NonNegFloat = _SAFETY.stop_margin_m
    """Stop zone: footprint + this, stretched by the braking length ahead."""
    slowdown_margin_m: NonNegFloat = _SAFETY.slowdown_margin_m
    slowdown_ratio: Fraction = _SAFETY.slowdown_ratio
    min_points: Annotated[int, Field(ge=1)] = _SAFETY.min_points
    time_before_collision_s: NonNegFloat = _SAFETY.time_before_collision_s
    """Approach bound on the time to collision (0 = approach off)."""
    simulation_step_s: PosFloat = _SAFETY.simulation_step_s
    max_decel_m_s2: PosFloat | None = None
    """Braking deceleration; default ``nav.max_accel_m_s2``."""
    reaction_s: NonNegFloat | None = None
    """Command delay; default one control period ``1 / session.control_rate_hz``."""
    stop_enabled: bool = _SAFETY.stop_enabled
    slowdown_enabled: bool = _SAFETY.slowdown_enabled
    memory: SafetyMemorySection = Field(default_factory=SafetyMemorySection)

    @model_validator(mode="after")
    def _order(self) -> SafetySection:
        if self.slowdown_margin_m < self.stop_margin_m:
            raise ValueError(f"slowdown_margin_m ({self.slowdown_margin_m}) must be >= "
                             f"stop_margin_m ({self.stop_margin_m})")
        if 0 < self.time_before_collision_s < self.simulation_step_s:
            raise ValueError(f"simulation_step_s ({self.simulation_step_s}) must be <= "
                             f"time_before_collision_s ({self.time_before_collision_s})")
        return self


# --------------------------------------------------------------------------- anticipation

class LaneSection(_Section):
    """Learned walker lanes crossing the path unseen (see :mod:`apfnav.nav.anticipation`)."""

    enabled: bool = True
    threshold: Fraction = _LANE.threshold
    """Normalised flow at or above which a cell is a lane cell."""
    margin_m: NonNegFloat = _LANE.margin_m
    """Extra margin kept before an unseen lane crossing."""


class FlankSection(_Section):
    """Flank looks: turn the camera to open unseen floor from which a walker could
    reach the path ahead (see :mod:`apfnav.nav.flank`). Off by default: over the
    encounter library they cut collisions a little but cost success (turns, time,
    odometry drift); docs/benchmarks.md "Session 4"."""

    enabled: bool = False
    reach_m: PosFloat = _FLANK.reach_m
    """Unseen floor within this geodesic distance of the path's swept disc is a hazard."""
    ahead_m: PosFloat = _FLANK.ahead_m
    """How far along the path the disc is swept."""
    deep_m: NonNegFloat = _FLANK.deep_m
    """Only unseen space at least this deep (room for a walker)."""
    open_m: NonNegFloat = _FLANK.open_m
    """Only open floor at least this far from mapped obstacles (nearer is the door looks')."""
    fresh_s: NonNegFloat = _FLANK.fresh_s
    """A looked-at point counts as seen this long ..."""
    fresh_radius_m: NonNegFloat = _FLANK.fresh_radius_m
    """... for hazards within this radius of it."""
    min_interval_s: NonNegFloat = _FLANK.min_interval_s
    min_travel_m: NonNegFloat = _FLANK.min_travel_m
    """Travel between two flank looks."""
    drive_m_s: NonNegFloat = _FLANK.drive_m_s
    """Speed kept along the heading during a flank look (0: stop and turn)."""
    aim: Literal["cover", "edge"] = _FLANK.aim
    """``cover``: turn to the bearing whose view holds most near hazard; ``edge``: the
    smallest turn that brings the nearest hazard ``edge_in_deg`` inside the view."""
    edge_in_deg: Annotated[float, Field(ge=0, le=28)] = _FLANK.edge_in_deg


class LookSection(_Section):
    """Look before crossing: turn the camera to unseen space near the path ahead
    (see :mod:`apfnav.nav.looking`)."""

    enabled: bool = True
    reach_m: PosFloat = _LOOK.reach_m
    """Unseen space this close to the path's swept disc is a hazard."""
    ahead_m: PosFloat = _LOOK.ahead_m
    """How far along the path hazards are looked for."""
    omega_rad_s: PosFloat = _LOOK.omega_rad_s
    """Turn rate of a look."""
    hold_s: NonNegFloat = _LOOK.hold_s
    """Hold still once aligned, so a depth frame sees the target."""
    max_look_s: PosFloat = _LOOK.max_look_s
    fresh_s: NonNegFloat = _LOOK.fresh_s
    """A looked-at point counts as seen this long ..."""
    fresh_radius_m: NonNegFloat = _LOOK.fresh_radius_m
    """... for hazards within this radius of it."""
    min_interval_s: NonNegFloat = _LOOK.min_interval_s
    occluded_only: bool = _LOOK.occluded_only
    """Openings only: a hazard needs unseen space hidden from the path behind a mapped
    obstacle (a door jamb, wall end, corner, furniture); unseen floor in plain line of
    sight draws no look."""
    opening_m: NonNegFloat = _LOOK.opening_m
    """... or within this distance, through unseen space, of space so hidden (the mouth
    in front of it)."""
    pass_radius_m: NonNegFloat = _LOOK.pass_radius_m
    """A looked-at point stays looked at until the robot has been this far from it (the
    pass is over), for up to ``pass_s``; 0: ``fresh_s`` alone."""
    pass_s: NonNegFloat = _LOOK.pass_s
    pair_s: NonNegFloat = _LOOK.pair_s
    """A new target this soon after a look (the other side) is looked at in the same
    stop, without the interval and travel gates; 0: off."""
    lane_hold: bool = _LOOK.lane_hold
    """No look while the robot stands in a learned walker lane (flow at or above
    ``anticipation.lane.threshold`` within robot + walker radius): it drives on and
    looks from outside the lane."""


class FollowSection(_Section):
    """Following a walker ahead: keep it far enough back to stay in the depth camera's
    range (see :mod:`apfnav.nav.following`). Off by default: over the encounter library
    it changed no rate, and it made the demo 9 s slower (docs/benchmarks.md,
    Encounters, Session 6)."""

    enabled: bool = False
    distance_m: PosFloat | None = None
    """Centre distance kept to a walker ahead; default the Kinect's ``range_min_m`` +
    ``anticipation.walker_radius_m`` + 0.1 (its near side stays measured)."""
    gain_1_s: PosFloat = _FOLLOW.gain_1_s
    """Speed allowed per metre beyond ``distance_m`` (1/s)."""
    reach_m: NonNegFloat = _FOLLOW.reach_m
    """Walkers farther than ``distance_m + reach_m`` are ignored."""
    corridor_margin_m: NonNegFloat = _FOLLOW.corridor_margin_m
    """Added to robot + walker radius: the half-width of the corridor ahead."""
    min_speed_m_s: NonNegFloat = _FOLLOW.min_speed_m_s
    """Slower tracks are left to the map (planned around)."""


class AnticipationSection(_Section):
    """Occlusion-aware speed: stop before any cell an unseen walker could occupy
    (see :mod:`apfnav.nav.anticipation` and :mod:`apfnav.nav.visibility`)."""

    enabled: bool = True
    walker_speed_m_s: PosFloat = _ANTICIPATION.walker_speed_m_s
    """Top human speed at which unseen space spreads."""
    walker_radius_m: NonNegFloat = _ANTICIPATION.walker_radius_m
    decel_m_s2: PosFloat | None = None
    """Braking deceleration; default ``nav.max_accel_m_s2``."""
    reaction_s: NonNegFloat = _ANTICIPATION.reaction_s
    margin_m: NonNegFloat = _ANTICIPATION.margin_m
    ignore_radius_m: NonNegFloat | None = None
    """Phantoms this close to the robot are ignored; default robot + walker radius + 0.15."""
    lookahead_m: PosFloat = 3.0
    """Length of the path ahead checked each tick."""
    blind_rays_clear: bool = True
    """A depth column with a return also clears its blind range (the ray crossed it)."""
    lane: LaneSection = Field(default_factory=LaneSection)
    behind_m: NonNegFloat | None = _ANTICIPATION.behind_m
    """Unseen space this far behind the robot (along its path) does not spread:
    walkers from behind overtake a robot they see. ``null``: it spreads everywhere."""
    look_unseen_s: NonNegFloat = _ANTICIPATION.look_unseen_s
    """Looks only go to unseen space not observed for at least this long."""
    walker_fit: bool = _ANTICIPATION.walker_fit
    """Unseen walkers are centres at least a walker radius from static obstacles: unseen
    space neither hugs walls nor leaks through gaps narrower than a walker."""
    look: LookSection = Field(default_factory=LookSection)
    flank: FlankSection = Field(default_factory=FlankSection)
    follow: FollowSection = Field(default_factory=FollowSection)


# --------------------------------------------------------------------------- session

class PoseSpec(_Section):
    xy_m: XY = (1.0, 1.0)
    yaw_rad: float = 0.0


class SessionSection(_Section):
    start: PoseSpec = Field(default_factory=PoseSpec)
    goal_xy_m: XY | None = None
    """Single goal; default [w - 1, h - 1] when no ``goals_xy_m`` either."""
    goals_xy_m: list[XY] = Field(default_factory=list)
    """Goals visited in order (instead of ``goal_xy_m``)."""
    timeout_s: PosFloat = 60.0
    control_rate_hz: PosFloat = 30.0
    seed: Annotated[int, Field(ge=0)] = 0
    stop_on_collision: bool = False
    """End the session at the first collision (it counts as failed either way)."""

    def goal_list(self) -> list[tuple[float, float]]:
        """The goals in order. The default goal is filled in at validation."""
        if self.goals_xy_m:
            return list(self.goals_xy_m)
        if self.goal_xy_m is None:
            raise ValueError("session has no goal (set session.goal_xy_m)")
        return [self.goal_xy_m]

    @field_validator("control_rate_hz")
    @classmethod
    def _rate(cls, v: float) -> float:
        check_control_rate(v, "control_rate_hz")
        return v

    @model_validator(mode="after")
    def _one_goal_form(self) -> SessionSection:
        if self.goal_xy_m is not None and self.goals_xy_m:
            raise ValueError("give goal_xy_m or goals_xy_m, not both")
        return self


class OutputSection(_Section):
    dir: str | None = None
    """Output directory (relative to the working directory); default: the CLI's
    ``--out``, else ``runs/<config file name>``."""
    plot: bool = True
    gif: bool = False
    gif_fps: Annotated[int, Field(gt=0, le=60)] = 10
    log: bool = True
    progress: bool = True
    mcap: Literal[False, True, "failed"] = False
    """Write ``DIR/session.mcap`` (Foxglove schemas, simulated time; needs
    ``apfnav[viz]``); ``failed``: keep it only when the session failed."""
    mcap_points_rate_hz: Annotated[float, Field(ge=0, le=1000)] = 5.0
    """Depth point clouds per second in the recording (0: none)."""
    mcap_points_max: Annotated[int, Field(ge=0)] = 2000
    """Points per recorded cloud at most (evenly decimated)."""
    mcap_costmap_rate_hz: Annotated[float, Field(gt=0, le=1000)] = 1.0
    """``/costmap`` grids per second at most (only when the costmap changed)."""
    mcap_predictions_rate_hz: Annotated[float, Field(gt=0, le=1000)] = 10.0
    """``/predictions`` (the predictor's forecast of the moving tracks) per second at most,
    on frames with ``/tracks``; the forecast costs a chain prediction per track."""


# --------------------------------------------------------------------------- localization

class AmclSection(_Section):
    """The particle filter (:class:`apfnav.localization.AmclParams`): Nav2 ``amcl``
    names and defaults, plus the scan-from-depth settings and the initial pose."""

    min_particles: Annotated[int, Field(ge=1, le=100000)] = _AMCL.min_particles
    max_particles: Annotated[int, Field(ge=1, le=100000)] = _AMCL.max_particles
    pf_err: Annotated[float, Field(gt=0, lt=1)] = _AMCL.pf_err
    pf_z: PosFloat = _AMCL.pf_z
    alpha1: NonNegFloat = _AMCL.alpha1
    alpha2: NonNegFloat = _AMCL.alpha2
    alpha3: NonNegFloat = _AMCL.alpha3
    alpha4: NonNegFloat = _AMCL.alpha4
    alpha5: NonNegFloat = _AMCL.alpha5
    robot_model_type: Literal["differential", "omnidirectional"] = _AMCL.robot_model_type
    z_hit: Fraction = _AMCL.z_hit
    z_rand: Fraction = _AMCL.z_rand
    sigma_hit: PosFloat = _AMCL.sigma_hit
    laser_likelihood_max_dist: PosFloat = _AMCL.laser_likelihood_max_dist
    max_beams: Annotated[int, Field(ge=2, le=4096)] = _AMCL.max_beams
    laser_min_range: float = _AMCL.laser_min_range
    laser_max_range: float = _AMCL.laser_max_range
    update_min_d: NonNegFloat = _AMCL.update_min_d
    update_min_a: NonNegFloat = _AMCL.update_min_a
    resample_interval: Annotated[int, Field(ge=1)] = _AMCL.resample_interval
    recovery_alpha_slow: Fraction = _AMCL.recovery_alpha_slow
    recovery_alpha_fast: Fraction = _AMCL.recovery_alpha_fast
    lost_beam_fit: Fraction = _AMCL.lost_beam_fit
    """Not in Nav2: restart with global localization when fewer than this share of the
    beams fit the map for ``lost_updates`` updates (0 = off)."""
    lost_updates: Annotated[int, Field(ge=1)] = _AMCL.lost_updates
    fit_distance_m: PosFloat = _AMCL.fit_distance_m
    lost_likelihood_ratio: Annotated[float, Field(ge=0, lt=1)] = _AMCL.lost_likelihood_ratio
    """Not in Nav2: lost when the short-term average of the expected per-beam
    likelihood falls below this share of its long-term average for ``lost_updates``
    updates (0 = off; :mod:`apfnav.localization.divergence`)."""
    lost_alpha_slow: Annotated[float, Field(gt=0, le=1)] = _AMCL.lost_alpha_slow
    lost_alpha_fast: Annotated[float, Field(gt=0, le=1)] = _AMCL.lost_alpha_fast
    scan_height: Annotated[int, Field(ge=1, le=480)] = 10
    """depthimage_to_laserscan: image rows per column (TurtleBot: 10)."""
    scan_range_min_m: PosFloat = 0.45
    """depthimage_to_laserscan ``range_min`` (the Kinect's own 0.8 m limit still holds)."""
    initial_cov_xx: NonNegFloat = 0.25
    initial_cov_yy: NonNegFloat = 0.25
    initial_cov_aa: NonNegFloat = (math.pi / 12.0) ** 2
    """Initial pose covariance (m^2, m^2, rad^2; ROS amcl defaults)."""
    initial_error_xy_m: tuple[float, float] = (0.0, 0.0)
    initial_error_deg: float = 0.0
    """The filter starts at the true start pose plus this error (a wrong initial pose)."""
    global_localization: bool = False
    """Start from a uniform prior over the free space instead of the start pose."""
    mover_margin_m: NonNegFloat = 0.15
    """Beams ending within a tracked mover's radius plus this are left out."""

    @model_validator(mode="after")
    def _particles(self) -> AmclSection:
        if self.min_particles > self.max_particles:
            raise ValueError(f"min_particles ({self.min_particles}) must be <= "
                             f"max_particles ({self.max_particles})")
        if not self.lost_alpha_slow < self.lost_alpha_fast:
            raise ValueError(f"lost_alpha_slow ({self.lost_alpha_slow}) must be < "
                             f"lost_alpha_fast ({self.lost_alpha_fast})")
        return self

    def params(self) -> AmclParams:
        """:class:`apfnav.localization.AmclParams` of these settings."""
        from dataclasses import fields

        from apfnav.localization import AmclParams
        return AmclParams(**{f.name: getattr(self, f.name) for f in fields(AmclParams)})


class KidnapSection(_Section):
    """Teleport the robot (in the simulated world) at ``at_s``: odometry does not see it."""

    at_s: PosFloat | None = None
    xy_m: tuple[float, float] = (1.0, 1.0)
    yaw_deg: float = 0.0


class RelocalizeSection(_Section):
    """The "lost" behaviour: when the filter declares itself lost (``amcl.lost_*``) the
    robot stops, turns on the spot while the global search runs, and resumes once the
    filter has converged (docs/localization.md)."""

    enabled: bool = True
    omega_rad_s: PosFloat = 0.5
    """Turn rate on the spot (rad/s)."""
    min_turn_rad: NonNegFloat = 2.0 * math.pi
    """Turn at least this far (rad) before accepting a convergence (see all around)."""
    converged_updates: Annotated[int, Field(ge=1)] = 3
    """Filter updates in a row that must be converged."""
    min_cluster_weight: Annotated[float, Field(gt=0, le=1)] = 0.9
    """...with the heaviest particle cluster holding at least this share of the weight."""
    timeout_s: PosFloat = 60.0
    """Give up turning after this long and drive on the filter's best estimate."""


class LocalizationSection(_Section):
    """Where the robot's pose comes from (docs/localization.md).

    ``odometry``: dead reckoning only (the default for now: it keeps every bundled
    scenario's results); ``amcl``: the particle filter on the Kinect's scan against
    the prior map; ``auto``: ``amcl`` where a prior map exists, else ``odometry``."""

    kind: Literal["odometry", "amcl", "auto"] = "odometry"
    amcl: AmclSection = Field(default_factory=AmclSection)
    kidnap: KidnapSection = Field(default_factory=KidnapSection)
    relocalize: RelocalizeSection = Field(default_factory=RelocalizeSection)


# --------------------------------------------------------------------------- root

class ExperimentConfig(_Section):
    """A whole experiment. Build with :func:`load_config` (or ``ExperimentConfig()``
    for all defaults, ``ExperimentConfig.model_validate(dict)`` for a mapping)."""

    name: str | None = None
    description: str | None = None
    world: WorldSection = Field(default_factory=WorldSection)
    robot: RobotSection = Field(default_factory=RobotSection)
    driver: DriverSection = Field(default_factory=DriverSection)
    nav: NavSection = Field(default_factory=NavSection)
    tracking: TrackingSection = Field(default_factory=TrackingSection)
    avoidance: AvoidanceSection = Field(default_factory=AvoidanceSection)
    safety: SafetySection = Field(default_factory=SafetySection)
    anticipation: AnticipationSection = Field(default_factory=AnticipationSection)
    session: SessionSection = Field(default_factory=SessionSection)
    output: OutputSection = Field(default_factory=OutputSection)
    localization: LocalizationSection = Field(default_factory=LocalizationSection)

    _source_path: Path | None = PrivateAttr(default=None)
    _map_cache: Any = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _default_goal(self) -> ExperimentConfig:
        # [w - 1, h - 1]; with a map file and no size_m this waits for the map
        # (filled by validate_data once the file path is resolved)
        if (self.session.goal_xy_m is None and not self.session.goals_xy_m
                and (self.world.map is None or self.world.size_m is not None)):
            w, h = self.size_m
            self.session.goal_xy_m = (w - 1.0, h - 1.0)
        return self

    # ---- derived values
    @property
    def source_path(self) -> Path | None:
        """The YAML file this config was loaded from (``None`` if built in code)."""
        return self._source_path

    @property
    def size_m(self) -> tuple[float, float]:
        """World (width, height) in m, resolved from the map file when not given."""
        if self.world.size_m is not None:
            return self.world.size_m
        grid = self.map_grid()
        if grid is not None:
            w, h = grid.size_m
            return grid.origin_m[0] + w, grid.origin_m[1] + h
        return 8.0, 6.0

    @property
    def goals(self) -> list[tuple[float, float]]:
        """The goal sequence (at least one): ``goals_xy_m``, ``goal_xy_m``, or [w - 1, h - 1]."""
        if self.session.goals_xy_m or self.session.goal_xy_m is not None:
            return self.session.goal_list()
        w, h = self.size_m
        return [(w - 1.0, h - 1.0)]

    @property
    def inflation_m(self) -> float:
        """Planner inflation radius: ``nav.inflation_m`` or robot radius + one cell."""
        if self.nav.inflation_m is not None:
            return self.nav.inflation_m
        return self.robot.radius_m + self.world.resolution_m

    def rng(self) -> np.random.Generator:
        """A fresh generator from ``session.seed`` (pass it down; never the global RNG)."""
        return np.random.default_rng(self.session.seed)

    def resolve_path(self, path: str) -> Path:
        """A path from the config, relative to the config file's directory."""
        p = Path(path).expanduser()
        if not p.is_absolute() and self._source_path is not None:
            p = self._source_path.parent / p
        return p

    def map_grid(self):
        """The map file as a :class:`apfnav.nav.grid.GridMap` (loaded once), or ``None``."""
        if self.world.map is None:
            return None
        if self._map_cache is None:
            from apfnav.config_world import load_map_grid
            self._map_cache = load_map_grid(self)
        return self._map_cache

    def world_spec(self) -> dict[str, Any]:
        """The plain mapping :class:`apfnav.robot.sim_world.SimWorld` takes (m, rad).

        Keys: ``walls``, ``boxes``, ``cylinders``, ``occupancy`` (or ``None``),
        ``movers``, ``robot_start``. The initial static world only; apply
        :meth:`scheduled_changes` during the run.
        """
        from apfnav.config_world import world_spec
        return world_spec(self)

    def scheduled_changes(self) -> list[dict[str, Any]]:
        """Changes sorted by time: ``{at_s, action: 'add'|'remove', kind:
        'wall'|'box'|'cylinder', spec: {...world_spec item...}, index, name}``, walls
        also with ``box``: the equivalent box (``SimWorld.add_box(**box)``).
        For ``remove``, ``index`` is the object's position in :meth:`world_spec`'s
        list of that kind (enclosure walls come first among ``walls``)."""
        from apfnav.config_world import scheduled_changes
        return scheduled_changes(self)

    def static_grid(self, t_s: float | None = None, resolution_m: float | None = None):
        """Rasterise the static world (as of time ``t_s``; ``None`` = initial) to a
        :class:`apfnav.nav.grid.GridMap` covering [0, w] x [0, h] at ``world.resolution_m``."""
        from apfnav.config_world import static_grid
        return static_grid(self, t_s=t_s, resolution_m=resolution_m)

    def known_grid(self, rng: np.random.Generator | None = None):
        """The static map the robot knows in advance (``world.knowledge``)."""
        from apfnav.config_world import known_grid
        return known_grid(self, rng if rng is not None else self.rng())

    def sensor_settings(self) -> dict[str, dict[str, Any]]:
        """The enabled sensors: registry name (:data:`apfnav.robot.sensors.SENSORS`) ->
        the keyword settings of its factory, read from the section ``robot.<name>``
        (for ``make_sensor(name, world, **settings)``)."""
        from apfnav.robot.sensors import SENSORS
        out: dict[str, dict[str, Any]] = {}
        for name, factory in SENSORS.items():
            section = getattr(self.robot, name)
            if section.enabled:
                accepted = inspect.signature(factory).parameters
                out[name] = {k: getattr(section, k) for k in type(section).model_fields
                             if k in accepted}
        return out

    # ---- parameters of the nav pieces (nav/ knows nothing of this config)
    def controller_params(self) -> ControllerParams:
        """:class:`apfnav.nav.controller.ControllerParams` from ``nav`` and ``robot.radius_m``."""
        n, c = self.nav, self.nav.controller
        return ControllerParams(
            max_speed_m_s=n.max_speed_m_s, max_omega_rad_s=n.max_omega_rad_s,
            max_accel_m_s2=n.max_accel_m_s2, max_alpha_rad_s2=n.max_alpha_rad_s2,
            lookahead_m=c.lookahead_m, k_att=c.k_att, k_rep=c.k_rep,
            influence_m=c.influence_m, k_heading=c.k_heading,
            max_deviation_rad=c.max_deviation_rad, turn_in_place_rad=c.turn_in_place_rad,
            goal_tolerance_m=n.goal_tolerance_m, slow_radius_m=c.slow_radius_m,
            robot_radius_m=self.robot.radius_m, stop_margin_m=c.stop_margin_m,
            across_gain=c.across_gain, max_correction_m=c.max_correction_m,
            correction_filter_s=c.correction_filter_s, heading_damping_s=c.heading_damping_s,
            min_turn_radius_m=c.min_turn_radius_m, pursuit_lookahead_m=c.pursuit_lookahead_m,
            along_brake_gain=c.along_brake_gain)

    def planner_kwargs(self) -> dict[str, Any]:
        """Keyword parameters of the planner named by ``nav.planner``
        (:func:`apfnav.nav.registry.make_planner`)."""
        if self.nav.planner == "midpoint":
            return {"g": self.nav.g, "gamma": self.nav.gamma, "relax": self.nav.relax}
        return {}

    def costmap_planner_params(self) -> CostmapPlannerParams:
        """:class:`apfnav.nav.costmap_planner.CostmapPlannerParams` from ``nav``
        (inflation default ``robot.radius_m`` + one cell)."""
        n = self.nav
        return CostmapPlannerParams(inflation_m=self.inflation_m,
                                    plan_budget_ms=n.plan_budget_ms,
                                    plan_budget_clock=n.plan_budget_clock,
                                    nearest_free_cells=n.nearest_free_cells,
                                    local_nearest_free_cells=n.local_nearest_free_cells,
                                    goal_fallback=n.goal_fallback,
                                    max_detour=n.max_detour)

    def avoidance_params(self) -> AvoidanceParams:
        """:class:`apfnav.nav.avoidance.AvoidanceParams` from ``avoidance``, ``robot.radius_m``."""
        a, w = self.avoidance, self.avoidance.local_replan
        return AvoidanceParams(
            lead_time_s=a.lead_time_s, speed_scale_min=a.speed_scale_min,
            speed_scale_max=a.speed_scale_max, robot_radius_m=self.robot.radius_m,
            clearance_m=a.clearance_m, local_replan=LocalReplanParams(
                enabled=w.enabled, along_factor=w.along_factor, across_factor=w.across_factor,
                min_half_m=w.min_half_m, max_half_m=w.max_half_m))

    def safety_params(self) -> SafetyParams:
        """:class:`apfnav.nav.safety.SafetyParams` from ``safety`` (footprint default
        ``robot.radius_m``, deceleration ``nav.max_accel_m_s2``, reaction one control period)."""
        from apfnav.nav.safety import SafetyParams
        s = self.safety
        return SafetyParams(
            footprint_radius_m=(s.footprint_radius_m if s.footprint_radius_m is not None
                                else self.robot.radius_m),
            stop_margin_m=s.stop_margin_m, slowdown_margin_m=s.slowdown_margin_m,
            slowdown_ratio=s.slowdown_ratio, min_points=s.min_points,
            time_before_collision_s=s.time_before_collision_s,
            simulation_step_s=s.simulation_step_s,
            max_decel_m_s2=(s.max_decel_m_s2 if s.max_decel_m_s2 is not None
                            else self.nav.max_accel_m_s2),
            reaction_s=(s.reaction_s if s.reaction_s is not None
                        else 1.0 / self.session.control_rate_hz),
            stop_enabled=s.stop_enabled, slowdown_enabled=s.slowdown_enabled)

    def make_recent_points(self) -> RecentPoints:
        """A :class:`apfnav.nav.safety.RecentPoints` from ``safety.memory`` and the Kinect."""
        from apfnav.nav.safety import RecentPoints
        m, k = self.safety.memory, self.robot.kinect
        return RecentPoints(memory_s=m.memory_s, blind_memory_s=m.blind_memory_s,
                            cell_m=m.cell_m, range_min_m=k.range_min_m,
                            range_max_m=k.range_max_m, hfov_rad=math.radians(k.hfov_deg),
                            bin_rad=math.radians(m.bin_deg),
                            see_through_tol_m=m.see_through_tol_m,
                            keep_within_m=m.keep_within_m)

    def anticipation_params(self) -> AnticipationParams:
        """:class:`apfnav.nav.anticipation.AnticipationParams` from ``anticipation``
        (deceleration default ``nav.max_accel_m_s2``)."""
        from apfnav.nav.anticipation import AnticipationParams, LaneParams
        a = self.anticipation
        return AnticipationParams(
            walker_speed_m_s=a.walker_speed_m_s, walker_radius_m=a.walker_radius_m,
            decel_m_s2=a.decel_m_s2 if a.decel_m_s2 is not None else self.nav.max_accel_m_s2,
            reaction_s=a.reaction_s, margin_m=a.margin_m, ignore_radius_m=a.ignore_radius_m,
            lane=LaneParams(threshold=a.lane.threshold, margin_m=a.lane.margin_m),
            behind_m=a.behind_m if a.behind_m is not None else 0.0,
            walker_fit=a.walker_fit, look_unseen_s=a.look_unseen_s)

    def look_params(self) -> LookParams | None:
        """:class:`apfnav.nav.looking.LookParams` from ``anticipation.look`` (``None`` when
        off)."""
        from apfnav.nav.looking import LookParams
        lk = self.anticipation.look
        if not (self.anticipation.enabled and lk.enabled):
            return None
        return LookParams(reach_m=lk.reach_m, ahead_m=lk.ahead_m,
                          omega_rad_s=min(lk.omega_rad_s, self.nav.max_omega_rad_s),
                          hold_s=lk.hold_s, max_look_s=lk.max_look_s, fresh_s=lk.fresh_s,
                          fresh_radius_m=lk.fresh_radius_m, min_interval_s=lk.min_interval_s,
                          occluded_only=lk.occluded_only, opening_m=lk.opening_m,
                          pass_radius_m=lk.pass_radius_m,
                          pass_s=lk.pass_s, pair_s=lk.pair_s, lane_hold=lk.lane_hold,
                          ignore_m=self.robot.radius_m + self.anticipation.walker_radius_m
                          + 0.15)

    def flank_params(self) -> FlankParams | None:
        """:class:`apfnav.nav.flank.FlankParams` from ``anticipation.flank`` (``None`` when
        off, or when looks are off)."""
        fl = self.anticipation.flank
        if self.look_params() is None or not fl.enabled:
            return None
        return FlankParams(reach_m=fl.reach_m, ahead_m=fl.ahead_m, deep_m=fl.deep_m,
                           open_m=fl.open_m,
                           fresh_s=fl.fresh_s, fresh_radius_m=fl.fresh_radius_m,
                           min_interval_s=fl.min_interval_s, min_travel_m=fl.min_travel_m,
                           drive_m_s=min(fl.drive_m_s, self.nav.max_speed_m_s),
                           aim=fl.aim, edge_in_deg=fl.edge_in_deg)

    def follow_params(self) -> FollowParams | None:
        """:class:`apfnav.nav.following.FollowParams` from ``anticipation.follow``
        (``None`` when off)."""
        f = self.anticipation.follow
        if not (self.anticipation.enabled and f.enabled):
            return None
        d = f.distance_m
        if d is None:
            d = self.robot.kinect.range_min_m + self.anticipation.walker_radius_m + 0.1
        return FollowParams(distance_m=d, gain_1_s=f.gain_1_s, reach_m=f.reach_m,
                            corridor_margin_m=f.corridor_margin_m,
                            min_speed_m_s=f.min_speed_m_s)

    def detector_params(self) -> DetectorParams:
        """:class:`apfnav.tracking.detect.DetectorParams` from ``tracking.detector`` (and the
        Kinect's focal length)."""
        import dataclasses

        from apfnav.robot.camera import CameraIntrinsics
        from apfnav.tracking.detect import DetectorParams
        d, k = self.tracking.detector, self.robot.kinect
        fx = CameraIntrinsics.from_fov(k.width, k.height, k.hfov_deg, k.vfov_deg).fx
        names = {f.name for f in dataclasses.fields(DetectorParams)}
        kw = {n: getattr(d, n) for n in type(d).model_fields if n in names}
        if "fx_px" in names:
            kw["fx_px"] = fx / k.effective_stride
        return DetectorParams(**kw)

    def tracker_params(self) -> TrackerParams:
        """:class:`apfnav.tracking.tracker.TrackerParams` from ``tracking.tracker`` (same
        field names)."""
        import dataclasses

        from apfnav.tracking.tracker import TrackerParams
        t = self.tracking.tracker
        names = {f.name for f in dataclasses.fields(TrackerParams)}
        return TrackerParams(**{n: getattr(t, n) for n in type(t).model_fields if n in names})

    def predictor_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of the predictor chosen by ``tracking.prediction.model``
        (world bounds included): ``make_predictor(model, **cfg.predictor_kwargs())``
        (:func:`apfnav.tracking.predictors.make_predictor`); for ``markov`` those of
        :class:`apfnav.tracking.markov.MarkovPredictor`."""
        p = self.tracking.prediction
        w, h = self.size_m
        common = {"bounds_m": (0.0, 0.0, w, h), "cell_m": p.cell_m, "step_s": p.step_s}
        window = {"window_quantile": p.window_quantile, "window_extra_s": p.window_extra_s}
        if p.model == "markov":
            return {**common, **window, "smoothing": p.smoothing,
                    "prior_strength": p.prior_strength, "global_weight": p.global_weight,
                    "max_speed_m_s": p.max_speed_m_s}
        if p.model == "cv":
            return {**common, **window, "cv_process_noise_m_s2": p.cv_process_noise_m_s2}
        return common

    def make_odometry(self) -> Odometry:
        """The wheel :class:`apfnav.robot.odometry.Odometry` from ``robot.wheel`` and
        ``robot.odometry``, started at ``session.start``."""
        start = self.session.start
        return Odometry(self.robot.wheel.params(), alphas=self.robot.odometry.alphas,
                        x0=(start.xy_m[0], start.xy_m[1], start.yaw_rad),
                        heading=self.robot.odometry.heading)

    def make_costmap(self, known: GridMap | None = None) -> Costmap:
        """A :class:`apfnav.nav.costmap.Costmap` over the world grid with ``nav.costmap``'s
        log-odds and the Kinect's range; ``known`` defaults to :meth:`known_grid`."""
        grid = self.known_grid() if known is None else known
        c = self.nav.costmap
        return Costmap(grid.shape, grid.resolution_m, grid.origin_m, known=grid,
                       hit_log_odds=c.hit_log_odds, miss_log_odds=c.miss_log_odds,
                       occupied_log_odds=c.occupied_log_odds, min_log_odds=c.min_log_odds,
                       max_log_odds=c.max_log_odds, range_max_m=self.robot.kinect.range_max_m,
                       prior_k_sigma=c.prior_k_sigma)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dump (for ``summary.json``); resolved size and goals added."""
        d = self.model_dump(mode="json")
        d["world"]["size_m"] = list(self.size_m)
        if self._source_path is not None:
            d["source"] = str(self._source_path)
        return d


# --------------------------------------------------------------------------- loading

def _unwrap(tp: Any) -> list[Any]:
    """Model classes reachable from an annotation (through Optional/list/tuple/Annotated)."""
    origin = typing.get_origin(tp)
    if origin is Annotated:
        return _unwrap(typing.get_args(tp)[0])
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return [tp]
    out: list[Any] = []
    for arg in typing.get_args(tp):
        out.extend(_unwrap(arg))
    return out


def _models_at(loc: Sequence[str | int]) -> list[type[BaseModel]]:
    """The section model(s) that own the mapping at ``loc``."""
    models: list[type[BaseModel]] = [ExperimentConfig]
    for part in loc:
        if isinstance(part, int):
            continue
        nxt: list[type[BaseModel]] = []
        for m in models:
            f = m.model_fields.get(part)
            if f is not None:
                nxt.extend(_unwrap(f.annotation))
        models = nxt
    return models


def _message(err: dict[str, Any]) -> str:
    kind = err["type"]
    loc = err["loc"]
    if kind == "extra_forbidden":
        fields = [f for m in _models_at(loc[:-1]) for f in m.model_fields]
        return f"unknown key{did_you_mean(str(loc[-1]), fields)}"
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if kind == "missing":
        if loc and isinstance(loc[-1], int):
            return f"too few items (item {loc[-1]} missing)"
        return "required key missing"
    return re.sub(r" or instance of \w+", "", msg)


def _clean_loc(err: dict[str, Any]) -> Loc:
    # pydantic adds pseudo-steps for tagged unions and function validators; keep real keys.
    loc = tuple(p for p in err["loc"] if isinstance(p, int) or not str(p).startswith(
        ("function-", "tagged-union")))
    if err["type"] == "missing" and loc and isinstance(loc[-1], int):
        loc = loc[:-1]  # a short tuple: report the tuple, not the absent item
    return loc


def format_errors(errors: Sequence[tuple[Loc, str]], src: SourceMap) -> str:
    """One line per error: ``FILE:LINE: key.path: message``, in file order."""
    def order(e: tuple[Loc, str]) -> int:
        for n in range(len(e[0]), -1, -1):
            if e[0][:n] in src.lines:
                return src.lines[e[0][:n]]
        return 0

    lines = []
    for loc, msg in sorted(errors, key=order):
        key = dotted(loc) or "<top>"
        where = src.locate(loc)
        if where.startswith("--set "):
            over = where[len("--set "):-2]
            lines.append(f"--set {over}: {msg}" if over == key else f"{where}{key}: {msg}")
        else:
            lines.append(f"{where}{key}: {msg}")
    return "\n".join(lines)


def validate_data(data: dict[str, Any], src: SourceMap | None = None,
                  source_path: Path | None = None) -> ExperimentConfig:
    """Validate plain data (already loaded) into a config; errors located through ``src``."""
    src = src or SourceMap("<config>")
    try:
        cfg = ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        errs = [(_clean_loc(e), _message(e)) for e in exc.errors()]
        raise InputError(format_errors(errs, src)) from None
    if source_path is not None:
        cfg._source_path = source_path
    from apfnav.config_world import cross_check
    errs = cross_check(cfg)
    if not errs and cfg.session.goal_xy_m is None and not cfg.session.goals_xy_m:
        cfg.session.goal_xy_m = cfg.goals[0]
    if errs:
        raise InputError(format_errors(errs, src))
    return cfg


def load_config(path: str | Path, overrides: Sequence[str] = ()) -> ExperimentConfig:
    """Load, override and validate an experiment config.

    Parameters
    ----------
    path:
        The YAML file. Relative paths inside it (map file, URDF) are resolved
        against its directory.
    overrides:
        ``"key.path=value"`` strings (``--set``), the value parsed as YAML
        (``nav.max_speed_m_s=0.3``, ``session.goal_xy_m=[6,4]``), applied in
        order before validation.

    Raises
    ------
    InputError
        With one line per problem, ``FILE:LINE: key.path: message`` (or
        ``--set key.path: message`` for a bad override).
    """
    data, src = load_yaml_with_lines(path)
    for text in overrides:
        loc, value = parse_override(text)
        apply_override(data, loc, value, src)
    return validate_data(data, src, source_path=Path(path).resolve())


__all__ = [
    "PHYSICS_RATE_HZ",
    "ExperimentConfig",
    "InputError",
    "format_errors",
    "load_config",
    "validate_data",
]
