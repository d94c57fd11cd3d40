"""Track stage: detections not explained by the costmap, the Kalman tracker update.

A confirmed track that the Kinect cannot see (outside the field of view, or
closer than its minimum range) coasts without counting misses
(:func:`apfnav.robot.camera.in_view_predicate`). Tracks that count as *movers*
(predicted, not mapped) are the confirmed ones that showed motion beyond their
noise (:func:`apfnav.tracking.tracker.is_moving`). A detection on the prior
map's static structure, within the pose uncertainty, is no mover candidate.
"""

from __future__ import annotations

import math

from apfnav.nav.costmap import Costmap
from apfnav.robot.camera import in_view_predicate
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

    def run(self, tick: Tick, perception: Perception | None) -> TrackingOut:
        if perception is None:
            self.last = TrackingOut(detections=[], tracks=self.last.tracks,
                                    moving=self.last.moving)
            return self.last
        detections = detect(perception.obstacle_points_m, self.costmap.as_grid(),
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
