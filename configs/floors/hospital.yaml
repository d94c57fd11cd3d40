# floors/hospital.yaml -- a 30 m hospital corridor, 1.5 m clear (walls at
# y = 1.2 and 2.8), with alcoves 1.4 m wide off both sides (five to the south,
# 1.15 m deep; four to the north, 1.35 m deep). Two alcoves hold a cart, two a
# bed or shelf; bins and a sanitiser stand against the corridor walls narrow it
# to about 1.05 m in three places. The tour goes end to end into the alcoves
# (10 goals, about 170 m: > 5 min at 0.5 m/s).
name: floors_hospital
world:
  size_m: [30.0, 4.2]
  walls:
    - {start_m: [0, 1.2], end_m: [2.25, 1.2]}
    - {start_m: [3.75, 1.2], end_m: [8.25, 1.2]}
    - {start_m: [9.75, 1.2], end_m: [14.25, 1.2]}
    - {start_m: [15.75, 1.2], end_m: [20.25, 1.2]}
    - {start_m: [21.75, 1.2], end_m: [26.25, 1.2]}
    - {start_m: [27.75, 1.2], end_m: [30, 1.2]}
    - {start_m: [0, 2.8], end_m: [5.25, 2.8]}
    - {start_m: [6.75, 2.8], end_m: [11.25, 2.8]}
    - {start_m: [12.75, 2.8], end_m: [17.25, 2.8]}
    - {start_m: [18.75, 2.8], end_m: [23.25, 2.8]}
    - {start_m: [24.75, 2.8], end_m: [30, 2.8]}
    - {start_m: [2.25, 0], end_m: [2.25, 1.2]}
    - {start_m: [3.75, 0], end_m: [3.75, 1.2]}
    - {start_m: [8.25, 0], end_m: [8.25, 1.2]}
    - {start_m: [9.75, 0], end_m: [9.75, 1.2]}
    - {start_m: [14.25, 0], end_m: [14.25, 1.2]}
    - {start_m: [15.75, 0], end_m: [15.75, 1.2]}
    - {start_m: [20.25, 0], end_m: [20.25, 1.2]}
    - {start_m: [21.75, 0], end_m: [21.75, 1.2]}
    - {start_m: [26.25, 0], end_m: [26.25, 1.2]}
    - {start_m: [27.75, 0], end_m: [27.75, 1.2]}
    - {start_m: [5.25, 2.8], end_m: [5.25, 4.2]}
    - {start_m: [6.75, 2.8], end_m: [6.75, 4.2]}
    - {start_m: [11.25, 2.8], end_m: [11.25, 4.2]}
    - {start_m: [12.75, 2.8], end_m: [12.75, 4.2]}
    - {start_m: [17.25, 2.8], end_m: [17.25, 4.2]}
    - {start_m: [18.75, 2.8], end_m: [18.75, 4.2]}
    - {start_m: [23.25, 2.8], end_m: [23.25, 4.2]}
    - {start_m: [24.75, 2.8], end_m: [24.75, 4.2]}
  boxes:
    - {name: cart_9, center_m: [9, 0.35], size_m: [0.9, 0.5, 1]}
    - {name: cart_21, center_m: [21, 0.35], size_m: [0.9, 0.5, 1]}
    - {name: bed_12, center_m: [12, 3.85], size_m: [1, 0.5, 0.6]}
    - {name: shelf_24, center_m: [24, 3.85], size_m: [1, 0.5, 1.2]}
  cylinders:
    - {name: bin_13, center_m: [13.5, 1.45], radius_m: 0.2, height_m: 0.75}
    - {name: bin_19, center_m: [19.5, 2.55], radius_m: 0.2, height_m: 0.75}
    - {name: sanitiser_26, center_m: [26, 1.45], radius_m: 0.15, height_m: 0.75}
  knowledge: known
nav:
  max_speed_m_s: 0.5
session:
  start: {xy_m: [0.8, 2.0], yaw_rad: 0.0}
  goals_xy_m:
    - [27, 0.75]
    - [6, 3.4]
    - [21, 0.95]
    - [3, 0.75]
    - [24, 3.2]
    - [9, 0.95]
    - [29.2, 2]
    - [12, 3.2]
    - [15, 0.75]
    - [0.8, 2]
  timeout_s: 900
  seed: 15
output:
  dir: runs/floors/hospital
anticipation:
  look:
    occluded_only: true  # looks at openings only (docs/navigation.md, "Looks on floor plans")
