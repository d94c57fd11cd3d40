# narrow_passage.yaml -- a wall splits the room with one 0.7 m gap, 0.34 m wider
# than the robot (0.36 m across; walls extend half their thickness past their
# end points, so the segments below end 5 cm short of the gap's edges). The
# planner's potential keeps the midpoint in the middle of the gap; the local
# controller's repulsion is balanced between the two door posts, so the robot
# threads it without touching.
name: narrow_passage
world:
  size_m: [8.0, 6.0]
  walls:
    - {name: wall_south, start_m: [4.0, 0.0], end_m: [4.0, 2.6], thickness_m: 0.1}
    - {name: wall_north, start_m: [4.0, 3.4], end_m: [4.0, 6.0], thickness_m: 0.1}
  boxes:
    - {name: crate, center_m: [2.5, 4.5], size_m: [0.8, 0.8, 0.6]}
  knowledge: known
nav:
  max_speed_m_s: 0.4
session:
  start: {xy_m: [1.0, 1.0], yaw_rad: 0.0}
  goal_xy_m: [7.0, 5.0]
  timeout_s: 60
output:
  dir: runs/narrow_passage
