# floors/home.yaml -- a 10 m x 8 m flat: a hallway 1.0 m clear along the middle,
# living room and kitchen to the south (joined by a 1.2 m opening), two bedrooms
# and a bathroom to the north; every door 0.8 m clear. Furniture leaves narrow
# gaps: 0.65 m between sofa and coffee table and between armchair and bookshelf
# (the robot is 0.36 m across), chairs round the dining table. A home robot
# drives slower (0.35 m/s); the tour visits every room twice and threads the
# sofa gap (15 goals, about 100 m: > 5 min).
name: floors_home
world:
  size_m: [10.0, 8.0]
  walls:
    - {start_m: [0, 4.45], end_m: [2.55, 4.45]}
    - {start_m: [3.45, 4.45], end_m: [7.55, 4.45]}
    - {start_m: [8.45, 4.45], end_m: [10, 4.45]}
    - {start_m: [0, 5.55], end_m: [2.05, 5.55]}
    - {start_m: [2.95, 5.55], end_m: [5.55, 5.55]}
    - {start_m: [6.45, 5.55], end_m: [7.25, 5.55]}
    - {start_m: [8.15, 5.55], end_m: [10, 5.55]}
    - {start_m: [6, 0], end_m: [6, 1.45]}
    - {start_m: [6, 2.75], end_m: [6, 4.45]}
    - {start_m: [5, 5.55], end_m: [5, 8]}
    - {start_m: [7, 5.55], end_m: [7, 8]}
  boxes:
    - {name: sofa, center_m: [2, 0.55], size_m: [2.2, 0.9, 0.8]}
    - {name: coffee_table, center_m: [2, 1.9], size_m: [1, 0.5, 0.45]}
    - {name: armchair, center_m: [4.4, 0.9], size_m: [0.8, 0.8, 0.8]}
    - {name: bookshelf, center_m: [5.65, 3.6], size_m: [0.5, 1.2, 1.8]}
    - {name: tv_stand, center_m: [2, 4.15], size_m: [1.6, 0.4, 0.6]}
    - {name: counter, center_m: [9.7, 2.2], size_m: [0.6, 3, 0.9]}
    - {name: dining_table, center_m: [7.6, 1.8], size_m: [1.2, 0.8, 0.75]}
    - {name: bed_1, center_m: [1.2, 7], size_m: [1.6, 2, 0.5]}
    - {name: wardrobe, center_m: [4.5, 7.7], size_m: [1, 0.6, 2]}
    - {name: toilet, center_m: [6.5, 7.65], size_m: [0.4, 0.6, 0.5]}
    - {name: bed_2, center_m: [9, 7], size_m: [1.4, 2, 0.5]}
    - {name: desk, center_m: [7.5, 7.65], size_m: [0.8, 0.6, 0.75]}
  cylinders:
    - {center_m: [7.25, 1.15], radius_m: 0.2, height_m: 0.9}
    - {center_m: [7.25, 2.45], radius_m: 0.2, height_m: 0.9}
    - {center_m: [7.95, 1.15], radius_m: 0.2, height_m: 0.9}
    - {center_m: [7.95, 2.45], radius_m: 0.2, height_m: 0.9}
    - {name: plant, center_m: [0.4, 3.2], radius_m: 0.25, height_m: 1.2}
  knowledge: known
nav:
  max_speed_m_s: 0.35
session:
  start: {xy_m: [0.6, 5.0], yaw_rad: 0.0}
  goals_xy_m:
    - [3.8, 2.9]
    - [7.7, 6.6]
    - [8.4, 3.6]
    - [3.2, 6.6]
    - [2, 1.3]
    - [6, 6.6]
    - [8.4, 3.6]
    - [0.6, 5]
    - [7.7, 6.6]
    - [3.8, 2.9]
    - [3.2, 6.6]
    - [9.4, 5]
    - [6, 6.6]
    - [4.6, 2]
    - [0.6, 5]
  timeout_s: 1200
  seed: 17
output:
  dir: runs/floors/home
anticipation:
  look:
    occluded_only: true  # looks at openings only (docs/navigation.md, "Looks on floor plans")
