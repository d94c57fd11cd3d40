"""Device side of the protocol as firmware would run it, backed by any DriveBase.

Transport-free: :meth:`VirtualFirmware.receive` takes the bytes that arrived,
:meth:`VirtualFirmware.poll` advances time; both return the bytes to send. The
server in :mod:`apfnav.bridge.virtual_base` moves bytes between this and a pty or TCP
socket. Nothing here raises on bad input: it is counted and skipped, and a
command with a valid CRC that cannot be executed is answered with REFUSE.

Time model (``docs/protocol.md`` section "Time and lockstep")
------------------------------------------------------------
* real time: the motor base is ticked once per control period of the wall
  clock (``now_s`` passed in); feedback is sent at ``feedback_rate_hz`` and in
  reply to every wheel command.
* lockstep: each new SET_WHEELS applies the velocities, ticks the base exactly
  once and replies with the feedback of that tick (ArduPilot SITL's
  ``frame_count`` idea), so a run over the link reproduces a direct run.

The device clock ``device_us`` counts control periods ticked (integer
microseconds, ``round(ticks * 1e6 / control_rate_hz)``). The command watchdog
compares it with the device clock at the last wheel command: once
``device_us - last_cmd_us >= watchdog_timeout_us`` the base is stopped (before
the next tick) and WATCHDOG_TRIPPED is reported until the next wheel command.
In lockstep the device clock only advances with commands, so the watchdog
cannot trip there (a silent host freezes the simulation, which is equally safe).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from apfnav.bridge.protocol import (
    DEVICE_TO_HOST,
    PROTOCOL_VERSION,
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
    velocity_to_mrad_s,
    wrap_i32,
    wrap_u32,
)
from apfnav.robot.drive import DriveBase, StatusFlags, WheelFeedback, check_control_rate

WATCHDOG_MS_RANGE = (10, 60_000)
FEEDBACK_HZ_RANGE = (1, 1000)
MAX_CATCH_UP_TICKS = 8
"""Real time: at most this many control periods are ticked per poll; a base that falls
further behind the wall clock is re-anchored (counted in ``overruns``)."""


@dataclass
class FirmwareStats(LinkCounters):
    """Device-side counters: the link's (its frame decoder counts into this object
    directly) plus commands executed, control ticks, watchdog trips and overruns."""

    commands: int = 0
    ticks: int = 0
    watchdog_trips: int = 0
    overruns: int = 0


class VirtualFirmware:
    """The firmware state machine of a motor base on a serial line.

    Parameters
    ----------
    base:
        Motor model: any :class:`apfnav.robot.drive.DriveBase` (the simulated base). Its
        ``control_rate_hz`` is the device's control rate.
    lockstep:
        Advance one control period per SET_WHEELS exchange instead of the wall clock.
    watchdog_timeout_s:
        Default command watchdog timeout (s); a CONFIGURE overrides it per session.
    feedback_rate_hz:
        Default feedback rate (Hz, real time only).
    """

    def __init__(self, base: DriveBase, *, lockstep: bool = False,
                 watchdog_timeout_s: float = 0.5, feedback_rate_hz: float = 50.0) -> None:
        check_control_rate(base.control_rate_hz, "base.control_rate_hz")
        wd_ms = watchdog_timeout_s * 1000.0
        if not (math.isfinite(wd_ms) and WATCHDOG_MS_RANGE[0] <= wd_ms <= WATCHDOG_MS_RANGE[1]):
            raise ValueError(
                f"watchdog_timeout_s must be in [0.01, 60], got {watchdog_timeout_s!r}")
        if not (math.isfinite(feedback_rate_hz)
                and FEEDBACK_HZ_RANGE[0] <= feedback_rate_hz <= FEEDBACK_HZ_RANGE[1]):
            raise ValueError(f"feedback_rate_hz must be in [1, 1000], got {feedback_rate_hz!r}")
        self.base = base
        self.lockstep = bool(lockstep)
        self._default_wd_us = round(wd_ms) * 1000
        self._default_fb_hz = int(round(feedback_rate_hz))
        self.stats = FirmwareStats()
        self._decoder = FrameDecoder(stats=self.stats)
        self._rx_seq = SeqTracker()
        self._tx_seq = 0
        self._session = False
        self._wd_us = self._default_wd_us
        self._fb_hz = self._default_fb_hz
        self._last_cmd_us = 0
        self._tripped = False
        self._last_cmd_seq = 0
        self._last_reply: Message | None = None
        self._last_reply_seq = -1
        self._t0_wall: float | None = None
        self._ticks_anchor = 0
        self._next_fb_wall: float | None = None
        self._vel_sample: WheelFeedback | None = None
        self._velocity_rad_s: tuple[float, float] | None = None

    # -- state -------------------------------------------------------------------------------

    @property
    def device_us(self) -> int:
        """Device clock (us): control periods ticked, ``round(ticks * 1e6 / rate)``."""
        return round(self.stats.ticks * 1e6 / self.base.control_rate_hz)

    @property
    def session_open(self) -> bool:
        """True after a HELLO with the right version."""
        return self._session

    def flags(self) -> StatusFlags:
        fb = self.base.latest_feedback()
        flags = StatusFlags(fb.flags) if fb is not None else StatusFlags.NONE
        flags &= ~StatusFlags.LINK_DOWN
        if self._tripped:
            flags |= StatusFlags.WATCHDOG_TRIPPED
        return flags

    @property
    def velocity_rad_s(self) -> tuple[float, float] | None:
        """Measured wheel velocities (left, right) in rad/s, or None before the base has
        produced two feedback samples.

        The base's own ``velocity_*_rad_s`` when it reports them; otherwise, like the C
        firmware, from the encoders: ``wrap_i32(ticks_k - ticks_{k-1}) * rad_per_tick /
        (t_k - t_{k-1})`` over the base's last two feedback samples (for the simulated
        base one sampling period, ``1 / feedback_rate_hz`` of the motor model)."""
        return self._velocity_rad_s

    def _sample_velocity(self) -> None:
        fb = self.base.latest_feedback()
        if fb is None:
            return
        if fb.velocity_left_rad_s is not None and fb.velocity_right_rad_s is not None:
            self._velocity_rad_s = (fb.velocity_left_rad_s, fb.velocity_right_rad_s)
            return
        prev = self._vel_sample
        if prev is not None and fb.device_time_us == prev.device_time_us:
            return  # no new sample this control period
        if prev is not None and fb.device_time_us > prev.device_time_us:
            k = self.base.wheel.rad_per_tick / ((fb.device_time_us - prev.device_time_us) * 1e-6)
            self._velocity_rad_s = (wrap_i32(fb.ticks_left - prev.ticks_left) * k,
                                    wrap_i32(fb.ticks_right - prev.ticks_right) * k)
        self._vel_sample = fb

    def feedback_message(self) -> Feedback:
        """The FEEDBACK of the base's latest sample; ``gyro_z_rad_s`` is the motor model's
        (None, sent as NaN, when it has no gyro); the wheel velocities are
        :attr:`velocity_rad_s` in mrad/s (absent before there is an estimate)."""
        fb = self.base.latest_feedback()
        if fb is None:
            t_us, left, right, gyro = self.device_us, 0, 0, None
        else:
            t_us, left, right = fb.device_time_us, fb.ticks_left, fb.ticks_right
            gyro = fb.gyro_z_rad_s
        vel = self._velocity_rad_s or (None, None)
        return Feedback(wrap_u32(t_us), wrap_i32(left), wrap_i32(right), int(self.flags()),
                        self._last_cmd_seq, gyro, velocity_to_mrad_s(vel[0]),
                        velocity_to_mrad_s(vel[1]))

    # -- bytes in / out ----------------------------------------------------------------------

    def _send(self, msg: Message) -> bytes:
        self.stats.frames_sent += 1
        wire = encode(msg, self._tx_seq)
        self._tx_seq = (self._tx_seq + 1) & 0xFFFF
        return wire

    def _refuse(self, seq: int, msg_type: int, code: ErrorCode) -> bytes:
        self.stats.refusals += 1
        return self._send(Refuse(seq & 0xFFFF, msg_type & 0xFF, int(code)))

    def receive(self, data: bytes, now_s: float) -> bytes:
        """Process received bytes; return the reply bytes. Never raises on bad input."""
        out = bytearray()
        for item in self._decoder.feed(data):
            if isinstance(item, ProtocolError):
                out += self._refuse(item.seq, item.msg_type, item.code)
                continue
            seq, msg = item
            out += self._handle(seq, msg, now_s)
        self.stats.seq_gaps, self.stats.duplicates = self._rx_seq.gaps, self._rx_seq.duplicates
        return bytes(out)

    def _handle(self, seq: int, msg: Message, now_s: float) -> bytes:
        if msg.TYPE in DEVICE_TO_HOST:
            return self._refuse(seq, msg.TYPE, ErrorCode.WRONG_DIRECTION)
        if isinstance(msg, Hello):
            self._rx_seq.reset(seq)
            self._session = True
            self._wd_us = self._default_wd_us
            self._fb_hz = self._default_fb_hz
            self._next_fb_wall = None
            self._last_reply, self._last_reply_seq = None, -1
            return self._send(HelloReply(PROTOCOL_VERSION,
                                         Mode.LOCKSTEP if self.lockstep else Mode.REALTIME,
                                         self._wd_us // 1000, self._fb_hz,
                                         int(round(self.base.control_rate_hz))))
        if not self._rx_seq.accept(seq):
            # A retransmitted wheel command in lockstep gets the same reply again (no step),
            # under a new sequence number: frames sent since would make the old one stale.
            if self.lockstep and seq == self._last_reply_seq and self._last_reply is not None:
                return self._send(self._last_reply)
            return b""
        if isinstance(msg, Heartbeat):
            return self._send(HeartbeatReply(msg.token, int(self.flags())))
        if not self._session:
            return self._refuse(seq, msg.TYPE, ErrorCode.NOT_READY)
        if isinstance(msg, Configure):
            lo, hi = WATCHDOG_MS_RANGE
            flo, fhi = FEEDBACK_HZ_RANGE
            if not (lo <= msg.watchdog_timeout_ms <= hi and flo <= msg.feedback_rate_hz <= fhi):
                return self._refuse(seq, msg.TYPE, ErrorCode.OUT_OF_RANGE)
            self._wd_us = msg.watchdog_timeout_ms * 1000
            self._fb_hz = msg.feedback_rate_hz
            self._next_fb_wall = None
            return self._send(Ack(seq, msg.TYPE))
        if isinstance(msg, Stop):
            self._command(seq, None)
            reply = Ack(seq, msg.TYPE)
            self._last_reply, self._last_reply_seq = reply, seq
            return self._send(reply)
        if isinstance(msg, SetWheels):
            if self.flags() & StatusFlags.MOTOR_FAULT:
                return self._refuse(seq, msg.TYPE, ErrorCode.MOTOR_FAULT)
            try:
                self._command(seq, (msg.left_rad_s, msg.right_rad_s))
            except ValueError:  # the motor model rejected the values
                return self._refuse(seq, msg.TYPE, ErrorCode.OUT_OF_RANGE)
            if self.lockstep:
                self._tick()
            reply = self.feedback_message()
            self._last_reply, self._last_reply_seq = reply, seq
            return self._send(reply)
        return self._refuse(seq, msg.TYPE, ErrorCode.UNKNOWN_TYPE)  # pragma: no cover

    def _command(self, seq: int, wheels_rad_s: tuple[float, float] | None) -> None:
        """Apply SET_WHEELS (velocities) or STOP (None) exactly as the host called them."""
        if wheels_rad_s is None:
            self.base.stop()
        else:
            self.base.set_wheel_velocities(*wheels_rad_s)
        self.stats.commands += 1
        self._last_cmd_seq = seq
        self._last_cmd_us = self.device_us
        self._tripped = False

    def _tick(self) -> None:
        if not self._tripped and self.device_us - self._last_cmd_us >= self._wd_us:
            self._tripped = True
            self.stats.watchdog_trips += 1
            self.base.stop()
        self.base.tick()
        self.stats.ticks += 1
        self._sample_velocity()

    # -- time --------------------------------------------------------------------------------

    def poll(self, now_s: float) -> bytes:
        """Real time: tick the base up to the wall clock and send due feedback."""
        if self.lockstep:
            return b""
        if self._t0_wall is None:
            self._t0_wall = now_s
            self._ticks_anchor = self.stats.ticks
        due = self._ticks_anchor + int((now_s - self._t0_wall) * self.base.control_rate_hz)
        behind = due - self.stats.ticks
        if behind > MAX_CATCH_UP_TICKS:
            self.stats.overruns += 1
            self._t0_wall = now_s
            self._ticks_anchor = self.stats.ticks + MAX_CATCH_UP_TICKS
            behind = MAX_CATCH_UP_TICKS
        for _ in range(max(behind, 0)):
            self._tick()
        if not self._session:
            return b""
        period = 1.0 / self._fb_hz
        if self._next_fb_wall is None:
            self._next_fb_wall = now_s
        if now_s >= self._next_fb_wall:
            self._next_fb_wall += period
            if self._next_fb_wall < now_s:  # fell behind: do not burst
                self._next_fb_wall = now_s + period
            return self._send(self.feedback_message())
        return b""

    def next_deadline_s(self, now_s: float) -> float:
        """Wall time of the next tick or feedback (real time); ``inf`` in lockstep."""
        if self.lockstep or self._t0_wall is None:
            return math.inf if self.lockstep else now_s
        next_tick = self._t0_wall + (self.stats.ticks + 1 - self._ticks_anchor) \
            / self.base.control_rate_hz
        if self._session and self._next_fb_wall is not None:
            return min(next_tick, self._next_fb_wall)
        return next_tick
