# cross_diagonal_front.yaml -- diagonal crossing from ahead-left at 0.4-0.8 m/s.
# An 8 m x 6 m room; the robot drives (1, 3) -> (7, 3) and the walker walks
# once from the north-east corner region to the south-west, crossing the
# robot's route at about 45 degrees, coming towards it. Start 1-4 s, route
# shifted by up to 0.5 m. Tests: a crosser whose motion has a component
# towards the robot (a head-on share), visible early.
name: cross_diagonal_front
world:
  size_m: [8.0, 6.0]
  movers:
    - name: walker
      radius_m: 0.25
      waypoints_m: [[6.5, 5.3], [2.0, 0.8]]
      mode: once
      speed_band_m_s: [0.4, 0.8]
      start_time_s: 1.0
      start_time_jitter_s: 3.0
      offset_jitter_m: [0.5, 0.1]
  knowledge: known
session:
  start: {xy_m: [1.0, 3.0], yaw_rad: 0.0}
  goal_xy_m: [7.0, 3.0]
  timeout_s: 50
