# cross_diagonal_flank.yaml -- diagonal crossing from the right flank at
# 0.8-1.1 m/s. An 8 m x 6 m room; the robot drives (1, 3) -> (7, 3) and a
# fast walker starts ahead-right of it, about 50 degrees off its heading
# (outside the Kinect's 28.5-degree half view), and walks north-east across
# its route near x = 4.5-5 m, never inside the view for long. Tests the blind
# flank. Fair: the walker starts ahead of the robot and crosses in front of
# it (it never comes from behind); a robot that is slow where an unseen
# walker could cut in lets it pass. Predictor bound 1.25 m/s.
name: cross_diagonal_flank
world:
  size_m: [8.0, 6.0]
  movers:
    - name: walker
      radius_m: 0.25
      waypoints_m: [[3.0, 0.6], [6.5, 5.4]]
      mode: once
      speed_band_m_s: [0.8, 1.1]
      start_time_s: 4.5
      start_time_jitter_s: 2.0
      offset_jitter_m: [0.4, 0.0]
  knowledge: known
tracking:
  prediction: {cell_m: 0.25, step_s: 0.2, max_speed_m_s: 1.25}
session:
  start: {xy_m: [1.0, 3.0], yaw_rad: 0.0}
  goal_xy_m: [7.0, 3.0]
  timeout_s: 50
