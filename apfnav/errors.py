"""Exceptions the CLI turns into exit code 2 (bad input)."""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: a config, a map file, a port. The message names the file,
    line and key (or the port) so the CLI can print it as it is."""
