# demo.yaml -- the README's main job. An 8 m x 6 m office with desks, a shelf,
# a pillar and a round table; the robot crosses it diagonally from (1, 1) to
# (7, 5) while two people walk back and forth across its path (one along
# x = 3.4 m, one along y = 3.9 m). The Kalman tracker follows them, the Markov
# predictor forecasts where they intrude into the planned path, and the robot
# slows down, speeds up or replans locally. About 25 s of simulated time.
# walker_a (0.25 m/s, from t = 4 s) reaches the robot's route at x = 3.4 m just
# as the robot does and stays inside the Kinect's 57-degree field of view; a
# perpendicular walker faster than v_robot * tan(28.5 deg) = 0.27 m/s would stay
# on a constant bearing outside it until too late (see README, "Limits").
name: demo
description: office room with static furniture and two movers crossing the path
world:
  size_m: [8.0, 6.0]
  resolution_m: 0.05
  enclose: true
  boxes:
    - {name: desk_north, center_m: [2.5, 4.5], size_m: [1.2, 0.6, 0.75]}
    - {name: desk_south, center_m: [5.5, 1.5], size_m: [1.2, 0.6, 0.75]}
    - {name: shelf, center_m: [6.8, 3.0], size_m: [0.4, 1.2, 1.8]}
  cylinders:
    - {name: pillar, center_m: [4.0, 3.0], radius_m: 0.25, height_m: 2.5}
    - {name: round_table, center_m: [1.5, 2.8], radius_m: 0.35, height_m: 0.75}
  movers:
    - name: walker_a
      radius_m: 0.25
      waypoints_m: [[3.4, 0.7], [3.4, 5.3]]
      speed_m_s: 0.25
      mode: pingpong
      start_time_s: 4.0
    - name: walker_b
      radius_m: 0.25
      waypoints_m: [[0.8, 3.9], [6.0, 3.9]]
      speed_m_s: 0.4
      mode: pingpong
      start_time_s: 2.0
  knowledge: known
session:
  start: {xy_m: [1.0, 1.0], yaw_rad: 0.0}
  goal_xy_m: [7.0, 5.0]
  timeout_s: 60
  control_rate_hz: 30
  seed: 2
output:
  dir: runs/demo
  plot: true
