# cross_diagonal_behind.yaml -- diagonal crossing from behind-right at
# 0.8-1.1 m/s. An 8 m x 6 m room; the robot drives (1, 3) -> (7, 3) and a
# faster walker comes from the south-west corner behind the robot's right
# shoulder, heading north-east across its route. The walker starts outside
# the Kinect's view and enters it late (tests the blind flank). Fair: the
# walker overtakes the route point ahead of the robot; a robot that keeps a
# moderate speed or yields is never hit. Predictor bound 1.25 m/s.
name: cross_diagonal_behind
world:
  size_m: [8.0, 6.0]
  movers:
    - name: walker
      radius_m: 0.25
      waypoints_m: [[0.8, 0.6], [6.0, 5.4]]
      mode: once
      speed_band_m_s: [0.8, 1.1]
      start_time_s: 2.0
      start_time_jitter_s: 3.0
      offset_jitter_m: [0.4, 0.0]
  knowledge: known
tracking:
  prediction: {cell_m: 0.25, step_s: 0.2, max_speed_m_s: 1.25}
session:
  start: {xy_m: [1.0, 3.0], yaw_rad: 0.0}
  goal_xy_m: [7.0, 3.0]
  timeout_s: 50
