# g_gamma.yaml -- how do the potential's g (source/destination pull) and gamma
# (obstacle push) trade path length against clearance? U = g/D(x,a) + g/D(x,b) - gamma/D(x,c).
#
#   apfnav sweep configs/experiments/g_gamma.yaml --out runs/g_gamma --workers 2
name: g_gamma
bases: [../u_trap.yaml, ../narrow_passage.yaml]
set:
  robot.kinect.width: 320
  robot.kinect.height: 240
  output.plot: false
grid:
  nav.g: [0.5, 1.0, 2.0]
  nav.gamma: [0.5, 1.0, 2.0, 4.0]
seeds: 3
