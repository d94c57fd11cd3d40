# kidnapped.yaml -- issue 9: the robot drives the office floor of floors/office.yaml
# and at t = 40 s is picked up and put down in another room (teleported: the
# wheels do not turn, odometry sees nothing). The particle filter notices that
# the scan no longer fits the map (lost_beam_fit), restarts with global
# localization over the free space, and must find itself again before the
# tour goes on: the robot stops, turns on the spot until the filter has converged
# again (localization.relocalize), then replans and resumes. summary.json:
# localization_lost_events, localization_recoveries, localization_recovery_events,
# localization_error_m.
#
# The floor is floors/office.yaml with one change: the tall cabinets (0.5 m x 1 m)
# stand at a different place in each room. On the original floor the six rooms are
# copies of one another (translated, or turned by 180 degrees), so no scan taken
# inside a room can tell which room it is: a global search there converges to any
# of six equally good answers. Real offices differ from room to room; this one does,
# and the room the robot is put down in has a second pillar no other room has; the
# north-west room, the south-east one turned by 180 degrees, has no cabinet (with
# cabinets 0.2 m apart the search converged on the wrong one of the two).
name: kidnapped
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
    - {center_m: [0.4, 2.4], size_m: [0.5, 1, 1.8]}     # 2.4 m from the outer wall
    - {center_m: [2.335, 9.55], size_m: [1.4, 0.7, 0.75]}
    - {center_m: [7, 0.45], size_m: [1.4, 0.7, 0.75]}
    - {center_m: [5.07, 1.6], size_m: [0.5, 1, 1.8]}    # 1.6 m
    - {center_m: [7, 9.55], size_m: [1.4, 0.7, 0.75]}
    - {center_m: [8.93, 7.4], size_m: [0.5, 1, 1.8]}    # 2.6 m
    - {center_m: [11.665, 0.45], size_m: [1.4, 0.7, 0.75]}
    - {center_m: [9.73, 3.0], size_m: [0.5, 1, 1.8]}    # 3.0 m
    - {center_m: [11.665, 9.55], size_m: [1.4, 0.7, 0.75]}
    - {center_m: [13.6, 8.8], size_m: [0.5, 1, 1.8]}    # 1.2 m
  cylinders:
    - {center_m: [4.22, 3.8], radius_m: 0.2, height_m: 0.75}
    - {center_m: [0.45, 6.2], radius_m: 0.2, height_m: 0.75}
    - {center_m: [8.88, 3.8], radius_m: 0.2, height_m: 0.75}
    - {center_m: [5.12, 6.2], radius_m: 0.2, height_m: 0.75}
    - {center_m: [13.55, 3.8], radius_m: 0.2, height_m: 0.75}
    - {center_m: [9.78, 6.2], radius_m: 0.2, height_m: 0.75}
    - {center_m: [12.7, 1.2], radius_m: 0.2, height_m: 0.75}   # only this room has it
  knowledge: known
nav:
  max_speed_m_s: 0.5
robot:
  odometry_errors:
    enabled: true
    wheel_diameter_ratio: 1.003
    wheelbase_ratio: 1.01
    slip_turn_per_rad_s: 0.005
  gyro: {enabled: true}
localization:
  kind: amcl
  amcl:
    # tuned for a Kinect-class scan (57 deg, 4 m) on this base (docs/localization.md)
    alpha1: 0.02
    alpha2: 0.02
    alpha3: 0.005     # translation: along a corridor a 57-degree scan cannot correct it
    alpha4: 0.02
    sigma_hit: 0.1
    initial_cov_xx: 0.0025   # the start pose is known to a few cm
    initial_cov_yy: 0.0025
    initial_cov_aa: 0.003
    recovery_alpha_slow: 0.001
    recovery_alpha_fast: 0.1
    lost_likelihood_ratio: 0.5   # the filter's per-beam likelihood falls to half its average
    lost_beam_fit: 0.5           # or half the beams end away from the map's walls
    lost_updates: 3
    max_particles: 20000         # the global search after a kidnap (KLD keeps ~500 when
                                 # converged)
  relocalize: {omega_rad_s: 0.5, min_turn_rad: 6.3, converged_updates: 3, timeout_s: 90}
  kidnap: {at_s: 40.0, xy_m: [11.7, 2.0], yaw_deg: 90.0}
session:
  start: {xy_m: [0.8, 5.0], yaw_rad: 0.0}
  goals_xy_m:
    - [13.2, 5]
    - [2.3, 8]
    - [7, 2]
    - [0.8, 5]
  timeout_s: 300
  stop_on_collision: false
  seed: 10
output:
  dir: runs/kidnapped
