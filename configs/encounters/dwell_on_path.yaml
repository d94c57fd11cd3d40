# dwell_on_path.yaml -- a walker who stops on the path for several seconds
# (behaviour: dwell). A 10 m x 4 m hall; the robot drives (1, 2) -> (9, 2). A
# walker comes from the north wall, stops right on the robot's route (its
# waypoint 1, at y = 2) for 5 s, then walks on to the south wall. Start 2-5 s,
# crossing point x = 4-5 m. Tests: a standing person inside the Kinect's 0.8 m
# blind range when the robot comes close; the robot must wait at a distance or
# go around, and expect the walker to leave.
name: dwell_on_path
world:
  size_m: [10.0, 4.0]
  movers:
    - name: stopper
      radius_m: 0.25
      waypoints_m: [[4.5, 3.5], [4.5, 2.0], [4.5, 0.5]]
      mode: once
      behaviour: dwell
      dwell: {at: [1], duration_s: 5.0}
      speed_band_m_s: [0.4, 0.7]
      start_time_s: 2.0
      start_time_jitter_s: 3.0
      offset_jitter_m: [0.5, 0.0]
  knowledge: known
session:
  start: {xy_m: [1.0, 2.0], yaw_rad: 0.0}
  goal_xy_m: [9.0, 2.0]
  timeout_s: 60
