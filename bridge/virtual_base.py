"""The simulator served as a virtual motor base (hardware in the loop).

:class:`VirtualBase` moves bytes between a link (:class:`apfnav.bridge.links.PtyLink` or
:class:`apfnav.bridge.links.TcpLink`) and the firmware state machine
(:class:`apfnav.bridge.firmware.VirtualFirmware`) backed by any
:class:`apfnav.robot.drive.DriveBase` -- normally :class:`apfnav.robot.sim_base.SimDriveBase`.
One thread, one ``select`` loop: the wait is bounded by the next control tick or
feedback deadline (real time) and by 50 ms so that a stop request is seen promptly.

Example::

    world, sim = make_sim(seed=0)
    with VirtualBase(sim, PtyLink(), lockstep=True) as vb:
        vb.start()
        with SerialDriveBase(vb.url, lockstep=True) as base:
            base.set_wheel_velocities(5.0, 5.0)
            fb = base.tick()
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from types import TracebackType

from apfnav.bridge.errors import LinkSpecError
from apfnav.bridge.firmware import FirmwareStats, VirtualFirmware
from apfnav.bridge.links import PtyLink, TcpLink
from apfnav.robot.drive import DriveBase

MAX_WAIT_S = 0.05


def open_link(spec: str, *, symlink_path: str | None = None) -> PtyLink | TcpLink:
    """Build a device link from ``"pty"`` or ``"tcp:PORT"`` (127.0.0.1 only).

    Raises LinkSpecError (a ValueError) naming the spec when it is neither.
    """
    if spec == "pty":
        return PtyLink(symlink_path)
    if spec.startswith("tcp:"):
        port_text = spec[4:]
        if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
            raise LinkSpecError(f"--link {spec!r}: tcp port must be an integer in [0, 65535]")
        if symlink_path is not None:
            raise LinkSpecError("a symlink path only applies to --link pty")
        return TcpLink(int(port_text))
    raise LinkSpecError(f"--link {spec!r}: expected 'pty' or 'tcp:PORT'")


class VirtualBase:
    """Serve ``base`` over ``link`` with the apfnav drive protocol.

    Parameters
    ----------
    base:
        The motor model (any DriveBase). It is not closed by :meth:`close`.
    link:
        Device end of the byte link; closed by :meth:`close`.
    lockstep, watchdog_timeout_s, feedback_rate_hz:
        See :class:`apfnav.bridge.firmware.VirtualFirmware`.
    clock:
        Wall clock in seconds (``time.monotonic``).
    """

    def __init__(self, base: DriveBase, link: PtyLink | TcpLink, *, lockstep: bool = False,
                 watchdog_timeout_s: float = 0.5, feedback_rate_hz: float = 50.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.firmware = VirtualFirmware(base, lockstep=lockstep,
                                        watchdog_timeout_s=watchdog_timeout_s,
                                        feedback_rate_hz=feedback_rate_hz)
        self.link = link
        self._clock = clock
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """Where the host connects: the pty (or its symlink) path, or ``socket://...``."""
        return self.link.url

    @property
    def stats(self) -> FirmwareStats:
        return self.firmware.stats

    def serve_once(self, max_wait_s: float = MAX_WAIT_S) -> None:
        """One iteration: wait for bytes (bounded), answer them, advance real time."""
        fw = self.firmware
        now = self._clock()
        wait = min(max_wait_s, max(fw.next_deadline_s(now) - now, 0.0))
        data = self.link.receive(wait)
        if data:  # answer first: a due simulation tick must not delay the reply
            reply = fw.receive(data, self._clock())
            if reply:
                self.link.send(reply)
        out = fw.poll(self._clock())
        if out:
            self.link.send(out)

    def serve_forever(self, stop: threading.Event | None = None) -> None:
        """Serve until ``stop`` (or :meth:`close`) is set. KeyboardInterrupt propagates."""
        stop = stop or self._stop
        while not (stop.is_set() or self._stop.is_set()):
            self.serve_once()

    def start(self) -> VirtualBase:
        """Serve on a daemon thread (for tests and benchmarks)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self.serve_forever, name="virtual-base",
                                            daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        """Stop serving and close the link (the host sees the device vanish). Idempotent."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self.link.close()

    def __enter__(self) -> VirtualBase:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
