"""Bad-input exceptions of the serial bridge (the CLI maps them to exit code 2).

``bridge`` does not import ``apfnav``; :func:`apfnav.errors.input_error_types` lists
:class:`BridgeInputError` so that the CLI can tell these from bugs.
"""

from __future__ import annotations


class BridgeInputError(Exception):
    """Base of the bridge's bad-input errors: the message names the port or the spec."""


class PortError(BridgeInputError, OSError):
    """A port that cannot be opened, or on which no device answers. Names the port."""


class ProtocolMismatch(BridgeInputError, ValueError):
    """The device speaks another protocol version or runs in another mode / control rate."""


class LinkSpecError(BridgeInputError, ValueError):
    """A device link spec that is neither ``pty`` nor ``tcp:PORT``, or a port that
    cannot be listened on."""
