"""The virtual base's firmware state machine, transport-free, with an injected clock.

The motor model here (:class:`IntegratingMotor`) is a pure-Python DriveBase that
integrates wheel angles exactly; it stands in for the motors only, so that the protocol
logic (the part under test) can be checked against closed-form answers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.bridge.firmware import VirtualFirmware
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
    Mode,
    Refuse,
    SetWheels,
    Stop,
    encode,
)
from apfnav.robot.drive import DriveBase, StatusFlags, WheelFeedback, WheelParams
from hypothesis import given, settings
from hypothesis import strategies as st
from test_bridge_codec import ANY_MESSAGE
from testkit import raw_wire


class IntegratingMotor(DriveBase):
    """Ideal motors: wheel angle += commanded velocity * period each tick (speed clipped to
    ``max_wheel_speed_rad_s``, no acceleration limit).

    Records ``(device_time_us, kind)`` of every command so tests can read when the
    device stopped the wheels. With ``gyro=True`` the feedback carries the body yaw rate
    of the commanded wheel speeds, ``r (w_r - w_l) / L`` (rad/s), as a gyro would read it.
    """

    def __init__(self, control_rate_hz: float = 60, wheel: WheelParams | None = None,
                 gyro: bool = False) -> None:
        self.wheel = wheel or WheelParams()
        self.gyro = gyro
        self.control_rate_hz = control_rate_hz
        self.n_ticks = 0
        self.angle = [0.0, 0.0]
        self.cmd = (0.0, 0.0)
        self.flags = StatusFlags.NONE
        self.log: list[tuple[int, str, tuple[float, float]]] = []
        self._fb: WheelFeedback | None = None

    @property
    def time_us(self) -> int:
        return round(self.n_ticks * 1e6 / self.control_rate_hz)

    def set_wheel_velocities(self, left_rad_s: float, right_rad_s: float) -> None:
        lim = self.wheel.max_wheel_speed_rad_s  # clipped like any base (the sim does too)
        self.cmd = (min(max(left_rad_s, -lim), lim), min(max(right_rad_s, -lim), lim))
        self.log.append((self.time_us, "set", self.cmd))

    def stop(self) -> None:
        self.cmd = (0.0, 0.0)
        self.log.append((self.time_us, "stop", self.cmd))

    def latest_feedback(self) -> WheelFeedback | None:
        return self._fb

    def tick(self) -> WheelFeedback:
        dt = 1.0 / self.control_rate_hz
        self.angle = [self.angle[0] + self.cmd[0] * dt, self.angle[1] + self.cmd[1] * dt]
        self.n_ticks += 1
        k = 1.0 / self.wheel.rad_per_tick
        yaw_rate = self.wheel.wheels_to_twist(*self.cmd)[1] if self.gyro else None
        self._fb = WheelFeedback(self.time_us, round(self.angle[0] * k),
                                 round(self.angle[1] * k), self.flags, yaw_rate)
        return self._fb

    def close(self) -> None:
        pass


def expected_ticks(rad: float, wheel: WheelParams = WheelParams()) -> int:  # noqa: B008
    return round(rad / wheel.rad_per_tick)


class Host:
    """Minimal scripted host: numbered frames in, decoded replies out."""

    def __init__(self, fw: VirtualFirmware) -> None:
        self.fw = fw
        self.seq = 0
        self.dec = FrameDecoder()

    def send(self, msg, now_s: float = 0.0, seq: int | None = None):
        if seq is None:
            seq, self.seq = self.seq, self.seq + 1
        return [m for _, m in self.dec.feed(self.fw.receive(encode(msg, seq), now_s))]

    def raw(self, data: bytes, now_s: float = 0.0):
        return [m for _, m in self.dec.feed(self.fw.receive(data, now_s))]


def test_commands_refused_before_hello_heartbeat_answered():
    fw = VirtualFirmware(IntegratingMotor())
    h = Host(fw)
    assert h.send(SetWheels(1, 1)) == [Refuse(0, SetWheels.TYPE, ErrorCode.NOT_READY)]
    assert h.send(Heartbeat(77)) == [HeartbeatReply(77, int(StatusFlags.NONE))]
    assert fw.base.cmd == (0.0, 0.0)


def test_hello_reply_reports_mode_and_rates():
    fw = VirtualFirmware(IntegratingMotor(60), lockstep=True, watchdog_timeout_s=0.6,
                         feedback_rate_hz=25)
    assert Host(fw).send(Hello()) == [HelloReply(3, Mode.LOCKSTEP, 600, 25, 60)]
    assert fw.session_open


def test_wrong_version_refused_session_stays_closed():
    fw = VirtualFirmware(IntegratingMotor())
    h = Host(fw)
    assert h.send(Hello(version=9)) == [Refuse(0, Hello.TYPE, ErrorCode.BAD_VERSION)]
    assert not fw.session_open
    assert fw.stats.protocol_errors == 1
    # a host of the previous version (2: FEEDBACK without wheel velocities) is refused too
    assert h.send(Hello(version=2)) == [Refuse(1, Hello.TYPE, ErrorCode.BAD_VERSION)]
    assert not fw.session_open


def test_feedback_velocity_is_measured_from_the_encoder_samples():
    """Protocol v3: the wheel velocities in FEEDBACK are the tick differences of the base's
    last two samples over their time difference, in mrad/s: absent before the second
    sample, then for the ideal motor the set-point to within one tick per control period
    (plus the 0.5 mrad/s rounding), for both wheels and signs."""
    motor = IntegratingMotor(60)
    fw = VirtualFirmware(motor, lockstep=True)
    h = Host(fw)
    h.send(Hello())
    (first,) = h.send(SetWheels(5.0, -2.5))
    assert first.velocity_left_mrad_s is None and first.velocity_right_mrad_s is None
    quantum_mrad_s = 1000 * motor.wheel.rad_per_tick * 60 + 0.5
    prev = first
    for _ in range(30):
        (fb,) = h.send(SetWheels(5.0, -2.5))
        dt_s = (fb.device_time_us - prev.device_time_us) * 1e-6
        k = motor.wheel.rad_per_tick / dt_s * 1000
        assert fb.velocity_left_mrad_s == round((fb.ticks_left - prev.ticks_left) * k)
        assert fb.velocity_right_mrad_s == round((fb.ticks_right - prev.ticks_right) * k)
        assert abs(fb.velocity_left_mrad_s - 5000) <= quantum_mrad_s
        assert abs(fb.velocity_right_mrad_s + 2500) <= quantum_mrad_s
        prev = fb
    assert fw.velocity_rad_s == pytest.approx(
        (fb.velocity_left_mrad_s / 1000, fb.velocity_right_mrad_s / 1000), abs=5e-4)


def test_configure_range_checked():
    fw = VirtualFirmware(IntegratingMotor())
    h = Host(fw)
    h.send(Hello())
    assert h.send(Configure(5, 50)) == [Refuse(1, Configure.TYPE, ErrorCode.OUT_OF_RANGE)]
    assert h.send(Configure(500, 0)) == [Refuse(2, Configure.TYPE, ErrorCode.OUT_OF_RANGE)]
    assert h.send(Configure(250, 20)) == [Ack(3, Configure.TYPE)]


def test_device_messages_sent_to_device_refused():
    h = Host(VirtualFirmware(IntegratingMotor()))
    h.send(Hello())
    assert h.send(Feedback()) == [Refuse(1, Feedback.TYPE, ErrorCode.WRONG_DIRECTION)]


def test_lockstep_one_tick_per_command_and_retransmit_idempotent():
    motor = IntegratingMotor(60)
    fw = VirtualFirmware(motor, lockstep=True)
    h = Host(fw)
    h.send(Hello())
    for i in range(30):
        (reply,) = h.send(SetWheels(6.0, -3.0))
        assert isinstance(reply, Feedback) and reply.ack_seq == i + 1
    assert motor.n_ticks == 30
    assert reply.ticks_left == expected_ticks(6.0 * 30 / 60)
    assert reply.ticks_right == expected_ticks(-3.0 * 30 / 60)
    assert reply.device_time_us == 500_000
    # the same frame again (a host retransmission): same reply, no extra tick
    again = h.send(SetWheels(6.0, -3.0), seq=30)
    assert again == [reply] and motor.n_ticks == 30
    h.send(Heartbeat(1), seq=31)  # frames in between make the retransmission stale ...
    assert h.send(SetWheels(6.0, -3.0), seq=30) == [reply]  # ... still answered, no step
    assert motor.n_ticks == 30
    assert fw.stats.duplicates == 2
    # a gap (seq 32 lost) is counted, the command still applies
    (r2,) = h.send(SetWheels(0.0, 0.0), seq=33)
    assert r2.ack_seq == 33 and fw.stats.seq_gaps == 1 and motor.n_ticks == 31
    # STOP is acknowledged and does not step
    assert h.send(Stop(), seq=34) == [Ack(34, Stop.TYPE)]
    assert motor.n_ticks == 31 and motor.log[-1][1] == "stop"


def test_watchdog_default_stops_wheels_and_flags():
    """Real time, 60 Hz, default 0.5 s: the wheels turn for exactly 30 periods after the
    last command (stop before the first tick with device_us - last_cmd_us >= 0.5 s)."""
    motor = IntegratingMotor(60)
    fw = VirtualFirmware(motor)
    h = Host(fw)
    h.send(Hello(), now_s=0.0)
    h.send(SetWheels(4.0, 2.0), now_s=0.0)
    frames = []
    t = 0.0
    while t < 1.5:
        frames += [m for _, m in h.dec.feed(fw.poll(t))]
        t += 0.001
    assert fw.stats.watchdog_trips == 1
    stop_us = [tu for tu, kind, _ in motor.log if kind == "stop"][0]
    assert stop_us == 500_000
    assert stop_us <= 1.2 * 0.5e6
    assert motor.angle[0] == pytest.approx(4.0 * 30 / 60, abs=1e-12)
    assert motor.angle[1] == pytest.approx(2.0 * 30 / 60, abs=1e-12)
    fbs = [f for f in frames if isinstance(f, Feedback)]
    tripped = [f for f in fbs if f.flags & StatusFlags.WATCHDOG_TRIPPED]
    assert tripped and all(f.ticks_left == expected_ticks(2.0) for f in tripped)
    assert all(f.device_time_us >= stop_us for f in tripped)
    # feedback streams at the default 50 Hz of the wall clock
    assert len(fbs) == pytest.approx(1.5 * 50, abs=2)
    # the next command clears the flag
    (reply,) = h.send(SetWheels(1.0, 1.0), now_s=t)
    assert not reply.flags & StatusFlags.WATCHDOG_TRIPPED


def test_configured_watchdog_and_feedback_rate():
    motor = IntegratingMotor(120)
    fw = VirtualFirmware(motor)
    h = Host(fw)
    h.send(Hello())
    h.send(Configure(watchdog_timeout_ms=100, feedback_rate_hz=10))
    h.send(SetWheels(1.0, 1.0))
    fbs = []
    for k in range(1000):
        fbs += [m for _, m in h.dec.feed(fw.poll(k * 0.001))]
    stop_us = [tu for tu, kind, _ in motor.log if kind == "stop"][0]
    assert stop_us == 100_000                    # 12 periods of 1/120 s
    assert len(fbs) == 10                         # 0.0 .. 0.9 s at 10 Hz


def test_motor_fault_refuses_wheel_commands():
    motor = IntegratingMotor()
    fw = VirtualFirmware(motor, lockstep=True)
    h = Host(fw)
    h.send(Hello())
    h.send(SetWheels(1, 1))
    motor.flags = StatusFlags.MOTOR_FAULT | StatusFlags.BUMPER
    motor.tick()  # the fault shows in the motor's next sample
    assert h.send(SetWheels(2, 2)) == [Refuse(2, SetWheels.TYPE, ErrorCode.MOTOR_FAULT)]
    (hb,) = h.send(Heartbeat(5))
    assert hb.flags == int(StatusFlags.MOTOR_FAULT | StatusFlags.BUMPER)


def test_bad_input_counted_never_raises_and_device_keeps_working():
    """Seeded random bytes, truncated frames, wrong CRC, unknown types, wrong version
    and oversized runs: nothing raises, each class is counted, commands still work."""
    rng = np.random.default_rng(7)
    motor = IntegratingMotor(60)
    fw = VirtualFirmware(motor, lockstep=True)
    h = Host(fw)
    h.send(Hello())
    for _ in range(200):
        h.raw(rng.integers(0, 256, int(rng.integers(1, 300))).astype(np.uint8).tobytes())
    good = encode(SetWheels(1, 1), 500)
    h.raw(good[:7] + b"\x00")                                  # truncated
    bad_crc = bytearray(good)
    bad_crc[5] ^= 0x10
    h.raw(bytes(bad_crc))                                      # wrong CRC
    replies = h.raw(b"\x00" + bytes([0x01] * 100) + b"\x00")   # oversized run
    assert replies == []
    # a burst of valid frames of unknown type gets refusals (seq echoed)
    unknown = raw_wire(0x7E, 0x10, b"")
    assert h.raw(unknown) == [Refuse(0x10, 0x7E, ErrorCode.UNKNOWN_TYPE)]
    assert h.send(Hello(version=0)) == [Refuse(h.seq - 1, Hello.TYPE, ErrorCode.BAD_VERSION)]
    s = fw.stats
    assert s.crc_errors >= 1 and s.oversized >= 1 and s.protocol_errors >= 2
    assert s.cobs_errors + s.short_frames + s.crc_errors + s.oversized >= 3
    # still serving, from a fresh HELLO, with exact motion
    n0 = motor.n_ticks
    h.send(Hello())
    (fb,) = h.send(SetWheels(3.0, 3.0))
    assert isinstance(fb, Feedback) and motor.n_ticks == n0 + 1
    assert math.isclose(motor.cmd[0], 3.0)


def test_parameters_validated():
    with pytest.raises(ValueError, match="watchdog_timeout_s"):
        VirtualFirmware(IntegratingMotor(), watchdog_timeout_s=0.0)
    with pytest.raises(ValueError, match="feedback_rate_hz"):
        VirtualFirmware(IntegratingMotor(), feedback_rate_hz=5000)
    with pytest.raises(ValueError, match="control_rate_hz"):
        VirtualFirmware(IntegratingMotor(control_rate_hz=50))


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(ANY_MESSAGE, st.integers(0, 0xFFFF), st.binary(max_size=12)),
                max_size=25),
       st.booleans())
def test_any_frame_sequence_never_raises_one_reply_at_most(items, lockstep):
    """Arbitrary valid frames of every type (both directions), random sequence numbers and
    interleaved garbage: the firmware never raises, answers each frame at most once, and
    its refusals carry defined error codes."""
    motor = IntegratingMotor(60)
    fw = VirtualFirmware(motor, lockstep=lockstep)
    dec = FrameDecoder()
    t = 0.0
    n_frames = 0
    replies = []
    for msg, seq, garbage in items:
        replies += [m for _, m in dec.feed(fw.receive(garbage + encode(msg, seq), t))]
        n_frames += 1
        t += 0.01
        dec.feed(fw.poll(t))  # real-time periodic output is not a reply
    assert len(replies) <= n_frames
    codes = {int(c) for c in ErrorCode}
    assert all(r.error in codes for r in replies if isinstance(r, Refuse))
    assert motor.n_ticks == fw.stats.ticks
