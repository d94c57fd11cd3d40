"""The serial drive bridge: protocol codec, the serial drive base (host side) and
the simulator served as a virtual motor base (device side, HIL)."""
