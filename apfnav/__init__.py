"""apfnav: the application layer -- config, drive sessions, sweeps and the CLI.

``robot`` (simulator) and ``bridge`` (serial drive bridge) know nothing of
``nav`` (planning, control) or ``tracking`` (moving obstacles); only this
package wires them together.
"""

__version__ = "0.1.0"
