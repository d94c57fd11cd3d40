# study.yaml -- the comparison study of issue 11: does the paper's method (midpoint
# planner + Markov prediction + avoidance) beat its ablations and the baselines?
#
#   apfnav sweep configs/experiments/study.yaml --out runs/study --workers 2
#   apfnav report runs/study            # table + results.png again, from results.csv
#
# Five variants over the scenario library (20 scenarios), 10 seeds each: 1000 runs.
name: study
description: midpoint + Markov + avoidance against constant velocity, no avoidance, APF, A*
bases:
  # static
  - ../u_trap.yaml
  - ../narrow_passage.yaml
  # changing map
  - ../changing.yaml
  # unknown map (mapped by the Kinect on the way)
  - ../unknown_map.yaml
  # moving obstacles
  - ../demo.yaml
  - ../crossing.yaml
  - ../patrol.yaml
  # the encounter library (configs/encounters/, per-seed walker jitter)
  - ../encounters/corner.yaml
  - ../encounters/cross_diagonal_flank.yaml
  - ../encounters/cross_diagonal_front.yaml
  - ../encounters/cross_left_slow.yaml
  - ../encounters/cross_right_fast.yaml
  - ../encounters/crowd_room.yaml
  - ../encounters/doorway.yaml
  - ../encounters/dwell_on_path.yaml
  - ../encounters/head_on_corridor_2m.yaml
  - ../encounters/head_on_corridor_3m.yaml
  - ../encounters/overtake.yaml
  - ../encounters/patrol_learned.yaml
  - ../encounters/two_walkers.yaml
variants:
  markov: {}                                  # the paper's method (the defaults)
  cv: {tracking.prediction.model: cv}         # constant-velocity prediction instead of Markov
  no_avoidance: {avoidance.enabled: false}    # prediction ignored: plan and follow only
  apf: {nav.planner: apf}                     # classic APF global planner, same controller
  astar: {nav.planner: astar}                 # A* global planner, same controller
set:
  robot.kinect.width: 320                     # 320x240: a quarter of the pixels, same FOV
  robot.kinect.height: 240
  output.plot: false                          # per-run session.png off (apfnav run redraws one)
seeds: 10
