# quick.yaml -- a sweep to try the machinery in about a minute: 2 scenarios x 2
# variants x 2 seeds, no camera, 5 s sessions (too short to arrive: the table shows
# honest failures).
#
#   apfnav sweep configs/experiments/quick.yaml --out runs/quick --workers 2
name: quick
bases: [../crossing.yaml, ../u_trap.yaml]
variants:
  full: {}
  off: {avoidance.enabled: false}
set:
  session.timeout_s: 5
  robot.kinect.enabled: false
  output.plot: false
seeds: 2
