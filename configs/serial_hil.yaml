# serial_hil.yaml -- the same kind of session, but the wheels are driven over
# the serial protocol: the session starts the simulated base as a virtual
# motor base behind a pty (`apfnav virtual-base --link pty --lockstep`) and
# talks to it through the serial drive base, one command/feedback exchange
# per control tick (lockstep, so it is deterministic). A reduced Kinect
# resolution keeps it quick.
name: serial_hil
world:
  size_m: [6.0, 5.0]
  boxes:
    - {name: crate, center_m: [3.0, 2.5], size_m: [0.8, 1.2, 0.8]}
  knowledge: known
robot:
  kinect: {width: 160, height: 120}
driver:
  kind: serial
  serial:
    virtual_base: true
    lockstep: true
    baud: 115200
session:
  start: {xy_m: [1.0, 2.5], yaw_rad: 0.0}
  goal_xy_m: [5.0, 2.5]
  timeout_s: 60
output:
  dir: runs/serial_hil
