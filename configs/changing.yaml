# changing.yaml -- the map changes mid-run. A wall with two doors splits the
# room; the robot heads for the near door (A), which closes at t = 4 s while
# the robot is on its way. The Kinect sees the new panel, the costmap's
# version changes, the planner replans through door B. The robot's prior map
# is the initial one (door A open).
name: changing
world:
  size_m: [8.0, 6.0]
  walls:
    - {name: wall_1, start_m: [4.0, 0.0], end_m: [4.0, 1.2]}
    - {name: wall_2, start_m: [4.0, 2.2], end_m: [4.0, 3.8]}
    - {name: wall_3, start_m: [4.0, 4.8], end_m: [4.0, 6.0]}
  changes:
    - at_s: 4.0
      add_box: {name: door_a, center_m: [4.0, 1.7], size_m: [0.1, 1.0, 1.0]}
  knowledge: known
nav:
  replan: {on_blocked: true, on_map_change: true}
session:
  start: {xy_m: [1.0, 1.7], yaw_rad: 0.0}
  goal_xy_m: [7.0, 1.7]
  timeout_s: 60
output:
  dir: runs/changing
