# floors/warehouse.yaml -- a 24 m x 16 m warehouse loaded from a ROS map_server
# map (maps/warehouse.yaml + maps/warehouse.pgm, 0.05 m/px, origin at the lower-left
# corner): two blocks of five racks (8.5 m x 1.0 m) with 1.6 m aisles, a 3 m cross
# aisle between the blocks with three pallets in it, and dock equipment on the
# east wall. The tour zig-zags between aisles of both blocks (12 goals, about
# 200 m: > 6 min at 0.5 m/s).
name: floors_warehouse
world:
  enclose: false     # the map has its own outer walls
  map: {file: maps/warehouse.yaml, height_m: 2.0}
  knowledge: known
nav:
  max_speed_m_s: 0.5
session:
  start: {xy_m: [1.0, 1.0], yaw_rad: 0.0}
  goals_xy_m:
    - [6, 3.8]
    - [18, 9]
    - [6, 11.6]
    - [18, 1.2]
    - [12, 6.4]
    - [6, 14.6]
    - [18, 6.4]
    - [6, 1.2]
    - [18, 14.6]
    - [6, 9]
    - [18, 3.8]
    - [1, 1]
  timeout_s: 900
  seed: 18
output:
  dir: runs/floors/warehouse
anticipation:
  look:
    occluded_only: true  # looks at openings only (docs/navigation.md, "Looks on floor plans")
