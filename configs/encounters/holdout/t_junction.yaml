# t_junction.yaml -- held out: never tuned on. A T-junction: the robot drives
# east along a 2.4 m corridor (y 0-2.4) in a 12 m x 7 m floor, (1, 1.2) ->
# (11, 1.2); a side corridor 2.0 m wide opens north at x = 5-7 m. A walker
# comes south down the side corridor at 0.6-1.0 m/s and crosses the main
# corridor to its south wall, starting 3-6 s in. The side walls hide each
# from the other until the robot is near the opening. Tests: a crosser out
# of an occlusion in a corridor, and yielding without leaving the corridor.
name: t_junction
world:
  size_m: [12.0, 7.0]
  boxes:
    - {name: block_west, center_m: [2.5, 4.7], size_m: [5.0, 4.6, 1.0]}
    - {name: block_east, center_m: [9.5, 4.7], size_m: [5.0, 4.6, 1.0]}
  movers:
    - name: walker
      radius_m: 0.25
      waypoints_m: [[6.0, 6.5], [6.0, 0.4]]
      mode: once
      speed_band_m_s: [0.6, 1.0]
      start_time_s: 3.0
      start_time_jitter_s: 3.0
      offset_jitter_m: [0.5, 0.0]
  knowledge: known
session:
  start: {xy_m: [1.0, 1.2], yaw_rad: 0.0}
  goal_xy_m: [11.0, 1.2]
  timeout_s: 60
