# doorway.yaml -- a walker steps out of a doorway at short range. A 10 m x 5 m
# floor: a corridor (y < 3) runs under a room (y > 3) whose wall has a 1.0 m
# door at x = 4.5-5.5 m. The robot drives along the corridor (1, 1.5) ->
# (9, 1.5); the walker leaves the room through the door and crosses the
# corridor to its south wall at 0.5-0.8 m/s, starting 4-6 s in, so it
# emerges when the robot is 1-3 m from the door. Tests: occlusion by the door
# frame; the robot must not wait on the walker's line or speed into it.
name: doorway
world:
  size_m: [10.0, 5.0]
  walls:
    - {name: wall_west, start_m: [0.0, 3.0], end_m: [4.5, 3.0]}
    - {name: wall_east, start_m: [5.5, 3.0], end_m: [10.0, 3.0]}
  movers:
    - name: walker
      radius_m: 0.25
      waypoints_m: [[5.0, 4.3], [5.0, 3.0], [5.0, 0.5]]
      mode: once
      speed_band_m_s: [0.5, 0.8]
      start_time_s: 4.0
      start_time_jitter_s: 2.0
      offset_jitter_m: [0.15, 0.0]
  knowledge: known
session:
  start: {xy_m: [1.0, 1.5], yaw_rad: 0.0}
  goal_xy_m: [9.0, 1.5]
  timeout_s: 50
