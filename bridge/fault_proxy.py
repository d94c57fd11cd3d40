"""A TCP proxy on 127.0.0.1 that injects link faults, for fault-injection tests and
the faults benchmark.

It sits between a :class:`apfnav.bridge.serial_base.SerialDriveBase` (which connects to
:attr:`FaultProxy.url`) and a device served on a TCP port (``apfnav virtual-base CONFIG
--link tcp:PORT``). Each byte crossing it, in either direction, is independently
corrupted (one random bit flipped), dropped or duplicated with the configured
probabilities, and each chunk is delayed by a uniform draw; :meth:`FaultProxy.cut`
closes both connections at once (a pulled cable). Randomness comes from the NumPy
Generator passed in. It never listens or connects anywhere but 127.0.0.1.

Every frame the host sends is decoded from the bytes *before* any fault and kept
with its arrival time in :attr:`FaultProxy.host_frames`, so a test can see when the
host commanded the wheels to stop.

When the device side closes (the device process died), the host's connection is
kept open by default (``hold=True``): the host sees a port on which nothing answers,
as with a USB adapter whose board lost power. Bytes it sends are recorded and
discarded. A new host connection tries the device again.
"""

from __future__ import annotations

import heapq
import itertools
import select
import socket
import threading
import time
from dataclasses import dataclass

import numpy as np
from apfnav.bridge.protocol import FrameDecoder, Message, SetWheels, Stop

_CHUNK = 4096


@dataclass
class FaultRates:
    """Per-byte fault probabilities and the per-chunk delay range.

    Attributes
    ----------
    corrupt: probability that a byte has one random bit flipped.
    drop: probability that a byte is dropped.
    duplicate: probability that a byte is sent twice.
    delay_s: (low, high) uniform delay of each chunk (s); order is kept.
    """

    corrupt: float = 0.0
    drop: float = 0.0
    duplicate: float = 0.0
    delay_s: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("corrupt", "drop", "duplicate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {v!r}")
        lo, hi = self.delay_s
        if not 0.0 <= lo <= hi:
            raise ValueError(f"delay_s must be 0 <= low <= high, got {self.delay_s!r}")


def apply_faults(data: bytes, rates: FaultRates, rng: np.random.Generator) -> bytes:
    """``data`` with each byte corrupted / dropped / duplicated independently."""
    if not data or (rates.corrupt == 0 and rates.drop == 0 and rates.duplicate == 0):
        return data
    arr = np.frombuffer(data, dtype=np.uint8).copy()
    n = arr.size
    flip = rng.random(n) < rates.corrupt
    if flip.any():
        arr[flip] ^= (1 << rng.integers(0, 8, int(flip.sum()))).astype(np.uint8)
    keep = rng.random(n) >= rates.drop
    reps = keep.astype(np.int64) + (keep & (rng.random(n) < rates.duplicate))
    return np.repeat(arr, reps).tobytes()


class FaultProxy:
    """Proxy ``127.0.0.1:<port>`` -> ``127.0.0.1:upstream_port`` with injected faults.

    Parameters
    ----------
    upstream_port: the device's TCP port on 127.0.0.1.
    rng: the NumPy Generator for the fault draws.
    rates: initial fault rates (both directions); change them with :meth:`set_rates`.
    hold: keep the host connected when the device side closes (see the module doc).

    Attributes
    ----------
    host_frames: ``(monotonic time s, seq, message)`` of every frame the host sent.
    cuts: times :meth:`cut` was called; device_closes: device-side closes seen.
    """

    def __init__(self, upstream_port: int, rng: np.random.Generator, *,
                 rates: FaultRates | None = None, hold: bool = True) -> None:
        self.upstream_port = int(upstream_port)
        self.rng = rng
        self.rates = rates or FaultRates()
        self.hold = hold
        self.host_frames: list[tuple[float, int, Message]] = []
        self.cuts = 0
        self.device_closes = 0
        self._decoder = FrameDecoder()
        self._lock = threading.Lock()
        self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._server.bind(("127.0.0.1", 0))
        self._server.listen(1)
        self.port = self._server.getsockname()[1]
        self._host: socket.socket | None = None
        self._dev: socket.socket | None = None
        self._queue: list[tuple[float, int, str, bytes]] = []  # (release, n, to, data)
        self._order = itertools.count()
        self._last_release = {"host": 0.0, "dev": 0.0}
        self._cut_requested = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fault-proxy", daemon=True)

    @property
    def url(self) -> str:
        """pyserial URL for the host: ``socket://127.0.0.1:PORT``."""
        return f"socket://127.0.0.1:{self.port}"

    def start(self) -> FaultProxy:
        self._thread.start()
        return self

    def set_rates(self, rates: FaultRates) -> None:
        with self._lock:
            self.rates = rates

    def cut(self) -> None:
        """Close both connections now (the host sees the port vanish)."""
        with self._lock:
            self._cut_requested = True

    def stops_after(self, t_s: float) -> list[float]:
        """Times (monotonic s) of the host's wheel-stop commands sent after ``t_s``: STOP
        frames and zero SET_WHEELS."""
        with self._lock:
            frames = list(self.host_frames)
        return [t for t, _, m in frames if t >= t_s and _is_stop(m)]

    def first_stop_after(self, t_s: float) -> float | None:
        """Time of the host's first wheel-stop command after ``t_s`` that is followed by
        no non-zero wheel command (None if the host never stopped for good)."""
        with self._lock:
            frames = [(t, m) for t, _, m in self.host_frames
                      if t >= t_s and isinstance(m, (Stop, SetWheels))]
        first = None
        for t, m in frames:
            if _is_stop(m):
                first = t if first is None else first
            else:
                first = None
        return first

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        for s in (self._host, self._dev, self._server):
            if s is not None:
                s.close()

    def __enter__(self) -> FaultProxy:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- loop ----------------------------------------------------------------------------

    def _drop(self, which: str) -> None:
        sock = self._host if which == "host" else self._dev
        if sock is not None:
            sock.close()
        if which == "host":
            self._host = None
        else:
            self._dev = None
        self._queue = [q for q in self._queue if q[2] != which]

    def _connect_device(self) -> None:
        try:
            self._dev = socket.create_connection(("127.0.0.1", self.upstream_port), timeout=1.0)
            self._dev.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        except OSError:
            self._dev = None

    def _enqueue(self, to: str, data: bytes, now: float) -> None:
        with self._lock:
            rates = self.rates
        data = apply_faults(data, rates, self.rng)
        if not data:
            return
        lo, hi = rates.delay_s
        delay = float(self.rng.uniform(lo, hi)) if hi > 0 else 0.0
        release = max(now + delay, self._last_release[to])
        self._last_release[to] = release
        heapq.heappush(self._queue, (release, next(self._order), to, data))

    def _flush(self, now: float) -> None:
        while self._queue and self._queue[0][0] <= now:
            _, _, to, data = heapq.heappop(self._queue)
            sock = self._host if to == "host" else self._dev
            if sock is None:
                continue
            try:
                sock.sendall(data)
            except OSError:
                self._drop(to)

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                cut, self._cut_requested = self._cut_requested, False
            if cut:
                self.cuts += 1
                self._drop("host")
                self._drop("dev")
            socks = [self._server] + [s for s in (self._host, self._dev) if s is not None]
            wait = 0.02
            if self._queue:
                wait = min(wait, max(self._queue[0][0] - time.monotonic(), 0.0))
            ready, _, _ = select.select(socks, [], [], wait)
            now = time.monotonic()
            if self._server in ready:
                conn, _ = self._server.accept()
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self._drop("host")
                self._drop("dev")
                self._host = conn
                self._decoder.reset()
                self._connect_device()
                if self._dev is None and not self.hold:
                    self._drop("host")
            if self._host is not None and self._host in ready:
                try:
                    data = self._host.recv(_CHUNK)
                except OSError:
                    data = b""
                if not data:
                    self._drop("host")
                    self._drop("dev")
                else:
                    frames = [item for item in self._decoder.feed(data)
                              if isinstance(item, tuple)]
                    with self._lock:
                        self.host_frames.extend((now, seq, m) for seq, m in frames)
                    if self._dev is not None:
                        self._enqueue("dev", data, now)
            if self._dev is not None and self._dev in ready:
                try:
                    data = self._dev.recv(_CHUNK)
                except OSError:
                    data = b""
                if not data:
                    self.device_closes += 1
                    self._drop("dev")
                    if not self.hold:
                        self._drop("host")
                else:
                    self._enqueue("host", data, now)
            self._flush(time.monotonic())


def _is_stop(m: Message) -> bool:
    return isinstance(m, Stop) or (isinstance(m, SetWheels) and m.left_rad_s == 0.0
                                   and m.right_rad_s == 0.0)
