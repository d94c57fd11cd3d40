"""Track stage: detections not explained by the costmap, the Kalman tracker update.

A confirmed track that the Kinect cannot see (outside the field of view, or
closer than its minimum range) coasts without counting misses
(:func:`apfnav.robot.camera.in_view_predicate`). Tracks that count as *movers*
(predicted, not mapped) are the confirmed ones that showed motion beyond their
noise (:func:`apfnav.tracking.tracker.is_moving`). A detection on the prior
map's static structure, within the pose uncertainty, is no mover candidate.

Without a prior map (``world.knowledge: unknown``) a point on a cell never seen
free (log-odds >= 0: no ray has crossed it yet) is new static structure -- a wall
coming into view -- and no mover candidate: it goes to the map stage unfiltered.
A mover shows itself by occupying space the robot has seen free (the classic
moving-object test of SLAM with DATMO, Wang et al. 2007); so is a point within
the detector's static margin of such a point (the same surface spilling into the
free cell beside it, :func:`apfnav.stages.mapping.mover_candidates`), and so is a point
within the pose uncertainty of a cell the robot has mapped occupied itself
(:func:`apfnav.stages.mapping.near_learned_structure`: the detector's prior-map
margin, ``static_margin_m + prior_sigma_k (pose_sigma_m + range pose_sigma_rad)``,
applied to the learned map -- a wall mapped on the way in and seen again with the
odometry heading a degree or two off). Otherwise every wall
piece first seen at the edge of the view became a track whose centroid slid
along the wall as more of it came into view: a ghost "mover" the robot yielded to.
"""

from __future__ import annotations

import math

import numpy as np

from apfnav.nav.costmap import Costmap
from apfnav.robot.camera import in_view_predicate
from apfnav.stages.mapping import mover_candidates, near_learned_structure
from apfnav.stages.types import Perception, Tick, TrackingOut
from apfnav.tracking.detect import DetectorParams, StaticPrior, detect
from apfnav.tracking.predictors import Predictor
from apfnav.tracking.tracker import MultiTargetTracker, Track, is_moving


class TrackStage:
    """``run(tick, perception) -> TrackingOut``; between frames the last one stands."""

    def __init__(self, tracker: MultiTargetTracker, predictor: Predictor,
                 costmap: Costmap, detector: DetectorParams, *, hfov_deg: float,
                 range_min_m: float, range_max_m: float, visibility_margin_m: float,
                 static_prior: StaticPrior | None = None, pose_sigma_m: float = 0.0,
                 pose_sigma_rad: float = 0.0) -> None:
        self.tracker = tracker
        self.predictor = predictor
        self.costmap = costmap
        self.detector = detector
        self.hfov_rad = math.radians(hfov_deg)
        self.range_min_m = range_min_m
        self.range_max_m = range_max_m
        self.visibility_margin_m = visibility_margin_m
        self.static_prior = static_prior
        self.pose_sigma_m = pose_sigma_m
        self.pose_sigma_rad = pose_sigma_rad
        self.fov: dict[str, tuple[float, float, float]] = {
            "kinect": (self.hfov_rad, range_min_m, range_max_m)}
        """Per sensor: (horizontal field of view rad, range min m, range max m)."""
        self.last = TrackingOut()

    def is_moving(self, track: Track) -> bool:
        """A confirmed track that has shown motion (:func:`apfnav.tracking.tracker.is_moving`)."""
        return track.confirmed and is_moving(track, self.tracker.params)

    def _seen_free(self, xy: np.ndarray) -> np.ndarray:
        """(N,) bool: the point's cell has been seen free (log-odds < 0)."""
        c = self.costmap
        cells = c.world_to_cell(xy)
        rows, cols = c.shape
        inside = ((cells[:, 0] >= 0) & (cells[:, 0] < cols) & (cells[:, 1] >= 0)
                  & (cells[:, 1] < rows))
        out = np.zeros(len(xy), dtype=bool)
        out[inside] = c.log_odds[cells[inside, 1], cells[inside, 0]] < 0.0
        return out

    def run(self, tick: Tick, perception: Perception | None) -> TrackingOut:
        if perception is None:
            self.last = TrackingOut(detections=[], tracks=self.last.tracks,
                                    moving=self.last.moving)
            return self.last
        points = perception.obstacle_points_m
        if self.static_prior is None and len(points):
            xy = points[:, :2]
            keep = mover_candidates(xy, self._seen_free(xy), self.detector.static_margin_m)
            keep &= ~near_learned_structure(xy, perception.sensor_xy_m, self.costmap.occupied,
                                            self.costmap.as_grid(),
                                            self.detector.static_margin_m, self.pose_sigma_m,
                                            self.pose_sigma_rad, self.detector.prior_sigma_k)
            points = points[keep]
        detections = detect(points, self.costmap.as_grid(),
                            perception.sensor_xy_m, self.detector,
                            static_prior=self.static_prior, pose_sigma_m=self.pose_sigma_m,
                            pose_sigma_rad=self.pose_sigma_rad)
        hfov, rmin, rmax = self.fov[perception.sensor]
        visible = in_view_predicate(tick.pose3, hfov, rmin, rmax, self.visibility_margin_m)
        tracks = self.tracker.update(detections, perception.t_s, visible)
        for t in self.tracker.deleted:
            # the per-track counts go; the all-movers chain keeps what it learned
            self.predictor.forget(t.id)
        self.last = TrackingOut(detections=detections, tracks=tracks,
                                moving=[t for t in tracks if self.is_moving(t)])
        return self.last
