# ROS map_server map of floors/warehouse.yaml: 480 x 320 px at 0.05 m, 0 = occupied, 254 = free
image: warehouse.pgm
resolution: 0.05
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
