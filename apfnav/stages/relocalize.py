"""The "lost" behaviour: stop, turn on the spot until the particle filter has found
itself again, then resume.

When :class:`apfnav.localization.Amcl` declares itself lost (its divergence checks:
the expected per-beam likelihood collapsing against its long-term average, or the
beams no longer ending on the map's walls; ``localization.amcl.lost_*``) it has
already spread its particles over the free space (global localization). A robot
that keeps driving on its last, wrong correction would write the world into the
costmap at the wrong place and crash into it (the kidnapped scenario before this
existed: 42 contacts). So while lost the robot:

1. stops and turns on the spot at ``omega_rad_s`` (a full turn shows the Kinect's
   57 degree, 4 m view all around; rotating in place is what odometry does best);
2. accepts the filter's estimate once it has turned at least ``min_turn_rad`` and
   the filter was converged (:attr:`Amcl.converged`, and its heaviest cluster
   holding at least ``min_cluster_weight`` of the weight: a global search may keep a
   second hypothesis alive for a while) on ``converged_updates`` filter updates in a
   row;
3. then takes the new ``map -> odom`` correction, clears the costmap's sensed
   evidence (marked with the wrong pose; the prior map stays) and asks for a
   replan. After ``timeout_s`` it resumes on the filter's best estimate anyway
   (recorded as not converged).

Each episode is one record of :attr:`Relocalizer.events`:
``{t_lost_s, t_resumed_s, duration_s, turn_rad, updates, converged, reason}``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from apfnav.robot.odometry import wrap_angle
from apfnav.stages.types import Command


@dataclass(frozen=True)
class RelocalizeParams:
    """``localization.relocalize`` (module docstring)."""

    enabled: bool = True
    omega_rad_s: float = 0.5
    min_turn_rad: float = 2.0 * math.pi
    converged_updates: int = 3
    min_cluster_weight: float = 0.9
    timeout_s: float = 60.0


class Relocalizer:
    """State of the lost behaviour; :class:`apfnav.stages.localize.LocalizeStage` drives it."""

    def __init__(self, params: RelocalizeParams | None = None) -> None:
        self.params = params if params is not None else RelocalizeParams()
        self.lost = False
        self.events: list[dict[str, Any]] = []
        self._t0 = 0.0
        self._yaw_prev = 0.0
        self._turn = 0.0
        self._updates = 0
        self._streak = 0
        self._reason: str | None = None

    def start(self, t_s: float, odom_yaw_rad: float, reason: str | None) -> None:
        """The filter declared itself lost at ``t_s``."""
        if not self.params.enabled:
            return
        self.lost = True
        self._t0 = float(t_s)
        self._yaw_prev = float(odom_yaw_rad)
        self._turn = 0.0
        self._updates = 0
        self._streak = 0
        self._reason = reason

    def step(self, t_s: float, odom_yaw_rad: float, updated: bool, converged: bool) -> bool:
        """Advance one tick (``updated``: the filter ran this tick); True when the robot
        should resume now (then :attr:`events` has the episode)."""
        if not self.lost:
            return False
        d = wrap_angle(float(odom_yaw_rad) - self._yaw_prev)
        self._yaw_prev = float(odom_yaw_rad)
        self._turn += abs(d)
        if updated:
            self._updates += 1
            self._streak = self._streak + 1 if converged else 0
        P = self.params
        ok = self._turn >= P.min_turn_rad and self._streak >= P.converged_updates
        timed_out = t_s - self._t0 >= P.timeout_s
        if not (ok or timed_out):
            return False
        self.lost = False
        self.events.append({"t_lost_s": self._t0, "t_resumed_s": float(t_s),
                            "duration_s": float(t_s) - self._t0, "turn_rad": self._turn,
                            "updates": self._updates, "converged": bool(ok),
                            "reason": self._reason})
        return True

    def command(self) -> Command:
        """The twist while lost: turn on the spot."""
        return Command(0.0, self.params.omega_rad_s, "relocalize")

    def summary(self) -> dict[str, Any]:
        """``summary.json`` fields."""
        return {"localization_recoveries": len(self.events),
                "localization_recovered": sum(1 for e in self.events if e["converged"]),
                "localization_lost_s": sum(e["duration_s"] for e in self.events),
                "localization_lost_at_end": self.lost,
                "localization_recovery_events": list(self.events)}
