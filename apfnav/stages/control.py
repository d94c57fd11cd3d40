"""Control stage: the bumper reflex, else the local controller on the plan.

Bumper reflex, as on a Kobuki (its bumpers are at the front): a new contact
while driving forwards backs the robot off at ``backoff_speed_m_s`` for
``backoff_s`` and invalidates the plan; the contact is marked in the costmap
(an arc of end points just beyond the footprint, +-45 degrees ahead, two hits), as
ROS's Kobuki bumper point cloud does: whatever the Kinect could not see (nearer
than its 0.8 m minimum range) is then planned round instead of hit again.
Otherwise the local controller follows
the waypoints with the avoidance speed scale and the costmap's obstacle points
within its reach as repulsors; with no plan the robot stands still.
"""

from __future__ import annotations

import math

import numpy as np

from apfnav.nav.controller import APFController
from apfnav.nav.costmap import Costmap
from apfnav.robot.drive import StatusFlags
from apfnav.stages.plan import PlanState
from apfnav.stages.types import Command, Tick


class ControlStage:
    """``run(tick, plan, speed_scale, last_command) -> Command``."""

    def __init__(self, controller: APFController, costmap: Costmap, *, reach_m: float,
                 backoff_s: float = 0.6, backoff_speed_m_s: float = 0.1) -> None:
        self.controller = controller
        self.costmap = costmap
        self.reach_m = float(reach_m)
        self.backoff_s = float(backoff_s)
        self.backoff_speed_m_s = float(backoff_speed_m_s)
        self._backoff_until_t = -math.inf
        self._was_bumped = False
        self.bumps = 0

    def _mark_contact(self, tick: Tick) -> None:
        """Mark the bumper contact: end points on an arc ahead, just beyond the robot."""
        x, y, th = tick.pose3
        r = self.controller.params.robot_radius_m + 0.5 * self.costmap.resolution_m
        b = th + np.radians(np.linspace(-45.0, 45.0, 7))
        pts = np.column_stack([x + r * np.cos(b), y + r * np.sin(b)])
        for _ in range(2):
            self.costmap.update(pts, tick.xy)

    def run(self, tick: Tick, plan: PlanState, speed_scale: float, last: Command,
            override_path: np.ndarray | None = None) -> Command:
        """``override_path`` (K, 2) m: follow it instead of the plan (avoidance's
        yield to a refuge), at full speed scale."""
        fb = tick.feedback
        bumped = fb is not None and bool(fb.flags & StatusFlags.BUMPER)
        if bumped and not self._was_bumped and last.v_m_s > 0.0:
            self._backoff_until_t = tick.t_s + self.backoff_s
            self.bumps += 1
            plan.last_plan_t = -math.inf
            self._mark_contact(tick)
        self._was_bumped = bumped
        if tick.t_s < self._backoff_until_t:
            v, w = -self.backoff_speed_m_s, 0.0
            self.controller.reset(v, w)
            return Command(v, w, "backoff")
        pose3 = tick.pose3
        obstacles = self.costmap.obstacle_points_near(tick.xy, self.reach_m)
        if override_path is not None:
            v, w = self.controller.command(pose3, override_path, obstacles, tick.dt_s)
            return Command(v, w, "yield")
        if not plan.found:
            return Command(0.0, 0.0, "idle")
        plan.index = self.controller.advance_index(pose3, plan.waypoints_m, plan.index)
        v, w = self.controller.command(
            pose3, plan.waypoints_m[plan.index - 1:], obstacles, tick.dt_s,
            speed_scale=speed_scale)
        return Command(v, w, "controller")
