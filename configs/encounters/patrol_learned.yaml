# patrol_learned.yaml -- the patrol case: the Markov chain learns the route
# before the encounter. A guard walks a 4 m x 3 m rectangle loop
# (2, 2)-(6, 2)-(6, 5)-(2, 5) at 0.7-0.8 m/s (about 19 s a lap) in an
# 8 m x 7 m room. The robot's first two legs run outside the loop, east along
# the bottom and north up the right side, with the guard in and out of view
# for a lap or two; only the third leg, back across the room diagonally,
# crosses the guard's loop (twice), timed (start 4-7 s) so that the guard,
# on its second lap, reaches the first crossing near the robot.
# Tests: prediction from learned lanes.
name: patrol_learned
world:
  size_m: [8.0, 7.0]
  movers:
    - name: guard
      radius_m: 0.25
      waypoints_m: [[2.0, 2.0], [6.0, 2.0], [6.0, 5.0], [2.0, 5.0]]
      mode: loop
      speed_band_m_s: [0.7, 0.8]
      start_time_s: 4.0
      start_time_jitter_s: 3.0
  knowledge: known
session:
  start: {xy_m: [0.8, 0.8], yaw_rad: 0.0}
  goals_xy_m: [[7.2, 0.8], [7.2, 6.2], [0.8, 0.8]]
  timeout_s: 90
