# crossing.yaml -- a 10 m x 4 m hall crossed by three people at 0.3, 0.5 and
# 0.7 m/s, each walking back and forth across the robot's straight route from
# (1, 2) to (9, 2). The predictor's intrusion times decide whether the robot
# slows down to let one pass or speeds up to pass first. Run it with
# `--set avoidance.enabled=false` to see what happens without prediction.
name: crossing
world:
  size_m: [10.0, 4.0]
  movers:
    - {name: slow, radius_m: 0.25, waypoints_m: [[3.0, 0.6], [3.0, 3.4]], speed_m_s: 0.3,
       mode: pingpong, start_time_s: 0.0}
    - {name: medium, radius_m: 0.25, waypoints_m: [[5.0, 3.4], [5.0, 0.6]], speed_m_s: 0.5,
       mode: pingpong, start_time_s: 2.0}
    - {name: fast, radius_m: 0.25, waypoints_m: [[7.0, 0.6], [7.0, 3.4]], speed_m_s: 0.7,
       mode: pingpong, start_time_s: 5.0}
  knowledge: known
avoidance:
  enabled: true
  lead_time_s: 3.0
  speed_scale_min: 0.3
  speed_scale_max: 1.4
session:
  start: {xy_m: [1.0, 2.0], yaw_rad: 0.0}
  goal_xy_m: [9.0, 2.0]
  timeout_s: 60
  seed: 3
output:
  dir: runs/crossing
