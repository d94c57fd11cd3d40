# head_on_corridor_2m.yaml -- head-on in a corridor 2.0 m wide (wall to wall).
# The robot drives along the corridor axis (1, 1.1) -> (11, 1.1); a walker
# comes the other way at 0.5-0.8 m/s, roughly along the axis too (lane offset
# up to 0.3 m either side), starting 0-3 s in. Neither can pass without one
# moving aside: the walker (scripted) never does, so the robot must yield to
# the side with room (0.75 m beside a centred walker, for a 0.36 m robot).
name: head_on_corridor_2m
world:
  size_m: [12.0, 2.2]
  movers:
    - name: walker
      radius_m: 0.25
      waypoints_m: [[11.2, 1.1], [0.8, 1.1]]
      mode: once
      speed_band_m_s: [0.5, 0.8]
      start_time_jitter_s: 3.0
      offset_jitter_m: [0.0, 0.3]
  knowledge: known
session:
  start: {xy_m: [1.0, 1.1], yaw_rad: 0.0}
  goal_xy_m: [11.0, 1.1]
  timeout_s: 60
