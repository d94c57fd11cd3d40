"""The host's side of the session handshake, in one owner (docs/protocol.md section 7).

``HELLO -> HELLO_REPLY -> CONFIGURE -> ACK`` makes the link ready. :class:`Handshake`
holds the state of that exchange -- the HELLO in flight, the CONFIGURE in flight,
whether the session is up, how many sessions there were -- and the version probe:

* a device that **refuses** our HELLO with ``BAD_VERSION`` (an older device: it cannot
  say which version it speaks) is sent one HELLO of each older version, newest first;
  the device refuses those of other versions too (ignored while the probe runs) and the
  first HELLO_REPLY that comes back names the device's version, so the error can name
  both;
* without such a reply within :data:`VERSION_PROBE_S` the error says which versions
  were refused.

Pure state, no I/O and no lock: :class:`apfnav.bridge.serial_base.SerialDriveBase`
sends the frames and calls these methods under its own lock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from apfnav.bridge.protocol import PROTOCOL_VERSION

HELLO_RETRY_S = 0.1
"""An unanswered HELLO is sent again after this long (s)."""
VERSION_PROBE_S = 0.3
"""How long (s) to wait for the answer to the older-version HELLOs after a refusal."""


@dataclass
class Handshake:
    """State of the host's handshake with one device.

    Attributes
    ----------
    ready: CONFIGURE acknowledged: commands may flow.
    hello_seq: sequence number of the HELLO in flight, or None (none expected an answer).
    hello_sent_s: monotonic time of the last HELLO (s); in the future to back off.
    configure_seq: sequence number of the CONFIGURE in flight, or None.
    sessions: handshakes completed since construction (> 1: reconnects happened).
    probe_versions: older versions probed after a BAD_VERSION refusal (empty: no probe).
    probe_until_s: end of the version probe (s), or None.
    """

    ready: bool = False
    hello_seq: int | None = None
    hello_sent_s: float = -math.inf
    configure_seq: int | None = None
    sessions: int = 0
    probe_versions: tuple[int, ...] = field(default=())
    probe_until_s: float | None = None

    @property
    def had_session(self) -> bool:
        """A handshake completed at least once (link-down accounting starts then)."""
        return self.sessions > 0

    def restart(self, retry_at_s: float = -math.inf) -> None:
        """Handshake again from HELLO, not before ``retry_at_s`` (s): a reopened port, a
        device that restarted (NOT_READY), or a mismatch to retry slowly."""
        self.ready = False
        self.hello_seq = None
        self.hello_sent_s = retry_at_s

    def down(self) -> None:
        """The port failed or was closed: not ready until the next handshake."""
        self.ready = False

    def hello_due(self, now_s: float) -> bool:
        """Not ready, no version probe running and no HELLO within :data:`HELLO_RETRY_S`."""
        return (not self.ready and self.probe_until_s is None
                and now_s - self.hello_sent_s >= HELLO_RETRY_S)

    def hello_sent(self, seq: int, now_s: float) -> None:
        self.hello_seq, self.hello_sent_s = seq, now_s

    def expects_reply(self) -> bool:
        """A HELLO_REPLY now answers our HELLO (not ready, a HELLO in flight)."""
        return not self.ready and self.hello_seq is not None

    def configure_sent(self, seq: int) -> None:
        self.configure_seq = seq

    def acked(self, seq: int) -> bool:
        """An ACK of ``seq``: True when it completes the handshake (the CONFIGURE's)."""
        if seq == self.configure_seq and not self.ready:
            self.ready = True
            self.sessions += 1
            return True
        return False

    def refused_version(self, now_s: float) -> tuple[int, ...] | None:
        """Our HELLO was refused BAD_VERSION. The first time: start the probe and return the
        older versions to send a HELLO of (may be empty); after that: None (give up)."""
        if self.probe_until_s is not None:
            return None
        self.probe_versions = tuple(range(PROTOCOL_VERSION - 1, 0, -1))
        self.probe_until_s = now_s + VERSION_PROBE_S
        return self.probe_versions

    def probe_running(self, now_s: float) -> bool:
        """The version probe started and has not run out: a BAD_VERSION refusal now answers
        one of its older HELLOs (a device two or more versions back refuses all but its
        own), so the host waits for the other answers instead of giving up."""
        return self.probe_until_s is not None and now_s < self.probe_until_s

    def probe_expired(self, now_s: float) -> bool:
        """The version probe ran out without an answer."""
        return self.probe_until_s is not None and now_s >= self.probe_until_s

    def refusal_text(self, url: str) -> str:
        """The error for a device that refused our version and answered no probe."""
        older = ", ".join(str(v) for v in self.probe_versions)
        tried = f" (nor did it answer a HELLO of version {older})" if older else ""
        return (f"device on {url!r} refused protocol version {PROTOCOL_VERSION}, the version "
                f"this host speaks{tried}: it speaks another version; update its firmware "
                f"or the host")


def version_mismatch_text(url: str, device_version: int) -> str:
    """The error for a device whose HELLO_REPLY carries ``device_version``."""
    older = "device" if device_version < PROTOCOL_VERSION else "host (apfnav)"
    return (f"device on {url!r} speaks protocol version {device_version}, this host speaks "
            f"version {PROTOCOL_VERSION}: update the {older} (docs/protocol.md lists what "
            f"changed)")
