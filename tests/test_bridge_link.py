"""The serial drive base against the virtual base over real ptys and TCP sockets.

The device's motors are the integrating model of test_bridge_firmware (closed-form
ticks); the bridge -- serial base, links, firmware, server loop -- is what is tested.
Waits poll a condition with a generous bound; no assertion is on wall-clock time.
"""

from __future__ import annotations

import os
import threading
import time
import tty

import numpy as np
import pytest
import serial
from apfnav.bridge.links import PtyLink, TcpLink
from apfnav.bridge.protocol import (
    ErrorCode,
    FrameDecoder,
    Hello,
    HelloReply,
    ProtocolError,
    Refuse,
    SetWheels,
    encode,
)
from apfnav.bridge.serial_base import PortError, ProtocolMismatch, SerialDriveBase
from apfnav.bridge.virtual_base import VirtualBase, open_link
from apfnav.robot.drive import StatusFlags, WheelFeedback
from test_bridge_firmware import IntegratingMotor, expected_ticks

SCRIPT = [(5.0, 5.0)] * 25 + [(3.25, -2.5)] * 20 + [(0.0, 0.0)] * 5 + [(-4.0, 6.125)] * 15


def wait_for(cond, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.005)
    return cond()


def direct_run(rate_hz: int) -> list[WheelFeedback]:
    motor = IntegratingMotor(rate_hz)
    out = []
    for left, right in SCRIPT:
        motor.set_wheel_velocities(left, right)
        out.append(motor.tick())
    return out


def test_port_that_cannot_be_opened_names_it():
    with pytest.raises(PortError, match="/dev/no-such-tty-apfnav") as err:
        SerialDriveBase("/dev/no-such-tty-apfnav")
    assert isinstance(err.value, OSError)


def test_refused_tcp_connection_names_url():
    probe = TcpLink(0)
    port = probe.port
    probe.close()  # nothing listens there now
    with pytest.raises(PortError, match=f"socket://127.0.0.1:{port}"):
        SerialDriveBase(f"socket://127.0.0.1:{port}")


def test_no_device_answering_names_port():
    with pytest.raises(PortError, match="loop://"):
        SerialDriveBase("loop://", connect_timeout_s=0.3)


@pytest.mark.parametrize("kw, name", [({"watchdog_timeout_s": 0.0}, "watchdog_timeout_s"),
                                      ({"feedback_rate_hz": 5000}, "feedback_rate_hz"),
                                      ({"control_rate_hz": 50}, "control_rate_hz"),
                                      ({"link_timeout_s": -1}, "link_timeout_s"),
                                      ({"baud": 0}, "baud")])
def test_parameters_named_before_opening(kw, name):
    with pytest.raises(ValueError, match=name):
        SerialDriveBase("/dev/no-such-tty-apfnav", **kw)


def test_open_link_spec_errors():
    with pytest.raises(ValueError, match="tcp:abc"):
        open_link("tcp:abc")
    with pytest.raises(ValueError, match="serial0"):
        open_link("serial0")


@pytest.mark.parametrize("kind", ["pty", "tcp"])
def test_lockstep_reproduces_direct_run(kind):
    motor = IntegratingMotor(60)
    link = PtyLink() if kind == "pty" else TcpLink(0)
    with VirtualBase(motor, link, lockstep=True) as vb:
        vb.start()
        with SerialDriveBase(vb.url, lockstep=True, control_rate_hz=60) as base:
            got = []
            for left, right in SCRIPT:
                base.set_wheel_velocities(left, right)
                got.append(base.tick())
            stats = base.stats
        assert motor.log[-1][1] == "stop"  # the context manager stopped the wheels
    # odometry, flags and gyro bit for bit; the link adds the device's measured velocities
    # (protocol v3), which the direct motor does not report (WheelFeedback's == ignores them)
    assert got == direct_run(60)
    assert got[0].velocity_left_rad_s is None  # no estimate before the second sample
    for a, b in zip(got, got[1:], strict=False):
        dt_s = (b.device_time_us - a.device_time_us) * 1e-6
        left = (b.ticks_left - a.ticks_left) * motor.wheel.rad_per_tick / dt_s
        assert b.velocity_left_rad_s == pytest.approx(left, abs=5e-4)  # 1 mrad/s resolution
    assert stats.rtt_count >= len(SCRIPT) and stats.seq_gaps == 0 and stats.crc_errors == 0
    assert stats.frames_good >= len(SCRIPT) + 2
    assert vb.stats.ticks == len(SCRIPT) and vb.stats.commands == len(SCRIPT) + 1


def test_mode_mismatch_is_refused_by_host():
    with VirtualBase(IntegratingMotor(60), PtyLink()) as vb:
        vb.start()
        with pytest.raises(ProtocolMismatch, match="real-time"):
            SerialDriveBase(vb.url, lockstep=True, control_rate_hz=60, connect_timeout_s=1.0)
        with pytest.raises(ProtocolMismatch, match="60 Hz"):
            vb2 = VirtualBase(IntegratingMotor(60), PtyLink(), lockstep=True).start()
            try:
                SerialDriveBase(vb2.url, lockstep=True, control_rate_hz=30)
            finally:
                vb2.close()


@pytest.mark.parametrize("gyro", [True, False], ids=["gyro", "no-gyro"])
def test_gyro_rate_round_trips_bit_exact_over_the_link(gyro):
    """Protocol v2: the motor model's yaw rate reaches the host's WheelFeedback unchanged
    (float64 on the wire); a base without a gyro arrives as None."""
    motor = IntegratingMotor(60, gyro=gyro)
    with VirtualBase(motor, PtyLink(), lockstep=True) as vb:
        vb.start()
        with SerialDriveBase(vb.url, lockstep=True, control_rate_hz=60) as base:
            got = []
            for left, right in SCRIPT:
                base.set_wheel_velocities(left, right)
                got.append(base.tick().gyro_z_rad_s)
    wheel = motor.wheel
    clip = wheel.max_wheel_speed_rad_s
    expected = [wheel.wheels_to_twist(max(-clip, min(clip, le)), max(-clip, min(clip, ri)))[1]
                if gyro else None for le, ri in SCRIPT]
    assert got == expected
    assert not gyro or any(g != 0.0 for g in got)


def _old_device(version: int):
    """What a device of an older protocol ``version`` answers a HELLO with: HELLO_REPLY
    for its own version (the layout is the same in every version), REFUSE BAD_VERSION for
    any other (it cannot say which version it speaks)."""
    def answer(seq: int, msg) -> object:
        if getattr(msg, "peer_version", None) == version:  # this decoder's view of it
            return HelloReply(version=version)
        return Refuse(seq, 0x01, int(ErrorCode.BAD_VERSION))
    return answer


@pytest.mark.parametrize("answer, expected", [
    (_old_device(2), r"speaks protocol version 2, this host speaks version 3: update the "
                     r"device"),
    (_old_device(1), r"speaks protocol version 1, this host speaks version 3: update the "
                     r"device"),
    (lambda seq, msg: HelloReply(version=4),
     r"speaks protocol version 4, this host speaks version 3: update the host"),
    (lambda seq, msg: Refuse(seq, 0x01, int(ErrorCode.BAD_VERSION)),
     r"refused protocol version 3.*nor did it answer a HELLO of version 2, 1"),
], ids=["old-device-v2", "old-device-v1", "newer-device-v4", "device-refuses-every-version"])
def test_protocol_version_mismatch_names_both_versions(answer, expected):
    """A scripted device answering every HELLO (as decoded by this side: a message, or the
    BAD_VERSION error of a HELLO of another version) with ``answer(seq, item)``. A v1
    device refuses the v2 probe before it answers the v1 one: the host waits for it."""
    master, slave = os.openpty()
    tty.setraw(slave)
    stop = threading.Event()
    hellos: list[int] = []

    def device():
        dec = FrameDecoder()
        while not stop.is_set():
            try:
                data = os.read(master, 256)
            except OSError:
                return
            for item in dec.feed(data):
                seq, msg = item if isinstance(item, tuple) else (item.seq, item)
                if not isinstance(msg, Hello | ProtocolError):
                    continue  # the host never gets past HELLO here
                hellos.append(getattr(msg, "version", None) or msg.peer_version)
                os.write(master, encode(answer(seq, msg), 0))

    t = threading.Thread(target=device, daemon=True)
    t.start()
    try:
        with pytest.raises(ProtocolMismatch, match=expected):
            SerialDriveBase(os.ttyname(slave), connect_timeout_s=2.0)
    finally:
        stop.set()
        os.close(slave)
        os.close(master)
        t.join(2)
    assert hellos[0] == 3  # our own version first; older ones only as a probe after a refusal
    assert hellos[1:] in ([], [2, 1])  # the probe: each older version once, newest first


def test_watchdog_over_pty_stops_wheels_and_reports_flag():
    """Real time: the host drives, then goes silent (heartbeats continue, they do not
    feed the watchdog). The device stops the wheels within 1.2 x 0.3 s of device time
    after the last command and the host sees WATCHDOG_TRIPPED."""
    motor = IntegratingMotor(60)
    with VirtualBase(motor, PtyLink()) as vb:
        vb.start()
        with SerialDriveBase(vb.url, control_rate_hz=60, watchdog_timeout_s=0.3) as base:
            base.set_wheel_velocities(4.0, -4.0)
            for _ in range(12):
                base.tick()
            assert wait_for(lambda: bool(base.latest_feedback().flags
                                         & StatusFlags.WATCHDOG_TRIPPED))
            assert base.link_up
            fb = base.latest_feedback()
            t_set = max(t for t, kind, _ in motor.log if kind == "set")
            t_stop = [t for t, kind, _ in motor.log if kind == "stop" and t > t_set][0]
            assert 0.3e6 <= t_stop - t_set <= 1.2 * 0.3e6
            # wheels stopped: the reported ticks are the motor's final angle, and stay
            assert fb.ticks_left == expected_ticks(motor.angle[0])
            assert fb.ticks_right == expected_ticks(motor.angle[1]) == -fb.ticks_left
            n = motor.n_ticks
            assert wait_for(lambda: motor.n_ticks >= n + 3)
            later = base.latest_feedback()
            assert (later.ticks_left, later.ticks_right) == (fb.ticks_left, fb.ticks_right)
    assert vb.stats.watchdog_trips == 1


def test_link_loss_and_return_on_same_pty_path(tmp_path):
    """Close the device side: link down. A new device on the same symlink: the host
    reopens it, handshakes again, and driving resumes."""
    path = str(tmp_path / "vbase")
    motor = IntegratingMotor(60)
    vb = VirtualBase(motor, PtyLink(path)).start()
    base = SerialDriveBase(path, control_rate_hz=60, reconnect_interval_s=0.05)
    try:
        base.set_wheel_velocities(3.0, 3.0)
        for _ in range(10):
            base.tick()
        assert base.link_up
        vb.close()
        assert not os.path.exists(path)
        assert wait_for(lambda: not base.link_up)
        assert base.latest_feedback().flags & StatusFlags.LINK_DOWN
        for _ in range(3):  # ticking on a dead link does not raise
            assert base.tick().flags & StatusFlags.LINK_DOWN
        before = motor.angle[0]
        vb = VirtualBase(motor, PtyLink(path)).start()
        assert wait_for(lambda: base.link_up)
        assert base.stats.reconnects == 1 and base.stats.link_losses == 1
        ticks_back = base.latest_feedback().ticks_left
        for _ in range(10):
            base.tick()
        assert wait_for(lambda: base.latest_feedback().ticks_left > ticks_back)
        assert motor.angle[0] > before
        assert not base.latest_feedback().flags & StatusFlags.LINK_DOWN
    finally:
        base.close()
        vb.close()


def test_link_loss_and_return_tcp_lockstep():
    motor = IntegratingMotor(60)
    link = TcpLink(0)
    port = link.port
    vb = VirtualBase(motor, link, lockstep=True).start()
    base = SerialDriveBase(vb.url, lockstep=True, control_rate_hz=60,
                           reconnect_interval_s=0.05)
    try:
        base.set_wheel_velocities(6.0, 6.0)
        for _ in range(6):
            fb = base.tick()
        assert fb.ticks_left == expected_ticks(6.0 * 6 / 60)
        vb.close()
        assert wait_for(lambda: not base.link_up)
        assert base.tick().flags & StatusFlags.LINK_DOWN
        vb = VirtualBase(motor, TcpLink(port), lockstep=True).start()
        assert wait_for(lambda: base.link_up)
        for _ in range(6):
            fb = base.tick()
        # lockstep again: exactly 12 periods of motion in all
        assert fb.ticks_left == expected_ticks(6.0 * 12 / 60)
        assert base.stats.reconnects == 1
    finally:
        base.close()
        vb.close()


def test_silent_device_is_link_down_until_it_speaks_again():
    """A device that stops answering (not unplugged): down by timeout, up when it resumes."""
    motor = IntegratingMotor(60)
    vb = VirtualBase(motor, PtyLink())
    running = threading.Event()
    running.set()
    done = threading.Event()

    def serve():
        while not done.is_set():
            if running.is_set():
                vb.serve_once()
            else:
                time.sleep(0.005)

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    base = SerialDriveBase(vb.url, control_rate_hz=60)
    try:
        assert base.link_up
        running.clear()
        assert wait_for(lambda: not base.link_up)
        assert base.latest_feedback().flags & StatusFlags.LINK_DOWN
        running.set()
        assert wait_for(lambda: base.link_up)
        assert base.stats.link_losses == 0 and base.stats.reconnects == 0
    finally:
        base.close()
        done.set()
        t.join(2)
        vb.close()


def test_bad_input_over_pty_counted_and_device_keeps_serving():
    rng = np.random.default_rng(3)
    motor = IntegratingMotor(60)
    with VirtualBase(motor, PtyLink(), lockstep=True) as vb:
        vb.start()
        raw = serial.serial_for_url(vb.url, timeout=0.05)
        try:
            raw.write(rng.integers(0, 256, 5000).astype(np.uint8).tobytes())
            raw.write(encode(SetWheels(1, 1), 9))  # before HELLO: refused NOT_READY
            frame = bytearray(encode(SetWheels(1.0000000000000002, 1.0), 0x0101))
            assert frame[1] == 0x05 and frame[5] == 0x01  # a data byte in the first COBS run
            frame[5] ^= 0xFF
            raw.write(bytes(frame))                 # wrong CRC: silently counted
            dec = FrameDecoder()
            got: list = []
            assert wait_for(lambda: got.extend(x for x in dec.feed(raw.read(raw.in_waiting
                                                                            or 1)))
                            or any(isinstance(m, Refuse) for _, m in got))
            (refusal,) = [m for _, m in got if isinstance(m, Refuse)]
            assert (refusal.refused_seq, refusal.error) == (9, 4)
        finally:
            raw.close()
        assert wait_for(lambda: vb.stats.crc_errors >= 1)
        s = vb.stats
        assert s.cobs_errors + s.crc_errors + s.oversized + s.short_frames >= 2
        with SerialDriveBase(vb.url, lockstep=True, control_rate_hz=60) as base:
            base.set_wheel_velocities(6.0, 0.0)
            fb = base.tick()
        assert fb.ticks_left == expected_ticks(6.0 / 60)


class _LossyDevice:
    """Firmware on a real pty with a byte pump that drops chosen reply chunks (a lossy
    line). ``drop(fw, out)`` decides per chunk."""

    def __init__(self, motor, drop, **fw_kw) -> None:
        from apfnav.bridge.firmware import VirtualFirmware

        self.link = PtyLink()
        self.fw = VirtualFirmware(motor, **fw_kw)
        self.drop = drop
        self.dropped = b""
        self._done = threading.Event()
        self._t = threading.Thread(target=self._pump, daemon=True)
        self._t.start()

    def _pump(self) -> None:
        while not self._done.is_set():
            data = self.link.receive(0.005)
            now = time.monotonic()
            out = (self.fw.receive(data, now) if data else b"") + self.fw.poll(now)
            if out and self.drop(self.fw, out):
                self.dropped += out
                continue
            self.link.send(out)

    def close(self) -> None:
        self._done.set()
        self._t.join(2)
        self.link.close()


def test_lockstep_lost_reply_is_retransmitted_without_a_second_step():
    motor = IntegratingMotor(60)
    state = {"dropped": False}

    def drop_first_step_reply(fw, out):
        if fw.stats.ticks == 1 and not state["dropped"]:
            state["dropped"] = True
            return True
        return False

    dev = _LossyDevice(motor, drop_first_step_reply, lockstep=True)
    try:
        with SerialDriveBase(dev.link.url, lockstep=True, control_rate_hz=60) as base:
            base.set_wheel_velocities(6.0, 3.0)
            fb = base.tick()
            assert fb.ticks_left == expected_ticks(6.0 / 60)
            assert fb.ticks_right == expected_ticks(3.0 / 60)
            assert motor.n_ticks == 1                 # the retransmission did not step
            assert base.stats.retransmits >= 1
            assert dev.fw.stats.duplicates >= 1
            fb2 = base.tick()
            assert motor.n_ticks == 2 and fb2.ticks_left == expected_ticks(12.0 / 60)
            # the lost reply (and whatever shared its write) shows as a gap on the host
            lost = len([x for x in FrameDecoder().feed(dev.dropped) if isinstance(x, tuple)])
            assert lost >= 1 and base.stats.seq_gaps == lost
    finally:
        dev.close()


def test_lost_device_frames_counted_as_sequence_gaps():
    motor = IntegratingMotor(60)
    state = {"n": 0}

    def drop_some_feedback(fw, out):
        # after the handshake, drop the 5th .. 7th outgoing chunks
        if fw.session_open:
            state["n"] += 1
            return 5 <= state["n"] <= 7
        return False

    dev = _LossyDevice(motor, drop_some_feedback)
    try:
        with SerialDriveBase(dev.link.url, control_rate_hz=60) as base:
            assert wait_for(lambda: state["n"] > 10)
            lost = len([x for x in FrameDecoder().feed(dev.dropped) if isinstance(x, tuple)])
            assert lost >= 3
            assert wait_for(lambda: base.stats.seq_gaps == lost)
            assert base.stats.duplicates == 0 and base.link_up
    finally:
        dev.close()


def test_device_clock_wrap_unwrapped_by_host_ticks_wrap_like_int32():
    """u32 device time wraps after ~71.6 min: the host unwraps it (times equal the motor's
    own, > 2**32 us); int32 tick counters wrap on the wire and are reported wrapped."""
    from apfnav.bridge.protocol import wrap_i32

    motor = IntegratingMotor(60)
    motor.n_ticks = (2**32 - 50_000) * 60 // 1_000_000   # 50 ms before the u32 wrap
    motor.angle = [(2**31 - 200) * motor.wheel.rad_per_tick, 0.0]  # 200 ticks before int32 max
    with VirtualBase(motor, PtyLink(), lockstep=True) as vb:
        vb.start()
        with SerialDriveBase(vb.url, lockstep=True, control_rate_hz=60) as base:
            got = []
            for _ in range(8):
                base.set_wheel_velocities(5.0, -5.0)
                fb = base.tick()
                got.append((fb.device_time_us, fb.ticks_left, motor.time_us,
                            motor.latest_feedback().ticks_left))
    assert got[0][0] < 2**32 < got[-1][0]
    for host_t, host_ticks, motor_t, motor_ticks in got:
        assert host_t == motor_t
        assert host_ticks == wrap_i32(motor_ticks)
    assert got[-1][1] < 0 < got[0][1]   # the left counter wrapped through int32 max


def test_handshake_state_machine():
    """bridge/handshake.py: HELLO retry pacing, the CONFIGURE ack completing a session
    (and only that ack), sessions counted for reconnects, restart and back-off, and the
    version probe started once on a BAD_VERSION refusal."""
    from apfnav.bridge.handshake import HELLO_RETRY_S, VERSION_PROBE_S, Handshake

    hs = Handshake()
    assert hs.hello_due(0.0) and not hs.expects_reply() and not hs.had_session
    hs.hello_sent(5, 0.0)
    assert hs.expects_reply() and not hs.hello_due(HELLO_RETRY_S / 2)
    assert hs.hello_due(2 * HELLO_RETRY_S)
    hs.configure_sent(6)
    assert not hs.acked(5) and not hs.ready  # an ACK of something else
    assert hs.acked(6) and hs.ready and hs.sessions == 1 and hs.had_session
    assert not hs.acked(6) and hs.sessions == 1  # a duplicate ACK changes nothing
    assert not hs.hello_due(100.0) and not hs.expects_reply()
    hs.down()
    assert not hs.ready and hs.had_session
    hs.restart(retry_at_s=10.0)  # back off: no HELLO before 10 s + the retry interval
    assert not hs.hello_due(10.05) and hs.hello_due(10.0 + 2 * HELLO_RETRY_S)
    hs.hello_sent(7, 11.0)
    hs.configure_sent(8)
    assert hs.acked(8) and hs.sessions == 2  # a reconnect
    probe = Handshake()
    assert probe.refused_version(1.0) == (2, 1)  # one HELLO of each older version
    assert not probe.hello_due(1.0)  # no HELLO of ours while the probe runs
    assert probe.probe_running(1.0) and not probe.probe_running(1.0 + VERSION_PROBE_S)
    assert not probe.probe_expired(1.0 + VERSION_PROBE_S / 2)
    assert probe.probe_expired(1.0 + VERSION_PROBE_S)
    assert probe.refused_version(2.0) is None  # refused again: give up
    assert "refused protocol version 3" in probe.refusal_text("/dev/x")
    assert "version 2, 1" in probe.refusal_text("/dev/x")
