"""The serial drive bridge: protocol codec, the serial drive base (host side) and
the simulator served as a virtual motor base (device side, HIL).

Modules (wire format: ``docs/protocol.md``):

* :mod:`bridge.cobs` -- COBS byte stuffing (0x00 frame delimiter);
* :mod:`bridge.protocol` -- messages, frames (CRC-16/XMODEM), stream decoder, sequence
  accounting; pure Python, no I/O;
* :mod:`bridge.serial_base` -- :class:`~bridge.serial_base.SerialDriveBase`, the
  :class:`robot.drive.DriveBase` over any pyserial URL (reader thread, heartbeats,
  link-loss detection, reconnects, counters);
* :mod:`bridge.firmware` -- the device state machine (watchdog, lockstep, refusals)
  backed by any DriveBase;
* :mod:`bridge.links` -- device-side pty and TCP (127.0.0.1) links;
* :mod:`bridge.virtual_base` -- :class:`~bridge.virtual_base.VirtualBase`, the server
  loop behind ``apfnav virtual-base``.
"""
