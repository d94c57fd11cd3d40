"""Moving obstacles: detection from depth, Kalman multi-target tracking, the
Markov-chain predictor and collision / intrusion prediction. No PyBullet.

Modules (see docs/tracking.md):

* :mod:`apfnav.tracking.noise`: Kinect v1 noise model and detection covariance;
* :mod:`apfnav.tracking.detect`: depth -> world points -> detections (``detect``);
* :mod:`apfnav.tracking.tracker`: ``MultiTargetTracker`` (filterpy CV Kalman, chi-square
  gating, GNN, M-hits / K-misses life cycle);
* :mod:`apfnav.tracking.chain`: sparse 3x3-stencil chains, propagation, first-entry (taboo)
  probabilities of a set of states, exact expected first-entry time;
* :mod:`apfnav.tracking.markov`: ``MarkovPredictor`` (per-track + global counts with a
  Kalman-velocity prior), occupancy prediction, first entry into cell sets;
* :mod:`apfnav.tracking.collision`: ``predict_collision``, ``predict_intrusions``,
  ``cv_time_to_collision``;
* :mod:`apfnav.tracking.metrics`, :mod:`apfnav.tracking.synthetic`: ground truth and scores for
  tests and benchmarks.
"""
