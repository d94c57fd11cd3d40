# two_walkers.yaml -- two walkers at once. A 10 m x 6 m hall; the robot drives
# (1, 3) -> (9, 3). One walker crosses perpendicular from the north at
# 0.4-0.8 m/s near x = 5 m, the other diagonally from the south-east at
# 0.5-0.9 m/s, crossing it near x = 5.5 m; their start times are jittered
# independently, so on some seeds they reach the robot's route together
# and on others one just after the other. Tests: two tracks, two predicted conflicts, one decision.
name: two_walkers
world:
  size_m: [10.0, 6.0]
  movers:
    - name: north
      radius_m: 0.25
      waypoints_m: [[5.0, 5.4], [5.0, 0.6]]
      mode: once
      speed_band_m_s: [0.4, 0.8]
      start_time_s: 4.5
      start_time_jitter_s: 1.5
      offset_jitter_m: [0.4, 0.0]
    - name: southeast
      radius_m: 0.25
      waypoints_m: [[7.5, 0.6], [3.5, 5.4]]
      mode: once
      speed_band_m_s: [0.5, 0.9]
      start_time_s: 5.0
      start_time_jitter_s: 1.5
      offset_jitter_m: [0.4, 0.0]
  knowledge: known
session:
  start: {xy_m: [1.0, 3.0], yaw_rad: 0.0}
  goal_xy_m: [9.0, 3.0]
  timeout_s: 60
