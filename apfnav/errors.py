"""Bad input versus bugs: the exception types the CLI turns into exit code 2.

Library code raises a *bad-input* exception when what the user gave (a config,
a map file, a URDF, a port) is wrong; the message names the file (line and key
where there is one) so the CLI prints it as it is, on one line. Anything else
that escapes a command is a bug: the CLI prints its traceback and exits with
:data:`EXIT_INTERNAL`.

The lower packages (``robot``, ``bridge``, ``nav``, ``tracking``) never import
``apfnav``, so each has its own bad-input type; :func:`input_error_types` is
the one list of them:

* :class:`InputError` -- apfnav's own (config, CLI arguments, URDF);
* :class:`apfnav.nav.maps.MapError` -- map files and map size limits (planning
  size checks raise its subclass :class:`apfnav.nav.planner.PlanTooLarge`);
* :class:`apfnav.bridge.errors.BridgeInputError` -- ports that cannot be opened or
  on which no device answers, protocol mismatches, bad link specs.
"""

from __future__ import annotations

EXIT_OK = 0
"""Success: goal reached, path found, served until interrupted."""
EXIT_FAILED = 1
"""The command ran but failed: timeout, collision, no path, link lost, interrupted."""
EXIT_BAD_INPUT = 2
"""Bad input: one message naming the file (line and key) or the port; no traceback."""
EXIT_INTERNAL = 3
"""Internal error (a bug): the traceback is printed with a request for a bug report."""
EXIT_SIGNAL = 130
"""Interrupted (SIGINT, SIGTERM, SIGHUP) before a session could end cleanly."""


class InputError(ValueError):
    """Bad user input: a config, a map file, a port. The message names the file,
    line and key (or the port) so the CLI can print it as it is."""


def input_error_types() -> tuple[type[BaseException], ...]:
    """Every package's bad-input exception type (imported lazily: only the CLI needs it)."""
    from apfnav.bridge.errors import BridgeInputError
    from apfnav.nav.maps import MapError

    return (InputError, MapError, BridgeInputError)
