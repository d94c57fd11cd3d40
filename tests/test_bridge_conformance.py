"""Protocol conformance: the same checks against both device implementations.

One parametrised fixture, :func:`device`, gives a pty to a device speaking the protocol:

* ``virtual``: the Python reference device, :class:`apfnav.bridge.firmware.VirtualFirmware`,
  served by :class:`apfnav.bridge.virtual_base.VirtualBase` on a pty (real time) over an
  ideal motor model (:class:`test_bridge_firmware.IntegratingMotor`) at 120 Hz (its rates
  divide the 240 Hz physics rate; the firmware's is 100 Hz);
* ``emulated``: the C firmware (firmware/) on its simavr board (firmware/sim/).

Every check reads the device's clock (``device_time_us``) or counts frames; wall-clock
timeouts only bound how long a test waits before failing. Without the AVR toolchain the
``emulated`` cases are skipped, except under CI, where they fail (see
:func:`test_firmware_sim.built`).
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pytest
from apfnav.bridge.errors import ProtocolMismatch
from apfnav.bridge.firmware import VirtualFirmware
from apfnav.bridge.links import PtyLink
from apfnav.bridge.protocol import (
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
    Mode,
    Refuse,
    SetWheels,
    Stop,
    encode,
)
from apfnav.bridge.serial_base import SerialDriveBase
from apfnav.bridge.virtual_base import VirtualBase
from apfnav.robot.drive import StatusFlags, WheelParams
from test_bridge_firmware import IntegratingMotor
from test_firmware_sim import (  # noqa: F401 - built: the fixture that runs make
    CONTROL_RATE_HZ,
    STEP_BAND,
    VEL_WINDOW_S,
    EmulatedBoard,
    RawLink,
    built,
)
from testkit import raw_wire

VIRTUAL_RATE_HZ = 120


@dataclass
class Device:
    """A device on a pty: ``kind``, ``path``, its control rate, and its own link counters
    (``counters()``: crc_errors, cobs_errors, frames_good, ...; for the emulated board
    they are read from the firmware's RAM at exit, so ``close()`` first)."""

    kind: str
    path: str
    control_rate_hz: int
    _vb: VirtualBase | None = None
    _board: EmulatedBoard | None = None

    def close(self) -> None:
        if self._vb is not None:
            self._vb.close()
        if self._board is not None and self._board.proc.poll() is None:
            rc = self._board.close()
            assert rc == 0, self._board.report

    def counters(self) -> dict[str, int]:
        if self._vb is not None:
            st = self._vb.stats
            return {"crc_errors": st.crc_errors, "cobs_errors": st.cobs_errors,
                    "frames_good": st.frames_good, "oversized": st.oversized}
        self.close()
        m = re.search(r"proto_stats (.*)", self._board.report)
        assert m, self._board.report
        return {k: int(v) for k, v in (kv.split("=") for kv in m.group(1).split())}


@pytest.fixture(params=["virtual", "emulated"])
def device(request) -> Iterator[Device]:
    if request.param == "virtual":
        vb = VirtualBase(IntegratingMotor(VIRTUAL_RATE_HZ), PtyLink()).start()
        dev = Device("virtual", vb.url, VIRTUAL_RATE_HZ, _vb=vb)
    else:
        request.getfixturevalue("built")
        board = EmulatedBoard()
        dev = Device("emulated", board.path, CONTROL_RATE_HZ, _board=board)
    try:
        yield dev
    finally:
        dev.close()


@pytest.fixture
def raw(device) -> Iterator[RawLink]:
    lk = RawLink(device.path)
    try:
        yield lk
    finally:
        lk.close()


def _session(link: RawLink, seq: int | None = None) -> HelloReply:
    link.send(Hello(), seq=seq)
    return link.wait(lambda m: isinstance(m, HelloReply))


def _not_feedback(m) -> bool:
    return not isinstance(m, Feedback)


# -- every message type -----------------------------------------------------------------------

def test_every_message_type_round_trips(device, raw):
    """HELLO -> HELLO_REPLY (version, mode, defaults, rate); CONFIGURE -> ACK;
    HEARTBEAT -> HEARTBEAT_REPLY (token echoed); SET_WHEELS -> FEEDBACK acknowledging it;
    STOP -> ACK; each device-to-host type -> REFUSE WRONG_DIRECTION."""
    assert _session(raw) == HelloReply(PROTOCOL_VERSION, Mode.REALTIME, 500, 50,
                                       device.control_rate_hz)
    seq = raw.send(Configure(400, 20))
    assert raw.wait(_not_feedback) == Ack(seq, Configure.TYPE)
    raw.send(Heartbeat(0xC0FFEE01))
    hb = raw.wait(lambda m: isinstance(m, HeartbeatReply))
    assert hb.token == 0xC0FFEE01
    seq = raw.send(SetWheels(2.0, -1.0))
    fb = raw.wait(lambda m: isinstance(m, Feedback) and m.ack_seq == seq)
    assert fb.gyro_z_rad_s is None  # neither device models a gyro
    seq = raw.send(Stop())
    assert raw.wait(_not_feedback) == Ack(seq, Stop.TYPE)
    for msg in (HelloReply(), Feedback(), Ack(), Refuse(), HeartbeatReply()):
        seq = raw.send(msg)
        assert raw.wait(_not_feedback) == Refuse(seq, msg.TYPE, ErrorCode.WRONG_DIRECTION)


# -- refusals -----------------------------------------------------------------------------------

REFUSAL_CASES = [
    # (name, session first?, wire bytes, expected error)
    ("unknown type", True, raw_wire(0x06, 100, b""), ErrorCode.UNKNOWN_TYPE),
    ("bad length", True, raw_wire(0x03, 100, b"\x01"), ErrorCode.BAD_LENGTH),
    ("old version", False, encode(Hello(version=1), 100), ErrorCode.BAD_VERSION),
    ("previous version", False, encode(Hello(version=PROTOCOL_VERSION - 1), 100),
     ErrorCode.BAD_VERSION),
    ("newer version", False, encode(Hello(version=PROTOCOL_VERSION + 1), 100),
     ErrorCode.BAD_VERSION),
    ("before HELLO", False, encode(SetWheels(1.0, 1.0), 100), ErrorCode.NOT_READY),
    ("configure range", True, encode(Configure(5, 50), 100), ErrorCode.OUT_OF_RANGE),
    ("NaN velocity", True, raw_wire(0x02, 100, struct.pack("<dd", math.nan, 0.0)),
     ErrorCode.OUT_OF_RANGE),
    ("infinite velocity", True, raw_wire(0x02, 100, struct.pack("<dd", 0.0, math.inf)),
     ErrorCode.OUT_OF_RANGE),
    ("device-to-host type", True, encode(Feedback(), 100), ErrorCode.WRONG_DIRECTION),
]


@pytest.mark.parametrize("name,session,wire,error", REFUSAL_CASES,
                         ids=[c[0] for c in REFUSAL_CASES])
def test_refusals_carry_the_right_codes(raw, name, session, wire, error):
    """Each bad frame with a valid CRC is answered by REFUSE with its seq, type and code.
    The Python reference device, transport-free, gives the same answer."""
    ref = VirtualFirmware(IntegratingMotor(VIRTUAL_RATE_HZ))
    if session:
        _session(raw, seq=99)
        ref.receive(encode(Hello(), 99), 0.0)
    raw.write(wire)
    got = raw.wait(lambda m: isinstance(m, Refuse))
    assert got.error == error and got.refused_seq == 100
    assert [m for _, m in FrameDecoder().feed(ref.receive(wire, 0.0))] == [got]


# -- damaged frames -----------------------------------------------------------------------------

def test_corrupted_frames_are_counted_and_ignored(device, raw):
    """Frames with one byte changed (always caught by CRC or COBS), random bytes and an
    over-long run without a delimiter get no answer and change nothing: the damaged
    wheel commands were never applied; the valid frames between them are answered; the
    device counted the damage."""
    rng = np.random.default_rng(1016)
    _session(raw)
    seq = raw.send(Configure(60_000, 1))  # quiet: 1 Hz feedback, long watchdog
    assert raw.wait(_not_feedback) == Ack(seq, Configure.TYPE)
    damaged_seqs = set()
    for k in range(12):
        seq = raw.seq
        wire = bytearray(encode(SetWheels(5.0, 5.0), seq))
        i = int(rng.integers(1, len(wire) - 1))
        wire[i] = (wire[i] + int(rng.integers(1, 256))) % 256
        raw.write(bytes(wire))
        damaged_seqs.add(seq)
        raw.write(rng.integers(1, 256, size=int(rng.integers(1, 40)), dtype=np.uint8).tobytes())
        raw.write(b"\x00")
        raw.seq = (seq + 1) & 0xFFFF  # a lost frame: the next one shows a gap, no more
        raw.send(Heartbeat(k))
        got = raw.wait(lambda m: isinstance(m, HeartbeatReply | Refuse)
                       or (isinstance(m, Feedback) and m.ack_seq in damaged_seqs))
        assert got == HeartbeatReply(k, got.flags)
    raw.write(bytes(rng.integers(1, 256, size=80, dtype=np.uint8)) + b"\x00")  # > 33 bytes
    seq = raw.send(SetWheels(0.0, 0.0))
    fb = raw.wait(lambda m: isinstance(m, Feedback) and m.ack_seq == seq)
    assert fb.ticks_left == 0 and fb.ticks_right == 0  # no damaged 5 rad/s ever applied
    raw.close()
    c = device.counters()
    assert c["crc_errors"] + c["cobs_errors"] >= 12 and c["oversized"] >= 1
    assert c["frames_good"] >= 12 + 3


# -- watchdog and heartbeats --------------------------------------------------------------------

def test_watchdog_stops_the_wheels_within_its_timeout_plus_one_control_period(device, raw):
    """The reply to the last SET_WHEELS is stamped t0 (device time); the wheels are stopped
    at the first control step at or after t0 + timeout, and the first FEEDBACK after that
    (within one feedback period) carries WATCHDOG_TRIPPED; then the counts stop."""
    _session(raw)
    raw.send(Configure(300, 50))
    raw.wait(_not_feedback)
    seq = raw.send(SetWheels(8.0, 8.0))
    t0 = raw.wait(lambda m: isinstance(m, Feedback) and m.ack_seq == seq).device_time_us
    trip = raw.wait(lambda m: isinstance(m, Feedback)
                    and bool(m.flags & StatusFlags.WATCHDOG_TRIPPED))
    period_us = 1_000_000 // device.control_rate_hz
    late_us = trip.device_time_us - t0 - 300_000
    assert -1_000 <= late_us <= period_us + 20_000  # + one feedback period at 50 Hz
    rest = raw.wait(lambda m: isinstance(m, Feedback)
                    and m.device_time_us - trip.device_time_us >= 800_000)
    later = raw.wait(lambda m: isinstance(m, Feedback)
                     and m.device_time_us - rest.device_time_us >= 200_000)
    assert (later.ticks_left, later.ticks_right) == (rest.ticks_left, rest.ticks_right)
    seq = raw.send(Stop())  # a wheel command clears the flag
    raw.wait(lambda m: getattr(m, "acked_seq", None) == seq)
    assert not raw.wait(lambda m: isinstance(m, Feedback)).flags & StatusFlags.WATCHDOG_TRIPPED


def _velocity_tolerance_rad_s(device: Device, cmd_rad_s: float) -> float:
    """How close a settled FEEDBACK velocity must be to the set-point (rad/s), each term a
    stated property of the device, plus the 0.5 mrad/s rounding to the wire:

    * virtual (ideal integrating motor): exact speed, measured over one control period,
      so one encoder tick per period (120 Hz: 0.29 rad/s);
    * emulated (C firmware, PI on a modelled DC motor): the PI settling band of
      test_firmware_sim (2 %) plus one count in the firmware's 40 ms window (0.061 rad/s).
    """
    rad_per_tick = WheelParams().rad_per_tick
    if device.kind == "virtual":
        return rad_per_tick * device.control_rate_hz + 0.5e-3
    return STEP_BAND * abs(cmd_rad_s) + rad_per_tick / VEL_WINDOW_S + 0.5e-3


def test_feedback_reports_the_commanded_wheel_velocities(device, raw):
    """Protocol v3: both devices measure the wheel velocities and report them in FEEDBACK
    (int16 mrad/s); 1.2 s of device time after a step every FEEDBACK is within the
    device's tolerance of the set-points, with their signs."""
    left_cmd, right_cmd = 4.0, -6.0
    _session(raw)
    raw.send(Configure(5000, 50))  # one command, no watchdog trip during the test
    raw.wait(_not_feedback)
    seq = raw.send(SetWheels(left_cmd, right_cmd))
    t0 = raw.wait(lambda m: isinstance(m, Feedback) and m.ack_seq == seq).device_time_us
    fb = raw.wait(lambda m: isinstance(m, Feedback) and m.device_time_us - t0 >= 1_200_000)
    for _ in range(10):
        assert fb.velocity_left_mrad_s / 1000 == pytest.approx(
            left_cmd, abs=_velocity_tolerance_rad_s(device, left_cmd)), fb
        assert fb.velocity_right_mrad_s / 1000 == pytest.approx(
            right_cmd, abs=_velocity_tolerance_rad_s(device, right_cmd)), fb
        fb = raw.wait(lambda m: isinstance(m, Feedback))
    raw.send(Stop())


def test_heartbeats_are_answered_at_their_rate(device):
    """The host sends a HEARTBEAT every ``heartbeat_interval_s``; the device answers every
    one (at most the ones still in flight are missing at the end)."""
    with SerialDriveBase(device.path, control_rate_hz=30, heartbeat_interval_s=0.02,
                         link_timeout_s=1.0) as base:
        for _ in range(45):
            base.tick()
        st = base.stats
    assert st.heartbeats_sent >= 20
    assert st.heartbeats_sent - 3 <= st.heartbeat_replies <= st.heartbeats_sent


def test_periodic_feedback_comes_at_the_configured_rate_in_device_time(device, raw):
    """With no commands, FEEDBACK is stamped every 1 / feedback_rate_hz of device time: the
    median spacing equals the period to within one control period."""
    _session(raw)
    raw.send(Configure(60_000, 25))
    raw.wait(_not_feedback)
    times = [raw.wait(lambda m: isinstance(m, Feedback)).device_time_us for _ in range(12)]
    spacing = float(np.median(np.diff(times[1:])))
    assert abs(spacing - 40_000) <= 1_000_000 / device.control_rate_hz + 100


# -- sessions: reconnect and lockstep -----------------------------------------------------------

def test_a_reconnect_works(device):
    """A second host session on the same port after the first closed: the handshake runs
    again and wheel commands are acknowledged."""
    with SerialDriveBase(device.path, control_rate_hz=30) as base:
        assert base.link_up
    with SerialDriveBase(device.path, control_rate_hz=30) as base:
        assert base.link_up
        base.set_wheel_velocities(1.0, 1.0)
        fb = base.tick()
        assert fb is not None and not fb.flags & StatusFlags.LINK_DOWN
        assert base.stats.refusals == 0


def test_a_lockstep_host_is_refused_by_a_real_time_device(device):
    """Both devices run in real time (the firmware has no lockstep mode: a real motor
    cannot be stepped); a lockstep host stops with an error naming the mode."""
    with pytest.raises(ProtocolMismatch, match="real-time mode, host lockstep=True"):
        SerialDriveBase(device.path, lockstep=True, control_rate_hz=30, connect_timeout_s=2.0)
