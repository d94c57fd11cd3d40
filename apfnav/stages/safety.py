"""Safety stage: the collision monitor, last in the command chain.

Like Nav2's collision monitor, but on the robot's own raw depth points (the
obstacle band of the latest frames, world frame) plus a short memory of the
points the Kinect can no longer see (closer than its 0.8 m minimum range):
stop and slowdown zones around the footprint, stretched by the braking
distance, and an approach mode that keeps the time to collision above
``time_before_collision_s``. It only ever scales the command down
(:class:`apfnav.nav.safety.CollisionMonitor`), so it cannot push the robot into
a wall, and it does not depend on tracking. Every trigger is counted.
"""

from __future__ import annotations

import numpy as np

from apfnav.nav.safety import CollisionMonitor, RecentPoints, SafetyResult, to_robot_frame
from apfnav.stages.types import Command, Perception, Tick


class SafetyStage:
    """``observe(tick, perception)`` on frames; ``run(tick, command) -> Command``."""

    def __init__(self, monitor: CollisionMonitor, memory: RecentPoints | None, *,
                 enabled: bool = True) -> None:
        self.monitor = monitor
        self.memory = memory
        self.enabled = enabled
        self._points = np.zeros((0, 2))
        self.last: SafetyResult | None = None

    def observe(self, tick: Tick, perception: Perception) -> None:
        self._points = perception.obstacle_points_m[:, :2]
        if self.memory is not None:
            self.memory.add(perception.t_s, self._points, tuple(perception.sensor_xy_m),
                            tick.pose.theta_rad)

    def run(self, tick: Tick, command: Command, v_now_m_s: float | None = None) -> Command:
        if not self.enabled:
            return command
        pts = self._points
        if self.memory is not None:
            mem = self.memory.points(tick.t_s)
            if len(mem):
                pts = np.vstack([pts, mem])
        res = self.monitor.filter(command.v_m_s, command.omega_rad_s,
                                  to_robot_frame(pts, tuple(tick.xy), tick.pose.theta_rad),
                                  v_now_m_s=v_now_m_s)
        self.last = res
        if res.action == "none":
            return command
        return Command(res.v_m_s, res.omega_rad_s, f"safety_{res.action}")
