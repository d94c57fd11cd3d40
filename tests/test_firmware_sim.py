"""The C reference firmware (firmware/) on its emulated board (simavr host, firmware/sim/).

Every check reads the device's own clock (``device_time_us`` of FEEDBACK) or counts
frames; wall-clock timeouts only bound how long a test waits before failing. The same
refusal cases are fed to the Python reference device (:class:`VirtualFirmware`) and
must get the same answers.

Needs the AVR toolchain and simavr (Debian: gcc-avr avr-libc binutils-avr simavr
libsimavr-dev libelf-dev). Without them the module is skipped, except under CI
(``CI=true``), where ``.ci/run`` installs them and a missing toolchain fails.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import signal
import struct
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import serial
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
    Message,
    Mode,
    Refuse,
    SetWheels,
    Stop,
    encode,
)
from apfnav.bridge.serial_base import SerialDriveBase
from apfnav.robot.drive import StatusFlags, WheelParams
from test_bridge_firmware import IntegratingMotor
from testkit import raw_wire

ROOT = Path(__file__).resolve().parents[1]
FIRMWARE = ROOT / "firmware"
ELF = FIRMWARE / "build" / "apfnav_base.elf"
HOST = FIRMWARE / "build" / "emulated-base"
CONTROL_RATE_HZ = 100
TICKS_PER_RAD = WheelParams().ticks_per_rev / (2 * math.pi)
WAIT_S = 5.0
"""Longest wait for an expected frame before the test fails (never a pass criterion)."""

_TOOLS = ("avr-gcc", "avr-objcopy", "avr-size", "make", "cc")


def _toolchain_missing() -> list[str]:
    missing = [t for t in _TOOLS if shutil.which(t) is None]
    if not Path("/usr/include/simavr/sim_avr.h").exists():
        missing.append("libsimavr-dev")
    return missing


@pytest.fixture(scope="module")
def built() -> subprocess.CompletedProcess:
    """``make -C firmware`` once per module (prints avr-size and checks the budget)."""
    missing = _toolchain_missing()
    if missing:
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI: AVR toolchain / simavr missing ({', '.join(missing)}); "
                        ".ci/run must install them")
        pytest.skip(f"AVR toolchain / simavr not installed: {', '.join(missing)} "
                    "(apt-get install gcc-avr avr-libc binutils-avr simavr libsimavr-dev "
                    "libelf-dev)")
    done = subprocess.run(["make", "-C", str(FIRMWARE)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return done


class EmulatedBoard:
    """One ``emulated-base`` process: its pty path and a clean SIGINT shutdown."""

    def __init__(self, elf: Path = ELF) -> None:
        self.proc = subprocess.Popen([str(HOST), str(elf)], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.path = self.proc.stdout.readline().strip()
        assert self.path.startswith("/dev/"), self.proc.stderr.read()
        self.report = ""

    def signal(self, sig: int) -> None:
        self.proc.send_signal(sig)

    def close(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            _, err = self.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
        self.report = err
        return self.proc.returncode


@pytest.fixture
def board(built) -> Iterator[EmulatedBoard]:
    b = EmulatedBoard()
    try:
        yield b
    finally:
        rc = b.close()
        assert rc == 0, b.report


class RawLink:
    """The host side by hand: write frames, read decoded messages (codec of bridge/)."""

    def __init__(self, path: str) -> None:
        self.port = serial.Serial(path, timeout=0.02)
        self.port.reset_input_buffer()
        self.decoder = FrameDecoder()
        self.seq = 0
        self.rx: list[tuple[int, Message]] = []

    def send(self, msg: Message, seq: int | None = None) -> int:
        s = self.seq if seq is None else seq
        self.port.write(encode(msg, s))
        self.seq = (s + 1) & 0xFFFF
        return s

    def write(self, data: bytes) -> None:
        self.port.write(data)

    def wait(self, pred: Callable[[Message], bool]) -> Message:
        """First received message (from now on, in order) for which ``pred`` is true."""
        deadline = time.monotonic() + WAIT_S
        while True:
            while self.rx:
                _, msg = self.rx.pop(0)
                if pred(msg):
                    return msg
            assert time.monotonic() < deadline, "no matching frame from the firmware"
            data = self.port.read(self.port.in_waiting or 1)
            for item in self.decoder.feed(data):
                assert not isinstance(item, Exception), item
                self.rx.append(item)

    def flush(self) -> None:
        self.port.reset_input_buffer()
        self.rx.clear()

    def close(self) -> None:
        self.port.close()


@pytest.fixture
def link(board) -> Iterator[RawLink]:
    lk = RawLink(board.path)
    try:
        yield lk
    finally:
        lk.close()


def _reply_to(link: RawLink, seq: int) -> Feedback:
    return link.wait(lambda m: isinstance(m, Feedback) and m.ack_seq == seq)


def _feedback_after(link: RawLink, t_us: int) -> Feedback:
    """First FEEDBACK stamped at or after device time ``t_us``."""
    return link.wait(lambda m: isinstance(m, Feedback) and m.device_time_us >= t_us)


def _handshake(link: RawLink) -> HelloReply:
    link.send(Hello())
    return link.wait(lambda m: isinstance(m, HelloReply))


# -- build --------------------------------------------------------------------------------------

def test_build_prints_sizes_within_budget(built):
    """`make` prints avr-size and the budget line; the budget check passed (exit 0)."""
    m = re.search(r"flash (\d+) / (\d+) bytes, ram (\d+) / (\d+) bytes", built.stdout)
    assert m, built.stdout
    flash, flash_budget, ram, ram_budget = map(int, m.groups())
    assert 0 < flash <= flash_budget <= 32768 - 512
    assert 0 < ram <= ram_budget <= 2048
    assert "text" in built.stdout and "bss" in built.stdout  # avr-size's table


def test_size_target_fails_over_budget(built):
    done = subprocess.run(["make", "-s", "-C", str(FIRMWARE), "size", "FLASH_BUDGET=1000"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode != 0
    assert "over budget" in done.stdout


# -- session --------------------------------------------------------------------------------------

def test_handshake_reports_version_mode_and_rates(link):
    reply = _handshake(link)
    assert reply == HelloReply(version=1, mode=Mode.REALTIME, watchdog_timeout_ms=500,
                               feedback_rate_hz=50, control_rate_hz=CONTROL_RATE_HZ)
    seq = link.send(Configure(300, 20))
    ack = link.wait(lambda m: not isinstance(m, Feedback))
    assert (ack.acked_seq, ack.acked_type) == (seq, Configure.TYPE)
    link.send(Heartbeat(0xDEADBEEF))
    hb = link.wait(lambda m: isinstance(m, HeartbeatReply))
    assert hb.token == 0xDEADBEEF


def test_heartbeats_do_not_feed_the_watchdog_and_feedback_is_periodic(link):
    """Feedback arrives at the configured rate in device time; heartbeats alone let the
    watchdog trip at boot + timeout (no wheel command was ever sent)."""
    _handshake(link)
    link.send(Configure(200, 25))
    link.wait(lambda m: not isinstance(m, Feedback))
    times = []
    for k in range(8):
        link.send(Heartbeat(k))
        fb = link.wait(lambda m: isinstance(m, Feedback))
        times.append(fb.device_time_us)
    steps = np.diff(times)
    assert np.all(np.abs(steps - 40_000) <= 100), steps  # 25 Hz, to 0.1 ms of device time
    assert fb.flags & StatusFlags.WATCHDOG_TRIPPED  # > 0.2 s since power-up, no command


def test_serial_drive_base_drives_the_wheels_at_the_commanded_speed(board):
    """A velocity step settles; measured over 0.5 s of device time the wheels turn at the
    set-points within 3 % and in their commanded directions."""
    left_cmd, right_cmd = 5.0, -2.5
    with SerialDriveBase(board.path, control_rate_hz=30) as base:
        assert base.link_up
        base.set_wheel_velocities(left_cmd, right_cmd)
        fb = base.tick()
        t_start = fb.device_time_us
        while fb.device_time_us - t_start < 1_000_000:  # settle: ramp 0.125 s, tau 0.08 s
            fb = base.tick()
        a = fb
        while fb.device_time_us - a.device_time_us < 500_000:
            fb = base.tick()
        dt_s = (fb.device_time_us - a.device_time_us) * 1e-6
        left = (fb.ticks_left - a.ticks_left) / TICKS_PER_RAD / dt_s
        right = (fb.ticks_right - a.ticks_right) / TICKS_PER_RAD / dt_s
        assert left == pytest.approx(left_cmd, rel=0.03)
        assert right == pytest.approx(right_cmd, rel=0.03)
        assert fb.flags == StatusFlags.NONE
        base.stop()


def test_decoded_ticks_equal_the_motor_models_edges(board, link):
    """Forward, then reverse, then rest: the firmware's x4 decoder has counted every
    quadrature edge the emulated encoders produced (the host's counts, printed at exit)."""
    _handshake(link)
    for left, right, dur_us in ((6.0, 3.0, 600_000), (-4.0, 5.0, 600_000), (0.0, 0.0, 0)):
        t0 = _reply_to(link, link.send(SetWheels(left, right))).device_time_us
        _feedback_after(link, t0 + dur_us)
    rest = _feedback_after(link, t0 + 700_000)
    assert rest.ticks_left > 0 and rest.ticks_right > 0
    assert board.close() == 0
    m = re.search(r"left_ticks=(-?\d+) right_ticks=(-?\d+)", board.report)
    assert m, board.report
    assert (rest.ticks_left, rest.ticks_right) == (int(m.group(1)), int(m.group(2)))


def test_ticks_wrap_like_int32(built):
    """A build whose counters start 256 counts below 2**31: driving forward, the reported
    ticks pass INT32_MAX and continue from INT32_MIN, and their difference mod 2**32 is the
    emulated encoders' edge count."""
    start = 2**31 - 256
    wrap_dir = FIRMWARE / "build" / "wrap"
    done = subprocess.run(["make", "-B", "-s", "-C", str(FIRMWARE), "BUILD=build/wrap",
                           f"AVR_EXTRA=-DENCODER_START={start}UL", "build/wrap/apfnav_base.elf"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    b = EmulatedBoard(wrap_dir / "apfnav_base.elf")
    try:
        lk = RawLink(b.path)
        _handshake(lk)
        t0 = _reply_to(lk, lk.send(SetWheels(6.0, 6.0))).device_time_us
        first = _feedback_after(lk, t0)
        fb = _feedback_after(lk, t0 + 500_000)  # about 1000 counts: past the wrap
        _reply_to(lk, lk.send(SetWheels(0.0, 0.0)))
        rest = _feedback_after(lk, fb.device_time_us + 700_000)
        lk.close()
    finally:
        assert b.close() == 0, b.report
    assert start <= first.ticks_left < 2**31 - 128  # not yet wrapped
    assert rest.ticks_left < 0 and rest.ticks_right < 0  # wrapped to negative int32
    m = re.search(r"left_ticks=(-?\d+) right_ticks=(-?\d+)", b.report)
    assert m, b.report
    assert (rest.ticks_left - start) % 2**32 == int(m.group(1))
    assert (rest.ticks_right - start) % 2**32 == int(m.group(2))


def test_watchdog_stops_the_wheels_after_its_timeout(link):
    """The reply to the last SET_WHEELS is stamped t0 (just after the command was applied):
    the first feedback flagged WATCHDOG_TRIPPED is stamped no earlier than t0 + timeout
    (less 1 ms for the reply's own stamping) and no later than one control period plus
    one feedback period after it; then the wheels come to rest (the counts stop)."""
    _handshake(link)
    link.send(Configure(300, 50))
    link.wait(lambda m: not isinstance(m, Feedback))
    seq = link.send(SetWheels(8.0, 8.0))
    t0 = link.wait(lambda m: isinstance(m, Feedback) and m.ack_seq == seq).device_time_us
    trip = link.wait(lambda m: isinstance(m, Feedback)
                     and bool(m.flags & StatusFlags.WATCHDOG_TRIPPED))
    assert trip.ticks_left > 0 and trip.ticks_right > 0
    late_us = trip.device_time_us - t0 - 300_000
    assert -1_000 <= late_us <= 1_000_000 // CONTROL_RATE_HZ + 20_000
    # decelerate at 40 rad/s^2 (0.2 s from 8 rad/s) plus the motor's lag, then rest
    rest = link.wait(lambda m: isinstance(m, Feedback)
                     and m.device_time_us - trip.device_time_us >= 800_000)
    later = link.wait(lambda m: isinstance(m, Feedback)
                      and m.device_time_us - rest.device_time_us >= 300_000)
    assert (later.ticks_left, later.ticks_right) == (rest.ticks_left, rest.ticks_right)
    assert later.flags & StatusFlags.WATCHDOG_TRIPPED
    seq = link.send(Stop())  # a wheel command clears the flag
    link.wait(lambda m: getattr(m, "acked_seq", None) == seq)
    fb = link.wait(lambda m: isinstance(m, Feedback))
    assert not fb.flags & StatusFlags.WATCHDOG_TRIPPED


def test_duplicate_and_stale_commands_are_dropped(link):
    """Sequence tracking (protocol.md section 4): a repeated or older `seq` gets no answer;
    the next new one does. STOP is answered by ACK (never sent periodically), and replies
    come in order, so everything before the HEARTBEAT's reply is the answer to the
    duplicate and the stale STOP: nothing."""
    _handshake(link)  # HELLO seq 0
    link.send(Stop(), seq=10)
    assert link.wait(lambda m: not isinstance(m, Feedback)) == Ack(10, Stop.TYPE)
    link.send(Stop(), seq=10)   # duplicate
    link.send(Stop(), seq=9)    # stale
    link.send(Heartbeat(77), seq=11)
    assert link.wait(lambda m: not isinstance(m, Feedback)) == HeartbeatReply(77, 0)
    link.send(Stop(), seq=12)
    assert link.wait(lambda m: not isinstance(m, Feedback)) == Ack(12, Stop.TYPE)


# -- refusals: same answers as the Python reference device ------------------------------------

REFUSAL_CASES = [
    # (name, session first?, wire bytes, expected error)
    ("unknown type", True, raw_wire(0x06, 100, b""), ErrorCode.UNKNOWN_TYPE),
    ("bad length", True, raw_wire(0x03, 100, b"\x01"), ErrorCode.BAD_LENGTH),
    ("bad version", False, encode(Hello(version=2), 100), ErrorCode.BAD_VERSION),
    ("before HELLO", False, encode(SetWheels(1.0, 1.0), 100), ErrorCode.NOT_READY),
    ("configure range", True, encode(Configure(5, 50), 100), ErrorCode.OUT_OF_RANGE),
    ("NaN velocity", True, raw_wire(0x02, 100, struct.pack("<dd", math.nan, 0.0)),
     ErrorCode.OUT_OF_RANGE),
    ("device-to-host type", True, encode(Feedback(), 100), ErrorCode.WRONG_DIRECTION),
]


def _virtual_answer(session: bool, wire: bytes) -> list[Message]:
    fw = VirtualFirmware(IntegratingMotor(control_rate_hz=60))
    dec = FrameDecoder()
    if session:
        fw.receive(encode(Hello(), 99), 0.0)
    return [m for _, m in dec.feed(fw.receive(wire, 0.0))]


@pytest.mark.parametrize("name,session,wire,error", REFUSAL_CASES,
                         ids=[c[0] for c in REFUSAL_CASES])
def test_refusals_match_the_python_reference(link, name, session, wire, error):
    expected = _virtual_answer(session, wire)
    assert len(expected) == 1 and isinstance(expected[0], Refuse)
    assert expected[0].error == error
    if session:
        link.send(Hello(), seq=99)
        link.wait(lambda m: isinstance(m, HelloReply))
    link.write(wire)
    got = link.wait(lambda m: isinstance(m, Refuse))
    assert got == expected[0]


def test_motor_fault_input_refuses_set_wheels(board, link):
    _handshake(link)
    board.signal(signal.SIGUSR1)  # the emulated driver pulls its fault line (A3) low
    fb = link.wait(lambda m: isinstance(m, Feedback) and bool(m.flags & StatusFlags.MOTOR_FAULT))
    seq = link.send(SetWheels(1.0, 1.0))
    got = link.wait(lambda m: isinstance(m, Refuse))
    assert got == Refuse(seq, SetWheels.TYPE, ErrorCode.MOTOR_FAULT)
    board.signal(signal.SIGUSR1)
    link.wait(lambda m: isinstance(m, Feedback) and not m.flags & StatusFlags.MOTOR_FAULT
              and m.device_time_us > fb.device_time_us)
    seq = link.send(SetWheels(1.0, 1.0))
    assert link.wait(lambda m: isinstance(m, Feedback) and m.ack_seq == seq)


# -- garbage and damaged frames ------------------------------------------------------------------

def test_garbage_and_damaged_frames_are_ignored_and_the_session_survives(link):
    """Random bytes, over-long runs without a delimiter and frames with one byte changed
    (always caught by the CRC) are dropped without an answer; valid frames interleaved
    are answered; no reset (a reset would refuse wheel commands with NOT_READY)."""
    rng = np.random.default_rng(16)
    _handshake(link)
    link.send(Configure(60_000, 1))  # quiet: 1 Hz feedback, a long watchdog
    link.wait(lambda m: not isinstance(m, Feedback))
    for round_ in range(20):
        junk = rng.integers(0, 256, size=int(rng.integers(1, 120)), dtype=np.uint8).tobytes()
        link.write(junk)
        link.write(bytes(rng.integers(1, 256, size=80, dtype=np.uint8)))  # > 33, no 0x00
        good = bytearray(encode(SetWheels(float(rng.normal()), 0.0), 7))
        k = int(rng.integers(1, len(good) - 1))
        good[k] = (good[k] + int(rng.integers(1, 256))) % 256  # damaged: never valid
        link.write(bytes(good))
        token = 1000 + round_
        link.send(Heartbeat(token))
        got = link.wait(lambda m: isinstance(m, HeartbeatReply | Refuse))
        assert got == HeartbeatReply(token, got.flags)
    seq = link.send(SetWheels(0.5, 0.5))
    got = link.wait(lambda m: isinstance(m, Refuse)
                    or (isinstance(m, Feedback) and m.ack_seq == seq))
    assert isinstance(got, Feedback)


def test_serial_drive_base_reconnects_after_the_port_is_reopened(board):
    with SerialDriveBase(board.path, control_rate_hz=30) as base:
        assert base.link_up
    with SerialDriveBase(board.path, control_rate_hz=30) as base:
        assert base.link_up
        base.set_wheel_velocities(1.0, 1.0)
        fb = base.tick()
        assert fb is not None and not fb.flags & StatusFlags.LINK_DOWN
