"""Wiring: build a session's parts from a validated config.

This is the only place where the simulator (``robot``), the serial bridge
(``bridge``), navigation (``nav``) and tracking (``tracking``) meet. It
constructs; it holds no algorithm. :class:`SessionParts` is the set of built
components, each from its own package; :mod:`apfnav.stages` runs them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from apfnav.errors import InputError
from apfnav.nav.controller import APFController, make_controller
from apfnav.nav.costmap import Costmap
from apfnav.nav.costmap_planner import CostmapPlanner, CostmapPlannerParams
from apfnav.nav.grid import GridMap
from apfnav.nav.registry import make_planner
from apfnav.robot.camera import DepthCamera
from apfnav.robot.drive import DriveBase
from apfnav.robot.odometry import Odometry
from apfnav.robot.sensors import make_sensor
from apfnav.tracking.predictors import Predictor, make_predictor
from apfnav.tracking.tracker import MultiTargetTracker
from apfnav.world_script import WorldScript, add_object, split_removable

if TYPE_CHECKING:
    from apfnav.config import ExperimentConfig
    from apfnav.robot.sim_lidar import SimLidar
    from apfnav.robot.sim_world import SimWorld


@dataclass
class SessionParts:
    """Everything a session runs on. Call :meth:`close` when done.

    world : the simulated world (ground truth), ``None`` without one.
    base : the drive base (simulated, or serial to a virtual or real base).
    camera : the depth camera, ``None`` when disabled.
    lidar : the optional planar lidar (``robot.lidar``), ``None`` when disabled.
    """

    world: SimWorld | None
    base: DriveBase
    camera: DepthCamera | None
    odometry: Odometry
    costmap: Costmap
    tracker: MultiTargetTracker
    predictor: Predictor
    controller: APFController
    planner: CostmapPlanner
    static_grid: GridMap
    driver_name: str
    world_script: WorldScript
    lidar: SimLidar | None = None
    closers: list[Callable[[], None]] = field(default_factory=list)

    def close(self) -> None:
        for fn in reversed(self.closers):
            try:
                fn()
            except Exception:  # noqa: BLE001 - best effort on shutdown
                pass
        self.closers.clear()


def build_session_parts(cfg: ExperimentConfig, rng: np.random.Generator, *,
                        gui: bool = False) -> SessionParts:
    """Build the world, drive base, camera and the nav / tracking pipeline."""
    from apfnav.robot.sim_base import SimDriveBase
    from apfnav.robot.sim_world import SimWorld

    closers: list[Callable[[], None]] = []
    changes = cfg.scheduled_changes()
    spec, later = split_removable(cfg.world_spec(), changes)
    urdf = str(cfg.resolve_path(cfg.robot.urdf)) if cfg.robot.urdf else None
    # PyBullet's EGL plugin only sees bodies created after it loads
    egl = cfg.robot.kinect.enabled and cfg.robot.kinect.renderer in ("egl", "raster")
    world = SimWorld(spec, rng=rng, gui=gui or cfg.driver.sim.gui, urdf_path=urdf, egl=egl)
    closers.append(world.close)
    try:
        removable = {(kind, index): add_object(world, kind, item)
                     for kind, index, item in later}
        wheel = cfg.robot.wheel.params()
        rate = cfg.session.control_rate_hz
        sim_base = SimDriveBase(world, wheel, control_rate_hz=rate,
                                slip_noise_std=cfg.robot.wheel.slip_noise,
                                errors=cfg.robot.odometry_errors.errors(),
                                gyro=cfg.robot.gyro.params())
        base: DriveBase = sim_base
        driver_name = "sim"
        if cfg.driver.kind == "serial":
            base, driver_name = _serial_base(cfg, sim_base, closers)
        sensors = {name: make_sensor(name, world, **settings)
                   for name, settings in cfg.sensor_settings().items()}
        camera, lidar = sensors.get("kinect"), sensors.get("lidar")
        start = cfg.session.start
        odom = Odometry(wheel, alphas=cfg.robot.odometry.alphas,
                        x0=(start.xy_m[0], start.xy_m[1], start.yaw_rad),
                        heading=cfg.robot.odometry.heading)
        costmap = cfg.make_costmap(cfg.known_grid(rng))
        planner = CostmapPlanner(
            make_planner(cfg.nav.planner, **cfg.planner_kwargs()), costmap,
            CostmapPlannerParams(inflation_m=cfg.inflation_m,
                                 budget_ms=cfg.nav.plan_budget_ms,
                                 budget_clock=cfg.nav.plan_budget_clock,
                                 goal_fallback=cfg.nav.goal_fallback,
                                 max_detour=cfg.nav.max_detour))
        parts = SessionParts(
            world=world, base=base, camera=camera, odometry=odom, costmap=costmap,
            tracker=MultiTargetTracker(cfg.tracker_params()),
            predictor=make_predictor(cfg.tracking.prediction.model, **cfg.predictor_kwargs()),
            controller=make_controller(cfg.nav.controller.kind, cfg.controller_params()),
            planner=planner,
            static_grid=cfg.static_grid(), driver_name=driver_name,
            world_script=WorldScript(world, changes, removable), lidar=lidar,
            closers=closers)
    except BaseException:
        # a part that fails to build (bad port, bad parameter) releases the ones built
        for fn in reversed(closers):
            fn()
        raise
    return parts


def _serial_base(cfg: ExperimentConfig, sim_base: DriveBase, closers: list
                 ) -> tuple[DriveBase, str]:
    """The serial drive base; with ``virtual_base`` the simulated base is served on a
    pty by a thread of this process (hardware in the loop without hardware)."""
    from apfnav.bridge.serial_base import SerialDriveBase

    s = cfg.driver.serial
    url = s.port
    if s.virtual_base:
        from apfnav.bridge.virtual_base import VirtualBase, open_link
        if not s.lockstep:
            # the device thread would step the PyBullet client while the session's
            # Kinect renders from it; PyBullet clients are not thread-safe
            raise InputError("driver.serial.lockstep: an in-process virtual base "
                             "(virtual_base: true) needs lockstep: true; serve a "
                             "real-time base with 'apfnav virtual-base' in another process")
        vb = VirtualBase(sim_base, open_link("pty"), lockstep=s.lockstep,
                         watchdog_timeout_s=s.command_timeout_s).start()
        closers.append(vb.close)
        url = vb.url
    if not url:
        raise InputError("driver.serial.port: no port given (and virtual_base is false)")
    base = SerialDriveBase(url, wheel=cfg.robot.wheel.params(),
                           control_rate_hz=cfg.session.control_rate_hz, baud=s.baud,
                           lockstep=s.lockstep, link_timeout_s=s.link_timeout_s,
                           reply_timeout_s=s.lockstep_reply_timeout_s,
                           watchdog_timeout_s=s.command_timeout_s,
                           read_timeout_s=s.read_timeout_s)
    closers.append(base.close)
    return base, f"serial:{'virtual' if s.virtual_base else url}"
