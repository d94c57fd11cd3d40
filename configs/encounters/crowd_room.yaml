# crowd_room.yaml -- a light crowd: five walkers on varied loops in a
# furnished 10 m x 8 m room (desks, a shelf, a pillar). The robot crosses the
# room diagonally (1, 1) -> (9, 7). Walkers: two rectangle loops of different
# sizes, a back-and-forth along the room, a triangle, and a slow one going
# round the pillar; speeds 0.3-0.9 m/s, start times and small route shifts
# vary per seed. Loops turn corners, some out of the Kinect's view.
name: crowd_room
world:
  size_m: [10.0, 8.0]
  boxes:
    - {name: desk_a, center_m: [2.5, 6.5], size_m: [1.4, 0.7, 0.75]}
    - {name: desk_b, center_m: [7.5, 1.5], size_m: [1.4, 0.7, 0.75]}
    - {name: shelf, center_m: [9.4, 4.0], size_m: [0.4, 1.6, 1.8]}
  cylinders:
    - {name: pillar, center_m: [5.0, 4.0], radius_m: 0.3, height_m: 2.5}
  movers:
    - name: loop_big
      radius_m: 0.25
      waypoints_m: [[1.2, 2.5], [8.2, 2.5], [8.2, 5.5], [1.2, 5.5]]
      mode: loop
      speed_band_m_s: [0.5, 0.9]
      start_time_jitter_s: 4.0
      offset_jitter_m: [0.2, 0.2]
    - name: loop_small
      radius_m: 0.25
      waypoints_m: [[6.0, 3.0], [7.8, 3.0], [7.8, 6.8], [6.0, 6.8]]
      mode: loop
      speed_band_m_s: [0.4, 0.7]
      start_time_jitter_s: 4.0
      offset_jitter_m: [0.2, 0.2]
    - name: pacer
      radius_m: 0.25
      waypoints_m: [[0.8, 4.0], [4.0, 4.0]]
      mode: pingpong
      speed_band_m_s: [0.3, 0.6]
      start_time_jitter_s: 3.0
      offset_jitter_m: [0.0, 0.4]
    - name: triangle
      radius_m: 0.25
      waypoints_m: [[3.0, 1.0], [6.0, 1.2], [4.0, 3.0]]
      mode: loop
      speed_band_m_s: [0.4, 0.8]
      start_time_jitter_s: 4.0
      offset_jitter_m: [0.2, 0.1]
    - name: round_pillar
      radius_m: 0.25
      waypoints_m: [[4.0, 3.0], [6.0, 3.0], [6.0, 5.0], [4.0, 5.0]]
      mode: loop
      speed_band_m_s: [0.3, 0.5]
      start_time_s: 1.0
      start_time_jitter_s: 4.0
  knowledge: known
session:
  start: {xy_m: [1.0, 1.0], yaw_rad: 0.6}
  goal_xy_m: [9.0, 7.0]
  timeout_s: 90
