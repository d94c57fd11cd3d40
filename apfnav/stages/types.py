"""The typed values the session's stages pass to each other (world metres, seconds)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from apfnav.link_watch import LinkState
from apfnav.robot.drive import WheelFeedback
from apfnav.robot.odometry import Pose2D
from apfnav.tracking.detect import Detection
from apfnav.tracking.tracker import Track


@dataclass(frozen=True)
class Tick:
    """One control period's state estimate.

    t_s : session time (s): 0 at the session's start, whatever the device's uptime.
    dt_s : control period (s).
    pose : the believed pose (odometry).
    feedback : the wheel feedback of this tick (``None`` if none arrived).
    link : the drive-base link's state (:class:`apfnav.link_watch.LinkState`).
    """

    t_s: float
    dt_s: float
    pose: Pose2D
    feedback: WheelFeedback | None
    link: LinkState = LinkState.OK

    @property
    def xy(self) -> np.ndarray:
        """(2,) believed position (m)."""
        return np.array([self.pose.x_m, self.pose.y_m])

    @property
    def pose3(self) -> tuple[float, float, float]:
        """``(x_m, y_m, theta_rad)`` of the believed pose."""
        return (self.pose.x_m, self.pose.y_m, self.pose.theta_rad)


@dataclass(frozen=True)
class Perception:
    """One depth frame, back-projected with the believed pose.

    t_s : frame time (session clock, s).
    sensor_xy_m : (2,) the robot's believed position when the frame was taken.
    obstacle_points_m : (N, 3) world points inside the obstacle height band.
    floor_xy_m : (M, 2) world (x, y) of the points below the band (the floor).
    sensor : which sensor: ``kinect`` or ``lidar``.
    """

    t_s: float
    sensor_xy_m: np.ndarray
    obstacle_points_m: np.ndarray
    floor_xy_m: np.ndarray
    sensor: str = "kinect"


@dataclass(frozen=True)
class TrackingOut:
    """The tracker's view after the latest frame.

    detections : this frame's detections (empty on ticks without a frame).
    tracks : every current track, tentative and confirmed.
    moving : the confirmed tracks that count as movers (predicted, not mapped).
    """

    detections: list[Detection] = field(default_factory=list)
    tracks: list[Track] = field(default_factory=list)
    moving: list[Track] = field(default_factory=list)


@dataclass(frozen=True)
class Command:
    """A twist for the base and which stage produced it.

    source : ``controller``, ``backoff`` (bumper reflex), ``idle`` (no plan) or a
        later stage that overrode it.
    """

    v_m_s: float = 0.0
    omega_rad_s: float = 0.0
    source: str = "idle"
