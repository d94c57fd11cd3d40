# unknown_map.yaml -- the robot knows nothing of the room in advance: it plans
# a straight line on an empty map, and the costmap fills in from the Kinect as
# it drives (marking hits, clearing along rays). The inner wall and the boxes
# appear as they come into view and each map change triggers a replan.
name: unknown_map
world:
  size_m: [8.0, 6.0]
  walls:
    - {name: inner_wall, start_m: [3.5, 0.0], end_m: [3.5, 3.8], thickness_m: 0.1}
  boxes:
    - {name: cabinet, center_m: [5.5, 4.2], size_m: [0.6, 1.2, 1.2]}
    - {name: crate, center_m: [6.0, 1.8], size_m: [0.6, 0.6, 0.6]}
  knowledge: unknown
nav:
  replan: {on_blocked: true, on_map_change: true}
  replan_rate_hz: 2.0
session:
  start: {xy_m: [1.0, 1.0], yaw_rad: 0.0}
  goal_xy_m: [7.0, 1.0]
  timeout_s: 90
output:
  dir: runs/unknown_map
