"""The serial drive base: :class:`apfnav.robot.drive.DriveBase` over the apfnav protocol.

Works over any pyserial URL (``serial.serial_for_url``): a device path
(``/dev/ttyUSB0``), a pty path, ``socket://127.0.0.1:PORT``. A background reader
thread runs its own frame parser (``read(in_waiting or 1)``; ``inter_byte_timeout``
is not used -- it is VTIME in tenths of a second), answers nothing itself, and keeps
the link state:

* handshake: HELLO -> HELLO_REPLY (version, mode, rates checked) -> CONFIGURE -> ACK,
  its state in one :class:`apfnav.bridge.handshake.Handshake` (with the version probe
  that lets the error for an older device name both versions);
* heartbeats every ``heartbeat_interval_s``, echoed by the device;
* link loss: no valid frame for ``link_timeout_s`` => :attr:`SerialDriveBase.link_up`
  is False and :meth:`~SerialDriveBase.latest_feedback` carries ``StatusFlags.LINK_DOWN``
  (not while a lockstep exchange waits for its reply: that wait is bounded by
  ``reply_timeout_s``);
* device vanished (USB unplug: OSError errno 5 from ``in_waiting``; socket closed):
  the port is closed and reopened every ``reconnect_interval_s`` on the same URL until
  it returns (then the handshake runs again) or :meth:`~SerialDriveBase.close` is called.

Counters are in :attr:`SerialDriveBase.stats` (:class:`LinkStats`), and as a JSON-ready
dict for a session summary in :meth:`SerialDriveBase.link_stats`.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import threading
import time
from dataclasses import dataclass

import serial
from apfnav.bridge.errors import PortError, ProtocolMismatch
from apfnav.bridge.handshake import Handshake, version_mismatch_text
from apfnav.bridge.protocol import (
    Ack,
    Configure,
    ErrorCode,
    Feedback,
    FrameDecoder,
    Heartbeat,
    HeartbeatReply,
    Hello,
    HelloReply,
    LinkCounters,
    Message,
    Mode,
    ProtocolError,
    Refuse,
    SeqTracker,
    SetWheels,
    Stop,
    encode,
    velocity_from_mrad_s,
)
from apfnav.robot.drive import (
    DriveBase,
    StatusFlags,
    WheelFeedback,
    WheelParams,
    check_control_rate,
)

_PENDING_RTT = 256
_RTT_SAMPLES = 8192


@dataclass
class LinkStats(LinkCounters):
    """Host-side link counters (a snapshot from :attr:`SerialDriveBase.stats`).

    Attributes
    ----------
    frames_good, crc_errors, cobs_errors, short_frames, oversized, protocol_errors,
    bytes_in, seq_gaps, duplicates, refusals, frames_sent:
        As in :class:`apfnav.bridge.protocol.LinkCounters` (seq_gaps: device frames
        lost; duplicates: device frames received twice or out of order, dropped).
    reconnects: successful handshakes after a link loss.
    link_losses: times the port failed (unplug, socket closed).
    link_down_events: times the link went down (port failed or silent for
        ``link_timeout_s``) after the first handshake.
    link_down_s: total time the link was down after the first handshake (s).
    retransmits: lockstep commands sent again while waiting for their feedback.
    heartbeats_sent, heartbeat_replies: HEARTBEAT frames written (one every
        ``heartbeat_interval_s`` while the link is ready) and HEARTBEAT_REPLY frames
        received (a device answers each one).
    rtt_count, rtt_p50_ms, rtt_p99_ms, rtt_max_ms: wheel command (SET_WHEELS / STOP) to
        the first frame acknowledging it, over the last 8192 commands (ms; nan if none).
    last_error: the last open / handshake error, or None.
    """

    reconnects: int = 0
    link_losses: int = 0
    link_down_events: int = 0
    link_down_s: float = 0.0
    retransmits: int = 0
    heartbeats_sent: int = 0
    heartbeat_replies: int = 0
    rtt_count: int = 0
    rtt_p50_ms: float = math.nan
    rtt_p99_ms: float = math.nan
    rtt_max_ms: float = math.nan
    last_error: str | None = None


def _percentile(sorted_values: list[float], q: float) -> float:
    """Nearest-rank percentile of an ascending list (nan if empty)."""
    if not sorted_values:
        return math.nan
    k = min(len(sorted_values) - 1, max(0, math.ceil(q / 100.0 * len(sorted_values)) - 1))
    return sorted_values[k]


class SerialDriveBase(DriveBase):
    """A motor base on a serial line (or the virtual base on a pty / TCP socket).

    Parameters
    ----------
    url:
        pyserial URL or device path.
    wheel:
        Geometry and encoder of the base (for :meth:`set_twist` and odometry).
    control_rate_hz:
        Control loop rate (Hz), a divisor of 240; in lockstep it must equal the device's.
    baud:
        Baud rate (ignored by ptys and sockets).
    lockstep:
        One command/feedback exchange per :meth:`tick`; the device must be in lockstep.
    link_timeout_s:
        No valid frame for this long => link down (s).
    reconnect_interval_s:
        Delay between attempts to reopen a vanished port (s).
    watchdog_timeout_s, feedback_rate_hz:
        Sent to the device in CONFIGURE (s, Hz).
    heartbeat_interval_s:
        Host heartbeat period (s).
    connect_timeout_s:
        The constructor waits this long for the handshake before raising PortError.
    reply_timeout_s:
        Lockstep: longest wait for the feedback answering a command (s, wall clock). In
        lockstep this, not ``link_timeout_s``, bounds an exchange: the device is silent
        while it steps, and it does not move until it answers.
    retransmit_interval_s:
        Lockstep: resend the same command (same sequence number) after this long (s).
    read_timeout_s:
        Longest blocking read of the reader thread (s); bounds heartbeat jitter.

    Raises
    ------
    PortError
        The port cannot be opened, or no device completes the handshake in time.
    ProtocolMismatch
        The device refused our version, or its mode / control rate differ.
    ValueError
        A parameter out of range (named).
    """

    def __init__(self, url: str, *, wheel: WheelParams = WheelParams(),  # noqa: B008
                 control_rate_hz: float = 30, baud: int = 115200, lockstep: bool = False,
                 link_timeout_s: float = 0.1, reconnect_interval_s: float = 0.2,
                 watchdog_timeout_s: float = 0.5, feedback_rate_hz: float = 50,
                 heartbeat_interval_s: float = 0.02, connect_timeout_s: float = 2.0,
                 reply_timeout_s: float = 1.0, retransmit_interval_s: float = 0.05,
                 read_timeout_s: float = 0.01) -> None:
        check_control_rate(control_rate_hz)
        for name, value in (("link_timeout_s", link_timeout_s),
                            ("reconnect_interval_s", reconnect_interval_s),
                            ("heartbeat_interval_s", heartbeat_interval_s),
                            ("connect_timeout_s", connect_timeout_s),
                            ("reply_timeout_s", reply_timeout_s),
                            ("retransmit_interval_s", retransmit_interval_s),
                            ("read_timeout_s", read_timeout_s)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")
        if not (isinstance(watchdog_timeout_s, (int, float)) and 0.01 <= watchdog_timeout_s <= 60):
            raise ValueError(
                f"watchdog_timeout_s must be in [0.01, 60], got {watchdog_timeout_s!r}")
        if not (isinstance(feedback_rate_hz, (int, float)) and 1 <= feedback_rate_hz <= 1000):
            raise ValueError(f"feedback_rate_hz must be in [1, 1000], got {feedback_rate_hz!r}")
        if not (isinstance(baud, int) and baud > 0):
            raise ValueError(f"baud must be a positive integer, got {baud!r}")
        self.url = url
        self.wheel = wheel
        self.control_rate_hz = control_rate_hz
        self.baud = baud
        self.lockstep = bool(lockstep)
        self.link_timeout_s = float(link_timeout_s)
        self.reconnect_interval_s = float(reconnect_interval_s)
        self.heartbeat_interval_s = float(heartbeat_interval_s)
        self.reply_timeout_s = float(reply_timeout_s)
        self.retransmit_interval_s = float(retransmit_interval_s)
        self.read_timeout_s = float(read_timeout_s)
        self._configure = Configure(round(watchdog_timeout_s * 1000), round(feedback_rate_hz))

        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._wlock = threading.Lock()
        self._seq_lock = threading.Lock()
        self._closing = threading.Event()
        self._port: serial.SerialBase | None = None
        self._decoder = FrameDecoder()
        self._rx_seq = SeqTracker()
        self._tx_seq = 0
        self._hs = Handshake()
        self._last_rx_s = -math.inf
        self._last_hb_s = -math.inf
        self._feedback: WheelFeedback | None = None
        self._t_raw_last: int | None = None
        self._t_offset = 0
        self._cmd = (0.0, 0.0)
        self._last_cmd_sent_s = -math.inf
        self._reply_seq: int | None = None
        self._refused_seq: int | None = None
        self._pending: collections.OrderedDict[int, float] = collections.OrderedDict()
        self._rtt_ms: collections.deque[float] = collections.deque(maxlen=_RTT_SAMPLES)
        self._error: BaseException | None = None
        self._down_since: float | None = None
        self._down_total_s = 0.0
        self._counts = collections.Counter()
        self._next_tick_s: float | None = None
        self._tick_saw_up = True  # the link state the last real-time tick returned with
        self._in_exchange = False  # a lockstep tick is waiting for its reply
        self._last_error_text: str | None = None
        # A link judged silent at the start of a wait may only mean that this process kept
        # the reader thread from running (a long call holding the GIL): a tick waits this
        # long (two blocking reads of the reader) before it believes the silence.
        self._grace_s = 2.0 * self.read_timeout_s

        self._thread: threading.Thread | None = None
        self._open()  # raises PortError naming the port
        self._thread = threading.Thread(target=self._run, name=f"serial-base {url}", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + connect_timeout_s
        with self._cond:
            while not self._hs.ready and self._error is None:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._cond.wait(left)
            error, ready = self._error, self._hs.ready
        if not ready:
            self.close()
            if isinstance(error, ProtocolMismatch):
                raise error
            raise PortError(f"no apfnav device answered on {url!r} within "
                            f"{connect_timeout_s:g} s" + (f" ({error})" if error else ""))

    # -- port --------------------------------------------------------------------------------

    def _open(self) -> None:
        try:
            port = serial.serial_for_url(self.url, baudrate=self.baud,
                                         timeout=min(self.read_timeout_s,
                                                     self.heartbeat_interval_s),
                                         write_timeout=self.link_timeout_s)
        except (OSError, ValueError) as exc:
            raise PortError(f"cannot open serial port {self.url!r}: {exc}") from None
        try:
            port.reset_input_buffer()
        except OSError:
            pass
        with self._lock:
            self._port = port
            self._decoder.reset()
            self._hs.restart()

    def _lose(self, port: serial.SerialBase | None, reason: str) -> None:
        """The port failed: close it; the reader reopens it."""
        with self._cond:
            if port is None or self._port is not port:
                return
            self._port = None
            self._hs.down()
            self._counts["link_losses"] += 1
            self._error = None
            self._cond.notify_all()
        try:
            port.close()
        except OSError:
            pass

    def _write(self, wire: bytes) -> bool:
        with self._wlock:
            port = self._port
            if port is None:
                return False
            try:
                port.write(wire)
            except serial.SerialTimeoutException:
                self._counts["tx_timeouts"] += 1
                return False
            except (OSError, TypeError, AttributeError) as exc:  # closed under us
                self._lose(port, str(exc))
                return False
            self._counts["frames_sent"] += 1
            return True

    def _frame(self, msg: Message) -> tuple[int, bytes]:
        """Number and encode a frame (not written)."""
        with self._seq_lock:
            seq = self._tx_seq
            self._tx_seq = (seq + 1) & 0xFFFF
        wire = encode(msg, seq)
        return seq, wire

    def _send_command(self, msg: Message) -> tuple[int, bytes]:
        seq, wire = self._frame(msg)
        now = time.monotonic()
        with self._lock:
            self._pending[seq] = now
            while len(self._pending) > _PENDING_RTT:
                self._pending.popitem(last=False)
            self._last_cmd_sent_s = now
        self._write(wire)
        return seq, wire

    # -- reader thread -----------------------------------------------------------------------

    def _run(self) -> None:
        while not self._closing.is_set():
            port = self._port
            if port is None:
                with self._lock:
                    self._track_link_locked(time.monotonic())
                if self._closing.wait(self.reconnect_interval_s):
                    break
                try:
                    self._open()
                except PortError as exc:
                    with self._lock:
                        self._counts["open_failures"] += 1
                        self._last_error_text = str(exc)
                continue
            try:
                n = port.in_waiting
                data = port.read(n or 1)
            except (OSError, TypeError, AttributeError) as exc:  # errno 5 on unplug
                self._lose(port, str(exc))
                continue
            now = time.monotonic()
            try:
                if data:
                    self._process(data, now)
                self._housekeeping(port, now)
            except Exception as exc:  # noqa: BLE001 -- the reader must survive anything
                with self._lock:
                    self._counts["reader_errors"] += 1
                    self._last_error_text = f"reader: {exc!r}"
            with self._lock:
                self._track_link_locked(time.monotonic())

    def _track_link_locked(self, now: float) -> None:
        """Account link-down time and events (after the first handshake only)."""
        if not self._hs.had_session:
            return
        up = self._link_up_locked(now)
        if up and self._down_since is not None:
            self._down_total_s += now - self._down_since
            self._down_since = None
        elif not up and self._down_since is None:
            self._down_since = now
            self._counts["link_down_events"] += 1

    def _housekeeping(self, port: serial.SerialBase, now: float) -> None:
        if not self._hs.ready:
            with self._cond:
                if self._hs.probe_expired(now) and self._error is None:
                    self._error = ProtocolMismatch(self._hs.refusal_text(self.url))
                    self._cond.notify_all()
                due = self._hs.hello_due(now)
            if due:
                seq, wire = self._frame(Hello())
                with self._lock:
                    self._hs.hello_sent(seq, now)
                self._write(wire)
            return
        if now - self._last_hb_s >= self.heartbeat_interval_s:
            self._last_hb_s = now
            if self._write(self._frame(Heartbeat(self._tx_seq))[1]):
                self._counts["heartbeats_sent"] += 1
        if now - self._last_rx_s > self.link_timeout_s:
            with self._cond:
                self._cond.notify_all()  # wake a lockstep tick waiting on a dead link

    def _process(self, data: bytes, now: float) -> None:
        for item in self._decoder.feed(data):
            if isinstance(item, ProtocolError):
                if item.code == ErrorCode.BAD_VERSION:
                    with self._cond:
                        self._error = ProtocolMismatch(
                            version_mismatch_text(self.url, item.peer_version)
                            if item.peer_version is not None else
                            f"device on {self.url!r} speaks another protocol version ({item})")
                        self._cond.notify_all()
                continue
            seq, msg = item
            if isinstance(msg, HelloReply):
                self._on_hello_reply(seq, msg, now)
                continue
            if not self._rx_seq.accept(seq):
                continue
            with self._cond:
                self._last_rx_s = now
                if isinstance(msg, Feedback):
                    self._on_feedback(msg, now)
                elif isinstance(msg, Ack):
                    self._ack(msg.acked_seq, now)
                    if self._hs.acked(msg.acked_seq):
                        if self._hs.sessions > 1:
                            self._counts["reconnects"] += 1
                        self._error = None
                elif isinstance(msg, Refuse):
                    probe = self._on_refuse(msg, now)
                    if probe:
                        self._cond.release()
                        try:
                            for version in probe:
                                self._write(self._frame(Hello(version))[1])
                        finally:
                            self._cond.acquire()
                elif isinstance(msg, HeartbeatReply):
                    self._counts["heartbeat_replies"] += 1
                self._cond.notify_all()

    def _on_hello_reply(self, seq: int, msg: HelloReply, now: float) -> None:
        with self._cond:
            if not self._hs.expects_reply():
                return
            self._rx_seq.reset(seq)
            self._last_rx_s = now
            self._t_raw_last = None
            problem = None
            if (msg.mode == Mode.LOCKSTEP) != self.lockstep:
                problem = (f"device on {self.url!r} runs in "
                           f"{'lockstep' if msg.mode == Mode.LOCKSTEP else 'real-time'} mode, "
                           f"host lockstep={self.lockstep}")
            elif self.lockstep and msg.control_rate_hz != round(self.control_rate_hz):
                problem = (f"device on {self.url!r} steps at {msg.control_rate_hz} Hz, "
                           f"host control_rate_hz={self.control_rate_hz}")
            if problem is not None:
                self._error = ProtocolMismatch(problem)
                self._hs.restart(retry_at_s=now + self.reconnect_interval_s)  # retry slowly
                self._cond.notify_all()
                return
            seq_cfg, wire = self._frame(self._configure)
            self._hs.configure_sent(seq_cfg)
        self._write(wire)

    def _on_feedback(self, msg: Feedback, now: float) -> None:
        # unwrap the u32 device clock
        if self._t_raw_last is not None and msg.device_time_us < self._t_raw_last - (1 << 31):
            self._t_offset += 1 << 32
        self._t_raw_last = msg.device_time_us
        self._feedback = WheelFeedback(self._t_offset + msg.device_time_us, msg.ticks_left,
                                       msg.ticks_right, StatusFlags(msg.flags & 0x7F),
                                       msg.gyro_z_rad_s,
                                       velocity_from_mrad_s(msg.velocity_left_mrad_s),
                                       velocity_from_mrad_s(msg.velocity_right_mrad_s))
        self._ack(msg.ack_seq, now)
        self._reply_seq = msg.ack_seq

    def _ack(self, seq: int, now: float) -> None:
        sent = self._pending.pop(seq, None)
        if sent is not None:
            self._rtt_ms.append((now - sent) * 1000.0)

    def _on_refuse(self, msg: Refuse, now: float) -> tuple[int, ...] | None:
        """Account a REFUSE (lock held); the older versions to send a HELLO of, if any."""
        self._counts["refusals"] += 1
        self._refused_seq = msg.refused_seq
        if (msg.refused_seq == self._hs.configure_seq
                and msg.refused_type == Configure.TYPE):
            self._error = ProtocolMismatch(
                f"device on {self.url!r} refused {self._configure} (error {msg.error})")
        if msg.error == ErrorCode.NOT_READY:  # the device restarted: handshake again
            self._hs.restart()
        elif msg.error == ErrorCode.BAD_VERSION:
            if self._hs.probe_running(now):
                return None  # a probe HELLO of another older version: wait for the rest
            probe = self._hs.refused_version(now)
            if not probe:  # nothing older to ask, or the probe was refused too
                self._error = ProtocolMismatch(self._hs.refusal_text(self.url))
            return probe
        return None

    # -- DriveBase ---------------------------------------------------------------------------

    @property
    def link_up(self) -> bool:
        """Handshake done and a valid frame within ``link_timeout_s``."""
        with self._lock:
            return self._link_up_locked(time.monotonic())

    def _link_up_locked(self, now: float) -> bool:
        # during a lockstep exchange the device is busy stepping: its silence is expected
        return (self._port is not None and self._hs.ready
                and (now - self._last_rx_s <= self.link_timeout_s or self._in_exchange))

    def set_wheel_velocities(self, left_rad_s: float, right_rad_s: float) -> None:
        """Command wheel velocities (rad/s; float64 on the wire, limits applied by the device).

        Real time: sent at once (and again by :meth:`tick` each period as keep-alive).
        Lockstep: sent by the next :meth:`tick`.
        """
        for name, v in (("left_rad_s", left_rad_s), ("right_rad_s", right_rad_s)):
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v!r}")
        cmd = (float(left_rad_s), float(right_rad_s))
        with self._lock:
            self._cmd = cmd
        if not self.lockstep:
            self._send_command(SetWheels(*cmd))

    def stop(self) -> None:
        """Zero wheel velocity now (a STOP frame)."""
        with self._lock:
            self._cmd = (0.0, 0.0)
        if self._port is not None:
            self._send_command(Stop())

    def latest_feedback(self) -> WheelFeedback | None:
        """Newest feedback; ``flags`` include LINK_DOWN while the link is down."""
        with self._lock:
            fb = self._feedback
            if fb is None:
                return None
            if not self._link_up_locked(time.monotonic()):
                return dataclasses.replace(fb, flags=fb.flags | StatusFlags.LINK_DOWN)
            return fb

    def tick(self) -> WheelFeedback | None:
        """One control period (see :mod:`apfnav.robot.drive`); never raises on a lost link.

        Lockstep: send the set-point, wait for the FEEDBACK answering it (retransmitting
        every ``retransmit_interval_s``) for at most ``reply_timeout_s``; without an answer
        the latest feedback is returned unchanged (same ``device_time_us``; LINK_DOWN set
        when the link is down). Without a session it sleeps one period and returns.
        Real time: keep-alive re-send, sleep to the next period, latest feedback; the sleep
        ends early when the link goes down during it (``link_up`` false from then on).
        """
        if self.lockstep:
            return self._tick_lockstep()
        return self._tick_realtime()

    def _tick_realtime(self) -> WheelFeedback | None:
        now = time.monotonic()
        period = self.control_period_s
        if now - self._last_cmd_sent_s >= 0.9 * period and self._port is not None:
            self._send_command(SetWheels(*self._cmd))  # keep the watchdog fed
        if self._next_tick_s is None or now - self._next_tick_s > period:
            self._next_tick_s = now
        self._next_tick_s += period
        with self._cond:
            # Sleep to the period's end, but return as soon as a link that was up goes down
            # (no valid frame for link_timeout_s), also when it went down since the last
            # tick returned: the caller stops the wheels then, not up to one period later.
            # A link already reported down sleeps the whole period (no busy loop).
            was_up = self._tick_saw_up
            start = time.monotonic()
            while True:
                now = time.monotonic()
                up = self._link_up_locked(now)
                delay = self._next_tick_s - now
                if delay <= 0 or (was_up and not up and now - start >= self._grace_s):
                    break
                if up:
                    delay = min(delay, max(self._last_rx_s + self.link_timeout_s - now, 0.0)
                                + 1e-4)
                elif was_up:  # down at the tick's start: let the reader catch up first
                    delay = min(delay, self._grace_s - (now - start))
                was_up = was_up or up
                self._cond.wait(delay)
            self._tick_saw_up = up
        return self.latest_feedback()

    def _tick_lockstep(self) -> WheelFeedback | None:
        # A lockstep device only moves when it answers a command, so one that is merely
        # slow (a loaded machine; busy with its step, it answers no heartbeat either) is
        # waited for up to reply_timeout_s whatever link_timeout_s says: skipping an
        # exchange would silently lose a step and the run would no longer reproduce the
        # direct one. A port that fails ends the wait at once (docs/protocol.md section 8).
        with self._lock:
            session = self._port is not None and self._hs.ready
        if not session:
            time.sleep(self.control_period_s)  # pace a caller looping on a dead link
            return self.latest_feedback()
        seq, wire = self._send_command(SetWheels(*self._cmd))
        start = time.monotonic()
        last_tx = start
        with self._cond:
            self._in_exchange = True
            while True:
                if self._reply_seq == seq or self._refused_seq == seq:
                    break
                now = time.monotonic()
                if (now - start >= self.reply_timeout_s or self._port is None
                        or not self._hs.ready):
                    break  # no answer within the budget, or the port failed
                if now - last_tx >= self.retransmit_interval_s:
                    last_tx = now
                    self._counts["retransmits"] += 1
                    self._cond.release()
                    try:
                        self._write(wire)
                    finally:
                        self._cond.acquire()
                    continue
                self._cond.wait(min(self.retransmit_interval_s - (now - last_tx),
                                    self.reply_timeout_s - (now - start)))
            self._in_exchange = False
        return self.latest_feedback()

    def close(self) -> None:
        """Stop the reader and close the port. Idempotent; does not send STOP
        (use the context manager or :meth:`stop` first)."""
        self._closing.set()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=2.0)
        with self._lock:
            port, self._port = self._port, None
            self._hs.down()
        if port is not None:
            try:
                port.close()
            except OSError:
                pass

    # -- counters ----------------------------------------------------------------------------

    @property
    def stats(self) -> LinkStats:
        with self._lock:
            now = time.monotonic()
            d = self._decoder.stats
            rtt = sorted(self._rtt_ms)
            c = self._counts
            down_s = self._down_total_s + (now - self._down_since
                                           if self._down_since is not None else 0.0)
            return LinkStats(
                frames_good=d.frames_good, crc_errors=d.crc_errors, cobs_errors=d.cobs_errors,
                short_frames=d.short_frames, oversized=d.oversized,
                protocol_errors=d.protocol_errors, bytes_in=d.bytes_in,
                seq_gaps=self._rx_seq.gaps, duplicates=self._rx_seq.duplicates,
                refusals=c["refusals"], frames_sent=c["frames_sent"],
                reconnects=c["reconnects"], link_losses=c["link_losses"],
                link_down_events=c["link_down_events"], link_down_s=down_s,
                retransmits=c["retransmits"], heartbeats_sent=c["heartbeats_sent"],
                heartbeat_replies=c["heartbeat_replies"], rtt_count=len(rtt),
                rtt_p50_ms=_percentile(rtt, 50), rtt_p99_ms=_percentile(rtt, 99),
                rtt_max_ms=rtt[-1] if rtt else math.nan,
                last_error=self._last_error_text,
            )

    def link_stats(self) -> dict[str, float | int | bool | str | None]:
        """The link figures for ``summary.json`` (JSON-ready: nan becomes None).

        Keys: ``url``, ``link_up``, ``frames`` (good frames received),
        ``frames_sent``, ``crc_errors``, ``bad_frames`` (COBS, short, oversized,
        protocol errors), ``seq_gaps``, ``duplicates``, ``reconnects``,
        ``link_losses``, ``link_down_events``, ``link_down_s``, ``retransmits``,
        ``heartbeats_sent``, ``heartbeat_replies``, ``rtt_p50_ms``, ``rtt_p99_ms``,
        ``rtt_max_ms``, ``last_error``.
        """
        st = self.stats

        def num(v: float) -> float | None:
            return None if not math.isfinite(v) else float(v)

        return {
            "url": self.url, "link_up": self.link_up,
            "frames": st.frames_good, "frames_sent": st.frames_sent,
            "crc_errors": st.crc_errors,
            "bad_frames": st.cobs_errors + st.short_frames + st.oversized
            + st.protocol_errors,
            "seq_gaps": st.seq_gaps, "duplicates": st.duplicates,
            "reconnects": st.reconnects, "link_losses": st.link_losses,
            "link_down_events": st.link_down_events, "link_down_s": st.link_down_s,
            "retransmits": st.retransmits,
            "heartbeats_sent": st.heartbeats_sent, "heartbeat_replies": st.heartbeat_replies,
            "rtt_p50_ms": num(st.rtt_p50_ms), "rtt_p99_ms": num(st.rtt_p99_ms),
            "rtt_max_ms": num(st.rtt_max_ms), "last_error": st.last_error,
        }

    def rtt_samples_ms(self) -> list[float]:
        """Round-trip times (ms) of the last 8192 wheel commands, oldest first."""
        with self._lock:
            return list(self._rtt_ms)
