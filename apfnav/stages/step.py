"""Step stage: command the base, advance one control period, integrate odometry.

The base is driven through :class:`apfnav.link_watch.BaseGuard`: no fresh feedback
within ``link_timeout_s`` (or the base reporting its link down, or a base that
cannot step) commands stop and the session pauses; the link then has
``reconnect_s`` to come back before the session ends with ``end_reason:
link_lost``. Over a lockstep serial link the timeout is one unanswered exchange
instead (:class:`apfnav.link_watch.LinkWatch`). The session clock
(:class:`apfnav.link_watch.SessionClock`) starts at the session's start, whatever the
device's uptime.
"""

from __future__ import annotations

from apfnav.link_watch import BaseGuard, LinkState, LinkWatch, SessionClock
from apfnav.robot.drive import DriveBase
from apfnav.robot.odometry import Odometry
from apfnav.stages.types import Command, Tick


class StepStage:
    """``run(command) -> Tick``; :attr:`Tick.link` says whether the link is ok."""

    def __init__(self, base: DriveBase, odometry: Odometry, control_rate_hz: float, *,
                 link_timeout_s: float = 1.0, reconnect_s: float = 5.0,
                 lockstep: bool = False) -> None:
        self.odometry = odometry
        self.dt_s = 1.0 / control_rate_hz
        self.guard = BaseGuard(base, LinkWatch(link_timeout_s, reconnect_s, lockstep=lockstep),
                               SessionClock(self.dt_s))

    @property
    def t_s(self) -> float:
        return self.guard.clock.t_s

    def run(self, command: Command) -> Tick:
        step = self.guard.tick(command.v_m_s, command.omega_rad_s)
        fb = step.feedback if step.state is LinkState.OK else None
        pose = self.odometry.update(fb) if fb is not None else self.odometry.pose
        return Tick(t_s=step.t_s, dt_s=self.dt_s, pose=pose, feedback=fb, link=step.state)
