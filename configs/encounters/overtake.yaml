# overtake.yaml -- overtaking a slower walker in a corridor 3.0 m wide. The
# walker starts 1.5-2.5 m ahead of the robot and walks the same way at
# 0.2-0.3 m/s, near the corridor axis (up to 0.3 m off it), to the far end.
# The robot (0.5 m/s) must pass it with clearance: trailing it at its speed
# takes longer than the 40 s timeout, passing takes about 25 s. Tests: pass a
# slower walker instead of following it.
name: overtake
world:
  size_m: [12.0, 3.2]
  movers:
    - name: stroller
      radius_m: 0.25
      waypoints_m: [[3.0, 1.6], [11.2, 1.6]]
      mode: once
      speed_band_m_s: [0.2, 0.3]
      offset_jitter_m: [0.3, 0.3]
  knowledge: known
session:
  start: {xy_m: [1.0, 1.6], yaw_rad: 0.0}
  goal_xy_m: [10.5, 1.6]
  timeout_s: 40
