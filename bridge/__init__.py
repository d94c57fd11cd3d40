"""The serial drive bridge: protocol codec, the serial drive base (host side) and
the simulator served as a virtual motor base (device side, HIL).

Modules (wire format: ``docs/protocol.md``):

* :mod:`apfnav.bridge.cobs` -- COBS byte stuffing (0x00 frame delimiter);
* :mod:`apfnav.bridge.protocol` -- messages, frames (CRC-16/XMODEM), stream decoder, sequence
  accounting; pure Python, no I/O;
* :mod:`apfnav.bridge.serial_base` -- :class:`~apfnav.bridge.serial_base.SerialDriveBase`, the
  :class:`apfnav.robot.drive.DriveBase` over any pyserial URL (reader thread, heartbeats,
  link-loss detection, reconnects, counters);
* :mod:`apfnav.bridge.firmware` -- the device state machine (watchdog, lockstep, refusals)
  backed by any DriveBase;
* :mod:`apfnav.bridge.links` -- device-side pty and TCP (127.0.0.1) links;
* :mod:`apfnav.bridge.virtual_base` -- :class:`~apfnav.bridge.virtual_base.VirtualBase`, the server
  loop behind ``apfnav virtual-base``.
"""
