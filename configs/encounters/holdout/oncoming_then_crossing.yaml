# oncoming_then_crossing.yaml -- held out: never tuned on. A 12 m x 5 m hall;
# the robot drives (1, 2.5) -> (11, 2.5). A walker comes head-on at
# 0.5-0.9 m/s in a lane up to 0.6 m off the robot's axis, and a second one
# crosses from the south at 0.5-0.9 m/s near x = 7-8 m a few seconds later,
# so the robot meets the second while still recovering from the first.
# Tests: two decisions in a row, and not stepping aside into the next
# walker's line.
name: oncoming_then_crossing
world:
  size_m: [12.0, 5.0]
  movers:
    - name: oncoming
      radius_m: 0.25
      waypoints_m: [[11.3, 2.5], [0.7, 2.5]]
      mode: once
      speed_band_m_s: [0.5, 0.9]
      start_time_s: 1.0
      start_time_jitter_s: 2.0
      offset_jitter_m: [0.0, 0.6]
    - name: crosser
      radius_m: 0.25
      waypoints_m: [[7.5, 0.4], [7.5, 4.6]]
      mode: once
      speed_band_m_s: [0.5, 0.9]
      start_time_s: 8.0
      start_time_jitter_s: 3.0
      offset_jitter_m: [0.5, 0.0]
  knowledge: known
session:
  start: {xy_m: [1.0, 2.5], yaw_rad: 0.0}
  goal_xy_m: [11.0, 2.5]
  timeout_s: 60
