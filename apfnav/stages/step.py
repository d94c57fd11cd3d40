"""Step stage: command the base, advance one control period, integrate odometry.

The session clock starts at the session's start: the first feedback's device time,
less one control period (and at least 0), is taken as the device's time at the
start -- a simulated base starts at 0, a real base may have been up for minutes.
Without feedback the clock advances by one period.
"""

from __future__ import annotations

from apfnav.robot.drive import DriveBase
from apfnav.robot.odometry import Odometry
from apfnav.stages.types import Command, Tick


class StepStage:
    """``run(command) -> Tick``. Owns the session clock."""

    def __init__(self, base: DriveBase, odometry: Odometry, control_rate_hz: float) -> None:
        self.base = base
        self.odometry = odometry
        self.dt_s = 1.0 / control_rate_hz
        self._device_t0_s: float | None = None
        self.t_s = 0.0

    def run(self, command: Command) -> Tick:
        self.base.set_twist(command.v_m_s, command.omega_rad_s)
        fb = self.base.tick()
        if fb is not None:
            pose = self.odometry.update(fb)
            if self._device_t0_s is None:
                self._device_t0_s = max(fb.device_time_s - self.dt_s, 0.0)
            self.t_s = fb.device_time_s - self._device_t0_s
        else:
            pose = self.odometry.pose
            self.t_s += self.dt_s
        return Tick(t_s=self.t_s, dt_s=self.dt_s, pose=pose, feedback=fb)
