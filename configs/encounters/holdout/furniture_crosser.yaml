# furniture_crosser.yaml -- held out: never tuned on. A 10 m x 7 m room with
# two cabinets either side of the robot's route (1, 3.5) -> (9, 3.5). A walker
# steps out from behind the south cabinet and crosses north at 0.4-0.8 m/s and turns away west,
# starting 3-6 s in, while another walks a slow loop round the north-east
# corner of the room. Tests: a short-range crosser out of a furniture
# occlusion, with a second track in view that is not in the way.
name: furniture_crosser
world:
  size_m: [10.0, 7.0]
  boxes:
    - {name: cabinet_south, center_m: [4.5, 1.6], size_m: [1.6, 0.8, 1.2]}
    - {name: cabinet_north, center_m: [6.0, 5.6], size_m: [1.6, 0.8, 1.2]}
  movers:
    - name: crosser
      radius_m: 0.25
      waypoints_m: [[4.5, 0.6], [5.9, 0.8], [5.9, 4.6], [2.5, 5.0]]
      mode: once
      speed_band_m_s: [0.4, 0.8]
      start_time_s: 3.0
      start_time_jitter_s: 3.0
      offset_jitter_m: [0.3, 0.0]
    - name: strolling
      radius_m: 0.25
      waypoints_m: [[7.5, 6.3], [9.3, 6.3], [9.3, 4.8], [7.5, 4.8]]
      mode: loop
      speed_band_m_s: [0.3, 0.5]
      start_time_s: 0.0
      start_time_jitter_s: 2.0
      offset_jitter_m: [0.2, 0.2]
  knowledge: known
session:
  start: {xy_m: [1.0, 3.5], yaw_rad: 0.0}
  goal_xy_m: [9.0, 3.5]
  timeout_s: 60
