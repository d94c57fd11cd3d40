# u_trap.yaml -- the classic trap for potential fields. A U-shaped wall opens
# towards the robot on the straight line to the goal: plain APF gradient
# descent settles inside the U (a local minimum); the bidirectional-APF midpoint
# planner puts its first midpoint beside the U and drives around it.
# Try `--set nav.planner=apf` to watch the baseline fail (exit 1, no path).
name: u_trap
world:
  size_m: [8.0, 6.0]
  walls:
    - {name: u_back, start_m: [4.6, 1.6], end_m: [4.6, 4.4], thickness_m: 0.15}
    - {name: u_top, start_m: [3.0, 4.4], end_m: [4.6, 4.4], thickness_m: 0.15}
    - {name: u_bottom, start_m: [3.0, 1.6], end_m: [4.6, 1.6], thickness_m: 0.15}
  knowledge: known
session:
  start: {xy_m: [1.0, 3.0], yaw_rad: 0.0}
  goal_xy_m: [7.0, 3.0]
  timeout_s: 60
output:
  dir: runs/u_trap
