"""Moving obstacles: detection from depth, Kalman multi-target tracking, the
Markov-chain predictor and collision / intrusion prediction. No PyBullet.

Modules (see docs/tracking.md):

* :mod:`tracking.noise`: Kinect v1 noise model and detection covariance;
* :mod:`tracking.detect`: depth -> world points -> detections (``detect``);
* :mod:`tracking.tracker`: ``MultiTargetTracker`` (filterpy CV Kalman, chi-square
  gating, GNN, M-hits / K-misses life cycle);
* :mod:`tracking.chain`: sparse 3x3-stencil chains, propagation, first-entry (taboo)
  probabilities of a set of states, exact expected first-entry time;
* :mod:`tracking.markov`: ``MarkovPredictor`` (per-track + global counts with a
  Kalman-velocity prior), occupancy prediction, first entry into cell sets;
* :mod:`tracking.collision`: ``predict_collision``, ``predict_intrusions``,
  ``cv_time_to_collision``;
* :mod:`tracking.metrics`, :mod:`tracking.synthetic`: ground truth and scores for
  tests and benchmarks.
"""
