# cross_left_slow.yaml -- perpendicular crossing from the robot's left at
# 0.3-0.6 m/s. A 10 m x 4 m hall; the robot drives (1, 2) -> (9, 2) and one
# walker crosses its route once at x = 4.7-5.3 m from the north wall to the
# south wall, starting 5-7 s in, timed to reach the route when the robot
# does (a robot blind to it would touch it on most seeds).
# Tests: slow crossing seen early; the robot can slow down or let it pass.
name: cross_left_slow
world:
  size_m: [10.0, 4.0]
  movers:
    - name: walker
      radius_m: 0.25
      waypoints_m: [[5.0, 3.5], [5.0, 0.5]]
      mode: once
      speed_band_m_s: [0.3, 0.6]
      start_time_s: 5.0
      start_time_jitter_s: 2.0
      offset_jitter_m: [0.3, 0.0]
  knowledge: known
session:
  start: {xy_m: [1.0, 2.0], yaw_rad: 0.0}
  goal_xy_m: [9.0, 2.0]
  timeout_s: 60
