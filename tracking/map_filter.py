"""Which sensed points may go into the static map: movers are predicted, not mapped.

Marking a mover leaves a trail of phantom obstacles, and -- since detection
discounts what the costmap explains -- a marked mover would stop being detected
at all. So the points of every detected cluster and of every track stay out of
the map (within a disc around each), except

* tracks confirmed static (mapped once ``confirm_hits`` frames have confirmed them
  and ``is_static`` holds: they have shown no motion), and detections within
  ``static_match_m`` of such a track;
* points on cells already mapped occupied (a false track on a wall must not
  erase the wall).

Disc radii: a track's ``max(radius, min_track_radius_m) + margin_m``; a
detection's half extent diagonal ``+ margin_m``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from apfnav.tracking.detect import Detection
from apfnav.tracking.tracker import Track


@dataclass(frozen=True)
class MapFilterParams:
    """Disc sizes (m); see the module docstring."""

    static_match_m: float = 0.3
    min_track_radius_m: float = 0.2
    margin_m: float = 0.15


def points_to_map(points_xy_m: np.ndarray, already_occupied: np.ndarray,
                  detections: Sequence[Detection], tracks: Sequence[Track],
                  is_static: Callable[[Track], bool],
                  params: MapFilterParams = MapFilterParams()) -> np.ndarray:
    """The rows of ``points_xy_m`` (N, 2) that may be marked in the static map.

    ``already_occupied`` (N,) bool: the point's cell is already mapped occupied;
    ``is_static(track)``: a confirmed track that shows no motion.
    """
    if len(points_xy_m) == 0:
        return points_xy_m
    static = [t for t in tracks if t.confirmed and is_static(t)]
    discs = [(t.position, max(t.radius_m, params.min_track_radius_m) + params.margin_m)
             for t in tracks if t not in static]
    for d in detections:
        c = np.asarray(d.centroid_m)
        if any(float(np.hypot(*(c - t.position))) < params.static_match_m for t in static):
            continue
        discs.append((c, 0.5 * float(np.hypot(*d.extent_m)) + params.margin_m))
    keep = np.ones(len(points_xy_m), dtype=bool)
    for centre, r in discs:
        keep &= (np.hypot(*(points_xy_m - centre).T) > r) | already_occupied
    return points_xy_m[keep]
