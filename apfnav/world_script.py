"""Scheduled world changes of a simulated session (``world.changes``).

Objects appear (``add``) or disappear (``remove``) at their ``at_s`` of session
time. Ground truth only: the robot learns of a change through its sensors.
Objects that a change removes are built after the rest of the world, so that
their body ids are known (:func:`split_removable`).
"""

from __future__ import annotations

import copy
import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from apfnav.robot.sim_world import SimWorld

KIND_KEY = {"wall": "walls", "box": "boxes", "cylinder": "cylinders"}
"""Change kind -> the world spec's list that holds it."""


def add_object(world: SimWorld, kind: str, spec: dict[str, Any]) -> int:
    """Add a world_spec item (wall, box or cylinder) to a running world; its body id."""
    if kind == "wall":
        a, b = np.asarray(spec["start_m"], float), np.asarray(spec["end_m"], float)
        t = float(spec.get("thickness_m", 0.1))
        length = float(np.hypot(*(b - a)))
        yaw = math.atan2(b[1] - a[1], b[0] - a[0])
        return world.add_box(0.5 * (a + b), (length + t, t, float(spec.get("height_m", 1.0))),
                             yaw)
    if kind == "box":
        return world.add_box(spec["center_m"], spec["size_m"], spec.get("yaw_rad", 0.0))
    if kind == "cylinder":
        return world.add_cylinder(spec["center_m"], spec["radius_m"], spec.get("height_m", 1.0))
    raise ValueError(f"unknown object kind {kind!r}; choose one of {sorted(KIND_KEY)}")


def split_removable(spec: dict[str, Any], changes: list[dict[str, Any]]
                    ) -> tuple[dict[str, Any], list[tuple[str, int, dict[str, Any]]]]:
    """(world spec without the objects some change removes, those objects as
    ``(kind, index, item)``) -- build the first, then :func:`add_object` the rest."""
    spec = copy.deepcopy(spec)
    to_remove = sorted({(c["kind"], c["index"]) for c in changes if c["action"] == "remove"})
    later: list[tuple[str, int, dict]] = []
    for kind, index in sorted(to_remove, key=lambda k: -k[1]):
        later.append((kind, index, spec[KIND_KEY[kind]].pop(index)))
    return spec, later


class WorldScript:
    """Applies the scheduled changes whose time has come (:meth:`apply`)."""

    def __init__(self, world: SimWorld | None, changes: list[dict[str, Any]],
                 removable: dict[tuple[str, int], int]) -> None:
        self.world = world
        self.pending = sorted(changes, key=lambda c: c["at_s"])
        self.removable = removable

    def apply(self, t_s: float) -> None:
        while self.pending and self.pending[0]["at_s"] <= t_s + 1e-9:
            ch = self.pending.pop(0)
            if self.world is None:
                continue
            if ch["action"] == "add":
                add_object(self.world, ch["kind"], ch["spec"])
            else:
                body = self.removable.get((ch["kind"], ch["index"]))
                if body is not None:
                    self.world.remove_body(body)
