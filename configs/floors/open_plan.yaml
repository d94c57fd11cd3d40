# floors/open_plan.yaml -- a 16 m x 12 m open-plan office: nine desk islands
# (3.2 m x 1.4 m, four desks back to back) in three rows, aisles 1.6 m between the
# rows and 1.9 m between the islands of a row; two chairs (r 0.25 m) on the south
# side of every island leave 1.0 m clear in the aisles; two pillars, a
# kitchenette and a printer shelf. The tour crosses the floor diagonally and
# along the aisles (12 goals, about 150 m: > 5 min at 0.5 m/s).
name: floors_open_plan
world:
  size_m: [16.0, 12.0]
  boxes:
    - {center_m: [2.9, 3], size_m: [3.2, 1.4, 0.75]}
    - {center_m: [8, 3], size_m: [3.2, 1.4, 0.75]}
    - {center_m: [13.1, 3], size_m: [3.2, 1.4, 0.75]}
    - {center_m: [2.9, 6], size_m: [3.2, 1.4, 0.75]}
    - {center_m: [8, 6], size_m: [3.2, 1.4, 0.75]}
    - {center_m: [13.1, 6], size_m: [3.2, 1.4, 0.75]}
    - {center_m: [2.9, 9], size_m: [3.2, 1.4, 0.75]}
    - {center_m: [8, 9], size_m: [3.2, 1.4, 0.75]}
    - {center_m: [13.1, 9], size_m: [3.2, 1.4, 0.75]}
    - {name: kitchenette, center_m: [1.8, 11.6], size_m: [2.8, 0.6, 0.9]}
    - {name: printer_shelf, center_m: [14.6, 11.6], size_m: [1.6, 0.6, 1.8]}
  cylinders:
    - {center_m: [2.1, 1.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [3.7, 1.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [7.2, 1.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [8.8, 1.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [12.3, 1.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [13.9, 1.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [2.1, 4.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [3.7, 4.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [7.2, 4.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [8.8, 4.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [12.3, 4.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [13.9, 4.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [2.1, 7.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [3.7, 7.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [7.2, 7.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [8.8, 7.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [12.3, 7.95], radius_m: 0.25, height_m: 0.9}
    - {center_m: [13.9, 7.95], radius_m: 0.25, height_m: 0.9}
    - {name: pillar_a, center_m: [5.45, 4.5], radius_m: 0.3, height_m: 3}
    - {name: pillar_b, center_m: [10.55, 7.5], radius_m: 0.3, height_m: 3}
  knowledge: known
nav:
  max_speed_m_s: 0.5
session:
  start: {xy_m: [0.8, 1.0], yaw_rad: 0.0}
  goals_xy_m:
    - [15.2, 4.2]
    - [0.8, 7.2]
    - [15.2, 10.8]
    - [0.8, 1]
    - [8, 4.2]
    - [15.2, 1]
    - [8, 10.6]
    - [0.8, 4.2]
    - [15.2, 7.2]
    - [8, 1]
    - [0.8, 10.6]
    - [0.8, 1]
  timeout_s: 900
  seed: 16
output:
  dir: runs/floors/open_plan
anticipation:
  look:
    occluded_only: true  # looks at openings only (docs/navigation.md, "Looks on floor plans")
