# patrol.yaml -- a guard patrols a square loop (2,2)-(6,2)-(6,6)-(2,6) at
# 0.5 m/s while the robot shuttles across the room three times. Every lap adds
# transitions to the Markov chain, so the predicted intrusions at the loop's
# corners get sharper than a constant-velocity guess as the session goes on.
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
  start: {xy_m: [0.8, 4.0], yaw_rad: 0.0}
  goals_xy_m: [[7.2, 4.0], [0.8, 4.5], [7.2, 4.0]]
  timeout_s: 150
  seed: 5
output:
  dir: runs/patrol
