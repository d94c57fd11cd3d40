# patrol.yaml -- a guard patrols a square loop (2,2)-(6,2)-(6,6)-(2,6) at
# 0.5 m/s while the robot shuttles diagonally through it, corner to corner,
# three times. Every time the guard is in the Kinect's view its track adds
# transitions to the Markov chain (summary.json: tracking.markov_transitions_
# learned, about 80), so the predicted intrusions at the loop's corners get
# sharper than a constant-velocity guess as the session goes on. (A robot
# shuttling parallel to the guard at the same speed would keep it on a constant
# bearing outside the 57-degree field of view and learn almost nothing.)
name: patrol
world:
  size_m: [8.0, 8.0]
  movers:
    - name: guard
      radius_m: 0.25
      waypoints_m: [[2.0, 2.0], [6.0, 2.0], [6.0, 6.0], [2.0, 6.0]]
      speed_m_s: 0.5
      mode: loop
  knowledge: known
tracking:
  prediction: {cell_m: 0.25, step_s: 0.25, horizon_s: 4.0}
session:
  start: {xy_m: [0.8, 0.8], yaw_rad: 0.785}
  goals_xy_m: [[7.2, 7.2], [0.8, 0.8], [7.2, 7.2]]
  timeout_s: 150
  seed: 5
output:
  dir: runs/patrol
