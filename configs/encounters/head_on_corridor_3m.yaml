# head_on_corridor_3m.yaml -- head-on in a corridor 3.0 m wide with a faster
# walker, 0.8-1.2 m/s, in a lane up to 0.5 m off the axis either side. The
# closing speed is up to 1.7 m/s, so the 4 m Kinect range gives about 2 s of
# warning: enough to step 0.6 m aside at 0.5 m/s. Tests: yielding early and
# never waiting in the walker's lane. Predictor bound 1.25 m/s.
name: head_on_corridor_3m
world:
  size_m: [12.0, 3.2]
  movers:
    - name: walker
      radius_m: 0.25
      waypoints_m: [[11.2, 1.6], [0.8, 1.6]]
      mode: once
      speed_band_m_s: [0.8, 1.2]
      start_time_s: 1.0
      start_time_jitter_s: 3.0
      offset_jitter_m: [0.0, 0.5]
  knowledge: known
tracking:
  prediction: {cell_m: 0.25, step_s: 0.2, max_speed_m_s: 1.25}
session:
  start: {xy_m: [1.0, 1.6], yaw_rad: 0.0}
  goal_xy_m: [11.0, 1.6]
  timeout_s: 60
