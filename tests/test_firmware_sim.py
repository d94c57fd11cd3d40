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
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import serial
from apfnav.bridge.errors import ProtocolMismatch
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
    Message,
    Mode,
    Refuse,
    SetWheels,
    Stop,
    encode,
)
from apfnav.bridge.serial_base import SerialDriveBase
from apfnav.robot.drive import StatusFlags, WheelParams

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


def _intel_hex_image(text: str) -> bytes:
    """The bytes of an Intel HEX file (data records at their addresses, checksums checked)."""
    image = bytearray()
    base = 0
    for line in text.split():
        rec = bytes.fromhex(line[1:])
        assert line[0] == ":" and sum(rec) & 0xFF == 0, line
        n, addr, kind, data = rec[0], int.from_bytes(rec[1:3], "big"), rec[3], rec[4:-1]
        assert len(data) == n
        if kind == 0:
            at = base + addr
            image.extend(b"\xff" * max(0, at + n - len(image)))
            image[at:at + n] = data
        elif kind in (2, 4):
            base = int.from_bytes(data, "big") << (4 if kind == 2 else 16)
    return bytes(image)


def test_make_flash_runs_avrdude_with_the_built_image(built, tmp_path):
    """``make flash PORT=...`` (dry run: ``make -n``; no board here) calls avrdude for the
    ATmega328P through the Arduino bootloader on that port, writing build/apfnav_base.hex,
    and that file holds exactly the ELF's flash image (.text + .data)."""
    done = subprocess.run(["make", "-s", "-n", "-C", str(FIRMWARE), "flash",
                           "PORT=/dev/ttyUSB7"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    cmd = done.stdout.strip().splitlines()[-1].split()
    assert cmd[0] == "avrdude"
    opts = dict(zip(cmd[1::2], cmd[2::2], strict=False))
    assert opts["-p"] == "atmega328p" and opts["-c"] == "arduino"
    assert opts["-P"] == "/dev/ttyUSB7" and opts["-b"] == "115200"
    # -D: no chip erase, which would take the Arduino bootloader with it
    assert "flash:w:build/apfnav_base.hex:i" in cmd and "-D" in cmd
    binary = tmp_path / "flash.bin"
    subprocess.run(["avr-objcopy", "-O", "binary", "-R", ".eeprom", str(ELF), str(binary)],
                   check=True, timeout=60)
    hex_image = _intel_hex_image((FIRMWARE / "build" / "apfnav_base.hex").read_text())
    assert hex_image == binary.read_bytes() and len(hex_image) > 1000


# -- session --------------------------------------------------------------------------------------

def test_handshake_reports_version_mode_and_rates(link):
    reply = _handshake(link)
    assert reply == HelloReply(version=PROTOCOL_VERSION, mode=Mode.REALTIME,
                               watchdog_timeout_ms=500, feedback_rate_hz=50,
                               control_rate_hz=CONTROL_RATE_HZ)
    seq = link.send(Configure(300, 20))
    ack = link.wait(lambda m: not isinstance(m, Feedback))
    assert (ack.acked_seq, ack.acked_type) == (seq, Configure.TYPE)
    link.send(Heartbeat(0xDEADBEEF))
    hb = link.wait(lambda m: isinstance(m, HeartbeatReply))
    assert hb.token == 0xDEADBEEF


def test_feedback_reports_no_gyro(board):
    """Protocol v2: the reference board has no gyro fitted (board.h GYRO_FITTED 0), so
    every FEEDBACK carries gyro_z_rad_s as absent (NaN on the wire), which the host reads
    as None, also while the wheels turn."""
    with SerialDriveBase(board.path, control_rate_hz=30) as base:
        base.set_wheel_velocities(3.0, -3.0)
        fbs = [base.tick() for _ in range(10)]
        base.stop()
    assert fbs[-1].ticks_left > 0 and fbs[-1].ticks_right < 0  # it was turning
    assert all(fb.gyro_z_rad_s is None for fb in fbs)


GYRO_COUNT_RAD_S = 5000 / 1024 / (6 * 180 / math.pi)
"""One ADC count of the emulated analog gyro (4.9 mV at 6 mV per deg/s), rad/s."""


def test_a_gyro_build_reports_the_motor_models_yaw_rate(built):
    """A build with GYRO_FITTED=1 samples the analog gyro the emulated board models on A4
    (ADXRS620 class) and sends its rate in FEEDBACK: about 0 at rest, and while turning on
    the spot the body yaw rate r (w_r - w_l) / L of the wheel speeds the encoders measured,
    clockwise negative, to within two ADC counts (the 10-bit quantisation, and simavr's
    1023-count scale against the datasheet's 1024)."""
    gyro_dir = FIRMWARE / "build" / "gyro"
    done = subprocess.run(["make", "-B", "-s", "-C", str(FIRMWARE), "BUILD=build/gyro",
                           "AVR_EXTRA=-DGYRO_FITTED=1", "build/gyro/apfnav_base.elf"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    b = EmulatedBoard(gyro_dir / "apfnav_base.elf")
    wheel = WheelParams()
    try:
        with SerialDriveBase(b.path, control_rate_hz=30) as base:
            rest = [base.tick().gyro_z_rad_s for _ in range(5)]
            base.set_wheel_velocities(3.0, -3.0)
            turning = [base.tick() for _ in range(60)]  # 2 s: settled after 1 s
            base.stop()
    finally:
        assert b.close() == 0, b.report
    assert all(abs(g) <= GYRO_COUNT_RAD_S for g in rest), rest
    a, z = turning[30], turning[-1]
    dt_s = (z.device_time_us - a.device_time_us) * 1e-6
    w_l = (z.ticks_left - a.ticks_left) / TICKS_PER_RAD / dt_s
    w_r = (z.ticks_right - a.ticks_right) / TICKS_PER_RAD / dt_s
    yaw = wheel.wheels_to_twist(w_l, w_r)[1]
    assert yaw < -0.8  # turning clockwise at about r * 6 / L = 0.91 rad/s
    for fb in turning[30:]:
        assert fb.gyro_z_rad_s == pytest.approx(yaw, abs=2 * GYRO_COUNT_RAD_S)


def test_the_host_names_both_versions_for_a_firmware_of_the_previous_version(built):
    """Version handling against the C firmware: a build that answers the handshake as
    protocol version 2 (``-DPROTOCOL_VERSION=2``) refuses the host's version-3 HELLO with
    BAD_VERSION, answers the host's version-2 probe, and the host stops with an error that
    names both versions and what to update; no wheel command ever reached the device."""
    old_dir = FIRMWARE / "build" / "v2"
    done = subprocess.run(["make", "-B", "-s", "-C", str(FIRMWARE), "BUILD=build/v2",
                           f"AVR_EXTRA=-DPROTOCOL_VERSION={PROTOCOL_VERSION - 1}",
                           "build/v2/apfnav_base.elf"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    b = EmulatedBoard(old_dir / "apfnav_base.elf")
    try:
        with pytest.raises(ProtocolMismatch,
                           match=rf"speaks protocol version {PROTOCOL_VERSION - 1}, this host "
                                 rf"speaks version {PROTOCOL_VERSION}: update the device"):
            SerialDriveBase(b.path, connect_timeout_s=3.0)
    finally:
        assert b.close() == 0, b.report
    m = re.search(r"proto_stats (.*)", b.report)
    assert m, b.report
    stats = dict(kv.split("=") for kv in m.group(1).split())
    assert int(stats["refusals"]) >= 1 and int(stats["commands"]) == 0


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


STEP_SETTLE_S = 1.0
"""Stated settling time of a wheel-velocity step from rest (device time, s): from then on
every 100-ms speed estimate is within STEP_BAND of the set-point."""
STEP_BAND = 0.02
STEP_OVERSHOOT = 0.10
"""Largest overshoot of a 100-ms speed estimate above the set-point (fraction). The ramp
(40 rad/s^2) winds the PI integrator up a little: about 7 % at 5 rad/s."""


@pytest.mark.parametrize("left_cmd, right_cmd", [(5.0, -2.5), (-8.0, 3.0)])
def test_a_wheel_velocity_step_settles_within_the_stated_time_and_error(board, left_cmd,
                                                                         right_cmd):
    """SerialDriveBase drives the emulated board (real time, feedback at 100 Hz): after a
    step from rest, the wheel speeds measured from the encoder ticks over 100 ms windows of
    device time stay within STEP_BAND of the set-points from STEP_SETTLE_S on, never
    exceed them by more than STEP_OVERSHOOT, and turn the commanded way from the start."""
    with SerialDriveBase(board.path, control_rate_hz=30, feedback_rate_hz=100) as base:
        base.set_wheel_velocities(left_cmd, right_cmd)
        samples = [base.tick()]
        t0 = samples[0].device_time_us
        while samples[-1].device_time_us - t0 < (STEP_SETTLE_S + 0.6) * 1e6:
            samples.append(base.tick())
        base.stop()
    t = np.array([fb.device_time_us - t0 for fb in samples]) * 1e-6
    ticks = np.array([[fb.ticks_left, fb.ticks_right] for fb in samples], dtype=float)
    for wheel, cmd in ((0, left_cmd), (1, right_cmd)):
        ends, speeds = [], []
        for i in range(len(t)):
            j = int(np.searchsorted(t, t[i] + 0.1))
            if j < len(t):
                speeds.append((ticks[j, wheel] - ticks[i, wheel]) / TICKS_PER_RAD
                              / (t[j] - t[i]))
                ends.append(t[j])
        ends, speeds = np.array(ends), np.array(speeds)
        rel = speeds / cmd
        assert np.all(rel[ends > 0.15] > 0)  # the commanded direction
        assert rel.max() <= 1 + STEP_OVERSHOOT, rel.max()
        settled = rel[ends - 0.1 >= STEP_SETTLE_S]  # windows that start after the stated time
        assert len(settled) >= 5
        assert np.all(np.abs(settled - 1) <= STEP_BAND), settled


VEL_WINDOW_S = 0.04
"""The firmware's reported wheel velocity is measured over 4 control periods (control.c
VEL_WINDOW): one encoder count in that window is 1 / TICKS_PER_RAD / 0.04 = 0.061 rad/s."""


@pytest.mark.parametrize("left_cmd, right_cmd", [(5.0, -2.5), (-8.0, 3.0)])
def test_feedback_reports_the_commanded_wheel_velocity_after_settling(board, left_cmd,
                                                                      right_cmd):
    """Protocol v3: from STEP_SETTLE_S after a step on, every FEEDBACK's measured wheel
    velocities (int16 mrad/s on the wire, rad/s at the host) equal the set-points within
    the PI controller's tolerance STEP_BAND plus one encoder count per velocity window;
    at rest, after the stop ramp, they read 0 to within one count (each plus the 0.5 mrad/s
    rounding to the wire's resolution)."""
    quantum = 1.0 / TICKS_PER_RAD / VEL_WINDOW_S + 0.5e-3
    with SerialDriveBase(board.path, control_rate_hz=30, feedback_rate_hz=100) as base:
        base.set_wheel_velocities(left_cmd, right_cmd)
        samples = [base.tick()]
        t0 = samples[0].device_time_us
        while samples[-1].device_time_us - t0 < (STEP_SETTLE_S + 0.5) * 1e6:
            samples.append(base.tick())
        base.stop()
        fb = base.tick()
        t_stop = fb.device_time_us
        while fb.device_time_us - t_stop < 500_000:  # ramp down: 8 / 40 = 0.2 s
            fb = base.tick()
    settled = [s for s in samples if s.device_time_us - t0 >= STEP_SETTLE_S * 1e6]
    assert len(settled) >= 10
    for s in settled:
        assert s.velocity_left_rad_s == pytest.approx(
            left_cmd, abs=STEP_BAND * abs(left_cmd) + quantum), s
        assert s.velocity_right_rad_s == pytest.approx(
            right_cmd, abs=STEP_BAND * abs(right_cmd) + quantum), s
    assert abs(fb.velocity_left_rad_s) <= quantum and abs(fb.velocity_right_rad_s) <= quantum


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


# -- refusals ----------------------------------------------------------------------------------
# The refusal codes, the watchdog, heartbeats and reconnects are checked against this board
# and the Python reference device alike in tests/test_bridge_conformance.py.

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


FUZZ_DEVICE_S = 3.0
"""The fuzz stream runs for this much device time (s)."""


def test_a_fuzz_stream_for_a_fixed_device_time_neither_resets_nor_silences_the_firmware(link):
    """For FUZZ_DEVICE_S of the device's own clock: random bytes (zeros included, so
    frame boundaries fall anywhere), frames of every command type with one to three
    bytes damaged, truncated frames and over-long runs, each burst followed by a valid
    HEARTBEAT that must be answered. The device clock of the 10 Hz FEEDBACK never goes
    back (a reset restarts it at 0) and afterwards the session is still open (a reset
    would refuse SET_WHEELS with NOT_READY)."""
    rng = np.random.default_rng(1616)
    _handshake(link)
    link.send(Configure(60_000, 10))
    link.wait(lambda m: not isinstance(m, Feedback))
    times: list[int] = []

    def reply_to(token: int) -> Callable[[Message], bool]:
        def pred(m: Message) -> bool:
            if isinstance(m, Feedback):
                times.append(m.device_time_us)
            return isinstance(m, HeartbeatReply | Refuse) and getattr(m, "token", None) == token
        return pred

    link.send(Heartbeat(0))
    link.wait(reply_to(0))
    t_start = times[-1] if times else 0
    templates = [Hello(), SetWheels(3.0, -3.0), Stop(), Configure(200, 50), Heartbeat(5)]
    bursts = 0
    while not times or times[-1] - t_start < FUZZ_DEVICE_S * 1e6:
        junk = bytearray(rng.integers(0, 256, size=int(rng.integers(1, 200)), dtype=np.uint8))
        for _ in range(int(rng.integers(1, 4))):
            frame = bytearray(encode(templates[int(rng.integers(len(templates)))],
                                     int(rng.integers(0, 65536))))
            for k in rng.choice(np.arange(1, len(frame) - 1), size=int(rng.integers(1, 4)),
                                replace=False):
                frame[k] = (frame[k] + int(rng.integers(1, 256))) % 256
            if rng.random() < 0.3:
                frame = frame[:int(rng.integers(2, len(frame)))] + b"\x00"  # truncated
            junk += frame
        if rng.random() < 0.2:
            junk += bytes(rng.integers(1, 256, size=int(rng.integers(34, 300)), dtype=np.uint8))
        link.write(bytes(junk) + b"\x00")
        bursts += 1
        token = 10_000 + bursts
        link.send(Heartbeat(token))
        got = link.wait(reply_to(token))
        assert isinstance(got, HeartbeatReply), got
    assert bursts >= 10
    assert np.all(np.diff(times) > 0), "the device clock went back: a reset"
    seq = link.send(SetWheels(0.5, 0.5))
    got = link.wait(lambda m: isinstance(m, Refuse)
                    or (isinstance(m, Feedback) and m.ack_seq == seq))
    assert isinstance(got, Feedback), got


def test_parallel_boards_get_their_own_links(built):
    """Two boards at once: two different pty paths (no fixed link path to collide on),
    each drives its own wheels; stopping one leaves the other answering."""
    a, b = EmulatedBoard(), EmulatedBoard()
    try:
        assert a.path != b.path
        with SerialDriveBase(a.path, control_rate_hz=30) as ba, \
                SerialDriveBase(b.path, control_rate_hz=30) as bb:
            ba.set_wheel_velocities(4.0, 4.0)
            bb.set_wheel_velocities(-4.0, -4.0)
            for _ in range(15):
                fa, fb = ba.tick(), bb.tick()
            assert fa.ticks_left > 0 and fa.ticks_right > 0
            assert fb.ticks_left < 0 and fb.ticks_right < 0
            ba.stop()
            assert a.close() == 0, a.report
            for _ in range(5):
                fb = bb.tick()
            assert bb.link_up and fb.ticks_left < 0
            bb.stop()
    finally:
        for board in (a, b):
            assert board.close() == 0, board.report
    m = re.search(r"left_ticks=(-?\d+)", a.report)
    assert m and int(m.group(1)) > 0


@pytest.mark.slow
def test_a_session_drives_the_emulated_board(built, tmp_path):
    """``driver.kind: serial`` on the board's pty (real time, the firmware has no
    lockstep): ``apfnav run`` drives it for 3 s of session time. The host's driver is
    that pty, the link stayed up with no CRC error and no refusal, the firmware
    received one wheel command per control tick and the final STOP (its own counter,
    printed at exit), and its encoders moved the session's odometry."""
    import json

    board = EmulatedBoard()
    try:
        out = tmp_path / "run"
        res = subprocess.run(
            [sys.executable, "-m", "apfnav", "run", "configs/serial_hil.yaml", "--out", str(out),
             "--quiet", "--set", "driver.serial.virtual_base=false",
             "--set", "driver.serial.lockstep=false", "--set", f"driver.serial.port={board.path}",
             "--set", "session.timeout_s=3", "--set", "output.plot=false"],
            cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert res.returncode in (0, 1), res.stderr[-2000:]
    finally:
        assert board.close() == 0, board.report
    s = json.loads((out / "summary.json").read_text())
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert s["driver"] == f"serial:{board.path}" and s["ticks"] == len(log) > 0
    link = s["link"]
    assert link["crc_errors"] == 0 and link["link_losses"] == 0
    stats = dict(kv.split("=") for kv in re.search(r"proto_stats (.*)", board.report)
                 .group(1).split())
    assert int(stats["crc_errors"]) == 0 and int(stats["refusals"]) == 0
    # one SET_WHEELS per tick and the STOP at shutdown; a frame the device saw missing
    # (a sequence gap, e.g. a handshake retried under load) may be one of them
    gaps = int(stats["seq_gaps"])
    assert s["ticks"] + 1 - gaps <= int(stats["commands"]) <= s["ticks"] + 1, board.report
    edges = int(re.search(r"encoder_edges=(\d+)", board.report).group(1))
    assert edges > 0
    assert log[-1]["pose_odom"] != log[0]["pose_odom"]
