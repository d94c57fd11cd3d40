# floors/office.yaml -- a 14 m x 10 m office: an east-west corridor 1.2 m clear
# (walls at y = 4.35 and 5.65, 0.1 m thick) with three rooms on each side; every
# door is 0.9 m clear (wall segments end 0.5 m either side of the door centre and
# extend 0.05 m past their end points). Each room has a desk at its back wall, a
# tall cabinet and a plant. The tour visits the six rooms twice in a zig-zag
# order (16 goals, about 145 m of path: > 5 min at 0.5 m/s). Issue 14's scenario.
# Also valid with --set world.knowledge=unknown.
name: floors_office
world:
  size_m: [14.0, 10.0]
  walls:
    - {start_m: [0, 4.35], end_m: [1.8, 4.35]}
    - {start_m: [2.8, 4.35], end_m: [6.5, 4.35]}
    - {start_m: [7.5, 4.35], end_m: [11.2, 4.35]}
    - {start_m: [12.2, 4.35], end_m: [14, 4.35]}
    - {start_m: [0, 5.65], end_m: [1.8, 5.65]}
    - {start_m: [2.8, 5.65], end_m: [6.5, 5.65]}
    - {start_m: [7.5, 5.65], end_m: [11.2, 5.65]}
    - {start_m: [12.2, 5.65], end_m: [14, 5.65]}
    - {start_m: [4.67, 0], end_m: [4.67, 4.3]}
    - {start_m: [4.67, 5.7], end_m: [4.67, 10]}
    - {start_m: [9.33, 0], end_m: [9.33, 4.3]}
    - {start_m: [9.33, 5.7], end_m: [9.33, 10]}
  boxes:
    - {center_m: [2.335, 0.45], size_m: [1.4, 0.7, 0.75]}
    - {center_m: [0.4, 2.4], size_m: [0.5, 1, 1.8]}
    - {center_m: [2.335, 9.55], size_m: [1.4, 0.7, 0.75]}
    - {center_m: [4.27, 7.6], size_m: [0.5, 1, 1.8]}
    - {center_m: [7, 0.45], size_m: [1.4, 0.7, 0.75]}
    - {center_m: [5.07, 2.4], size_m: [0.5, 1, 1.8]}
    - {center_m: [7, 9.55], size_m: [1.4, 0.7, 0.75]}
    - {center_m: [8.93, 7.6], size_m: [0.5, 1, 1.8]}
    - {center_m: [11.665, 0.45], size_m: [1.4, 0.7, 0.75]}
    - {center_m: [9.73, 2.4], size_m: [0.5, 1, 1.8]}
    - {center_m: [11.665, 9.55], size_m: [1.4, 0.7, 0.75]}
    - {center_m: [13.6, 7.6], size_m: [0.5, 1, 1.8]}
  cylinders:
    - {center_m: [4.22, 3.8], radius_m: 0.2, height_m: 0.75}
    - {center_m: [0.45, 6.2], radius_m: 0.2, height_m: 0.75}
    - {center_m: [8.88, 3.8], radius_m: 0.2, height_m: 0.75}
    - {center_m: [5.12, 6.2], radius_m: 0.2, height_m: 0.75}
    - {center_m: [13.55, 3.8], radius_m: 0.2, height_m: 0.75}
    - {center_m: [9.78, 6.2], radius_m: 0.2, height_m: 0.75}
  knowledge: known
nav:
  max_speed_m_s: 0.5
session:
  start: {xy_m: [0.8, 5.0], yaw_rad: 0.0}
  goals_xy_m:
    - [2.3, 2]
    - [2.3, 8]
    - [7, 8]
    - [7, 2]
    - [11.7, 2]
    - [11.7, 8]
    - [13.2, 5]
    - [7, 2]
    - [2.3, 8]
    - [11.7, 2]
    - [2.3, 2]
    - [11.7, 8]
    - [7, 8]
    - [13.2, 5]
    - [2.3, 2]
    - [0.8, 5]
  timeout_s: 900
  seed: 14
output:
  dir: runs/floors/office
anticipation:
  look:
    occluded_only: true  # looks at openings only (docs/navigation.md, "Looks on floor plans")
