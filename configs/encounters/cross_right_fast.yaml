# cross_right_fast.yaml -- perpendicular crossing from the robot's right at
# 0.9-1.2 m/s (a hurried walker). Same hall as cross_left_slow: the robot drives
# (1, 2) -> (9, 2); the walker crosses once, south to north, at x = 5.5-6.5 m,
# starting 9-11 s in,
# timed to reach the route when the robot does. At 1.2 m/s it is in the Kinect's 57-degree view only
# briefly, so this tests anticipation of a fast crosser. Fair: the walker
# occupies the robot's lane for under a second; a robot that is slow near the
# crossing point lets it pass. The predictor represents 1.25 m/s
# (cell_m / step_s = 0.25 / 0.2).
name: cross_right_fast
world:
  size_m: [10.0, 4.0]
  movers:
    - name: walker
      radius_m: 0.25
      waypoints_m: [[6.0, 0.5], [6.0, 3.5]]
      mode: once
      speed_band_m_s: [0.9, 1.2]
      start_time_s: 9.0
      start_time_jitter_s: 2.0
      offset_jitter_m: [0.5, 0.0]
  knowledge: known
tracking:
  prediction: {cell_m: 0.25, step_s: 0.2, max_speed_m_s: 1.25}
session:
  start: {xy_m: [1.0, 2.0], yaw_rad: 0.0}
  goal_xy_m: [9.0, 2.0]
  timeout_s: 60
