# floors/holdout/office_b.yaml -- a HOLD-OUT floor: never used to tune navigation,
# only to check fixes made on the library (issue 14). A 12 m x 9 m office with a
# north-south corridor 1.1 m clear (walls at x = 5.4 and 6.6, 0.1 m thick), two
# rooms on each side, doors 0.85 m clear, offset between the two sides; desks,
# cabinets and plants. The tour visits all four rooms and both corridor ends, then
# crosses the floor twice (8 goals, about 70 m).
name: floors_office_b
world:
  size_m: [12.0, 9.0]
  walls:
    - {start_m: [5.4, 0], end_m: [5.4, 1.725]}
    - {start_m: [5.4, 2.675], end_m: [5.4, 6.325]}
    - {start_m: [5.4, 7.275], end_m: [5.4, 9]}
    - {start_m: [6.6, 0], end_m: [6.6, 2.525]}
    - {start_m: [6.6, 3.475], end_m: [6.6, 5.525]}
    - {start_m: [6.6, 6.475], end_m: [6.6, 9]}
    - {start_m: [0, 4.5], end_m: [5.35, 4.5]}
    - {start_m: [6.65, 4.5], end_m: [12, 4.5]}
  boxes:
    - {center_m: [1.5, 0.45], size_m: [1.2, 0.6, 0.75]}
    - {center_m: [1.5, 8.55], size_m: [1.2, 0.6, 0.75]}
    - {center_m: [10.5, 0.45], size_m: [1.2, 0.6, 0.75]}
    - {center_m: [10.5, 8.55], size_m: [1.2, 0.6, 0.75]}
    - {center_m: [0.3, 3.0], size_m: [0.4, 1.0, 1.8]}
    - {center_m: [11.7, 6.0], size_m: [0.4, 1.0, 1.8]}
  cylinders:
    - {center_m: [5.0, 3.9], radius_m: 0.2, height_m: 0.75}
    - {center_m: [7.0, 5.0], radius_m: 0.2, height_m: 0.75}
  knowledge: known
nav:
  max_speed_m_s: 0.5
session:
  start: {xy_m: [6.0, 0.8], yaw_rad: 1.5708}
  goals_xy_m:
    - [2.5, 2.2]
    - [2.5, 6.8]
    - [9.5, 7.0]
    - [9.5, 2.0]
    - [6.0, 8.3]
    - [2.5, 2.2]
    - [9.5, 7.0]
    - [6.0, 0.8]
  timeout_s: 600
  seed: 21
output:
  dir: runs/floors/office_b
anticipation:
  look:
    occluded_only: true  # looks at openings only (docs/navigation.md, "Looks on floor plans")
