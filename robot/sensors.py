"""Sensors by name: the registry the session builds its simulated sensors from.

``make_sensor("kinect", world, width=320, height=240, ...)`` builds the
simulated Kinect v1 (:class:`apfnav.robot.sim_kinect.SimKinect`) with its
noise model (:class:`apfnav.robot.kinect.KinectModel`); ``"lidar"`` the planar
RPLidar A1 class scanner (:class:`apfnav.robot.sim_lidar.SimLidar`). Each
name is also the config section below ``robot`` that holds the sensor's
settings (``robot.kinect``, ``robot.lidar``, each with ``enabled``). An
unknown name raises ``ValueError`` listing the registered ones.

Adding a sensor is one entry here and one section in the config's ``robot``.
PyBullet is only imported when a sensor is built.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from apfnav.robot.sim_world import SimWorld


def _kinect(world: SimWorld, *, width: int, height: int, rate_hz: float, hfov_deg: float,
            vfov_deg: float, range_min_m: float, range_max_m: float, noise: bool = True,
            renderer: str = "auto") -> Any:
    """The simulated Kinect; ``noise`` False turns off the lateral and axial noise."""
    from apfnav.robot.kinect import KinectModel
    from apfnav.robot.sim_kinect import SimKinect

    model = KinectModel(range_min_m=range_min_m, range_max_m=range_max_m, noise=noise)
    return SimKinect(world, width, height, rate_hz, hfov_deg, vfov_deg, model=model,
                     renderer=renderer)


def _lidar(world: SimWorld, *, rate_hz: float, height_m: float, range_min_m: float,
           range_max_m: float, angle_step_deg: float, noise: bool = True) -> Any:
    """The simulated planar lidar."""
    from apfnav.robot.lidar import LidarModel
    from apfnav.robot.sim_lidar import SimLidar

    model = LidarModel(range_min_m=range_min_m, range_max_m=range_max_m,
                       angle_step_deg=angle_step_deg, noise=noise)
    return SimLidar(world, rate_hz=rate_hz, height_m=height_m, model=model)


SENSORS: dict[str, Callable[..., Any]] = {
    "kinect": _kinect,
    "lidar": _lidar,
}
"""Sensor name -> factory ``(world, **settings)``; the name is its config section."""


def make_sensor(name: str, world: SimWorld, **settings: Any) -> Any:
    """The sensor registered as ``name`` on ``world``, built with ``settings``.

    Raises
    ------
    ValueError : unknown name (the message lists the registered names).
    """
    try:
        factory = SENSORS[name]
    except KeyError:
        raise ValueError(f"unknown sensor {name!r}; choose one of "
                         f"{', '.join(sorted(SENSORS))}") from None
    return factory(world, **settings)
