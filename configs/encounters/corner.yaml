# corner.yaml -- a walker appears from behind a corner. An L-shaped corridor
# 2.0 m wide around a solid block (x < 6, y > 2) in an 8 m x 8 m square: the
# robot drives east along the bottom leg and turns north, (1, 1) -> (7, 7);
# the walker comes south down the right leg and turns west along the bottom,
# at 0.5-0.8 m/s, starting 5-7 s in, timed to reach the corner when
# the robot does. The block hides each from the other
# until they are 2-3 m apart near the corner. Tests: a walker appearing at
# short range out of an occlusion, head-on around a bend.
name: corner
world:
  size_m: [8.0, 8.0]
  boxes:
    - {name: block, center_m: [3.0, 5.0], size_m: [6.0, 6.0, 1.0]}
  movers:
    - name: walker
      radius_m: 0.25
      waypoints_m: [[6.6, 7.4], [6.6, 1.0], [0.6, 1.0]]
      mode: once
      speed_band_m_s: [0.5, 0.8]
      start_time_s: 5.0
      start_time_jitter_s: 2.0
      offset_jitter_m: [0.2, 0.2]
  knowledge: known
session:
  start: {xy_m: [1.0, 1.0], yaw_rad: 0.0}
  goal_xy_m: [7.0, 7.0]
  timeout_s: 60
