"""Hardware in the loop without hardware: the PyBullet simulated base served as a
virtual motor base, driven through the serial drive base.

* lockstep over a real pty reproduces the direct simulated run exactly (ticks, device
  time, bumper flags -- with slip noise from the seeded generator);
* the device watchdog stops the simulated wheels (real time) and the host sees the flag;
* ``apfnav virtual-base`` prints its URL first, drives like the direct run, exits 0 on
  SIGINT; bad arguments exit 2.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from apfnav.bridge.links import PtyLink
from apfnav.bridge.serial_base import SerialDriveBase
from apfnav.bridge.virtual_base import VirtualBase
from apfnav.robot.drive import DriveBase, RecordingDriveBase, StatusFlags
from apfnav.robot.sim_base import make_sim

REPO = Path(__file__).resolve().parents[1]
SPEC = {  # a wall 0.5 m ahead of the robot: the run ends pushing against it (BUMPER)
    "boxes": [{"center_m": [1.6, 1.0], "size_m": [0.2, 2.0, 0.5]}],
    "robot_start": {"xy_m": [1.0, 1.0], "yaw_rad": 0.0},
}


def script(base: DriveBase) -> list:
    """Scripted commands through the DriveBase interface; the tick() results."""
    out = []
    for i in range(75):
        if i < 10:
            base.set_wheel_velocities(4.0, 4.5)
        elif i < 20:
            base.set_twist(0.2, -0.8)
        elif i == 20:
            base.stop()
        elif i < 30:
            pass  # coast on the last command (stopped)
        else:
            base.set_twist(0.4, 0.0)
        out.append(base.tick())
    return out


def test_lockstep_over_pty_reproduces_direct_sim_exactly():
    world, sim = make_sim(spec=SPEC, seed=11, slip_noise_std=0.02)
    try:
        direct = script(sim)
    finally:
        world.close()
    world, sim = make_sim(spec=SPEC, seed=11, slip_noise_std=0.02)
    try:
        with VirtualBase(sim, PtyLink(), lockstep=True) as vb:
            vb.start()
            with SerialDriveBase(vb.url, lockstep=True, control_rate_hz=30) as base:
                served = script(base)
                stats = base.stats
    finally:
        world.close()
    assert served == direct  # the measured velocities (v3) are not compared
    assert any(fb.flags & StatusFlags.BUMPER for fb in direct)
    assert direct[-1].ticks_left > 3000 and direct[-1].device_time_us == 75 * 1_000_000 // 30
    assert stats.seq_gaps == 0 and stats.crc_errors == 0


def test_virtual_base_reports_the_commanded_wheel_velocity():
    """Protocol v3 through the Python virtual base on the simulated (PyBullet) motors,
    lockstep over a pty: after the ramp (5 rad/s at 40 rad/s^2: 0.125 s) and 1 s of
    settling, every FEEDBACK reports the set-points within the same 2 % band as the C
    firmware's PI test plus one encoder tick per sampling period of the base (50 Hz:
    0.12 rad/s) and the 0.5 mrad/s rounding."""
    world, sim = make_sim(seed=0)
    left_cmd, right_cmd = 5.0, -2.5  # turns on the spot: no wall in reach
    try:
        with VirtualBase(sim, PtyLink(), lockstep=True) as vb:
            vb.start()
            with SerialDriveBase(vb.url, lockstep=True, control_rate_hz=30) as base:
                base.set_wheel_velocities(left_cmd, right_cmd)
                fbs = [base.tick() for _ in range(45)]  # 1.5 s
        quantum = sim.wheel.rad_per_tick * sim.feedback_rate_hz + 0.5e-3
    finally:
        world.close()
    for fb in fbs[30:]:
        assert fb.velocity_left_rad_s == pytest.approx(left_cmd, abs=0.02 * 5.0 + quantum)
        assert fb.velocity_right_rad_s == pytest.approx(right_cmd, abs=0.02 * 2.5 + quantum)


class SlowDevice(RecordingDriveBase):
    """The simulated motors behind a device that takes ``delay_s`` of wall time per step,
    as on a heavily loaded machine (the virtual base's one thread answers nothing then,
    not even heartbeats)."""

    def __init__(self, base: DriveBase, delay_s: float) -> None:
        super().__init__(base, lambda: 0.0)
        self.delay_s = delay_s

    def tick(self):
        time.sleep(self.delay_s)
        return super().tick()


def drive_guarded(guard, n: int) -> tuple[list, list]:
    states, feedback = [], []
    for _ in range(n):
        step = guard.tick(0.3, 0.4)
        states.append(step.state)
        feedback.append(step.feedback)
    return states, feedback


def test_slow_lockstep_device_is_waited_for_not_lost():
    """Every exchange takes longer than the host's link timeout (0.25 s against 0.05 s):
    in lockstep the link is judged by exchanges, so no tick is judged down, no STOP is
    sent, and the run is the direct run, step for step (before: each slow exchange was
    abandoned after the link timeout and the session paused and stopped the wheels)."""
    from apfnav.link_watch import BaseGuard, LinkState, LinkWatch

    world, sim = make_sim(spec=SPEC, seed=3)
    try:
        direct = []
        for _ in range(6):
            sim.set_twist(0.3, 0.4)
            direct.append(sim.tick())
    finally:
        world.close()
    world, sim = make_sim(spec=SPEC, seed=3)
    try:
        with VirtualBase(SlowDevice(sim, 0.25), PtyLink(), lockstep=True) as vb:
            vb.start()
            with SerialDriveBase(vb.url, lockstep=True, control_rate_hz=30,
                                 link_timeout_s=0.05, reply_timeout_s=5.0) as base:
                guard = BaseGuard(base, LinkWatch(0.05, 1.0, lockstep=True))
                states, served = drive_guarded(guard, 6)
                stats = base.stats
    finally:
        world.close()
    assert states == [LinkState.OK] * 6 and guard.stops == 0
    assert guard.watch.missed_exchanges == 0 and stats.link_down_events == 0
    assert served == direct


def test_lockstep_device_silent_past_the_reply_budget_is_down():
    """A lockstep device that answers nothing within the exchange budget (here 0.2 s for a
    1.5 s step) is judged down on that one exchange (STOP sent once); when it answers
    again, the link is back."""
    from apfnav.link_watch import BaseGuard, LinkState, LinkWatch

    world, sim = make_sim(spec=SPEC, seed=3)
    try:
        slow = SlowDevice(sim, 0.0)
        with VirtualBase(slow, PtyLink(), lockstep=True) as vb:
            vb.start()
            with SerialDriveBase(vb.url, lockstep=True, control_rate_hz=30,
                                 link_timeout_s=0.05, reply_timeout_s=0.2) as base:
                guard = BaseGuard(base, LinkWatch(0.05, 10.0, lockstep=True))
                assert drive_guarded(guard, 2)[0] == [LinkState.OK] * 2
                slow.delay_s = 1.5
                step = guard.tick(0.3, 0.4)
                assert step.state is LinkState.STOPPING and guard.stops == 1
                assert guard.watch.missed_exchanges == 1
                slow.delay_s = 0.0  # the device answers again: the link comes back
                for _ in range(60):  # a bound, not a threshold
                    if guard.tick(0.0, 0.0).state is LinkState.OK:
                        break
                assert guard.watch.state is LinkState.OK and guard.watch.recoveries == 1
                assert "stop" in [kind for _, kind in slow.log]  # the STOP reached it
    finally:
        world.close()


@pytest.mark.slow
def test_watchdog_stops_simulated_wheels_real_time():
    world, sim = make_sim(seed=0)
    rec = RecordingDriveBase(sim, lambda: sim.world.time_s)
    try:
        with VirtualBase(rec, PtyLink()) as vb:
            vb.start()
            with SerialDriveBase(vb.url, control_rate_hz=30) as base:
                base.set_wheel_velocities(1.5, 1.5)
                for _ in range(6):
                    base.tick()
                deadline = time.monotonic() + 5.0
                while not base.latest_feedback().flags & StatusFlags.WATCHDOG_TRIPPED:
                    assert time.monotonic() < deadline, "watchdog flag never reported"
                    time.sleep(0.01)
                t_set = max(t for t, kind in rec.log if kind == "set")
                t_stop = [t for t, kind in rec.log if kind == "stop" and t > t_set][0]
                # commanded stop within the timeout + one control period (sim time)
                assert 0.5 - 1e-9 <= t_stop - t_set <= 0.5 + 1 / 30 + 1e-9 <= 1.2 * 0.5
                # and the wheels stand still (decelerating at 40 rad/s^2 takes 37.5 ms)
                time.sleep(0.2)
                a = base.latest_feedback()
                time.sleep(0.1)
                b = base.latest_feedback()
                assert b.device_time_us > a.device_time_us
                assert (a.ticks_left, a.ticks_right) == (b.ticks_left, b.ticks_right)
                assert b.flags & StatusFlags.WATCHDOG_TRIPPED
                assert base.link_up
    finally:
        world.close()


def _cli(*args: str, **kw) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "apfnav", "virtual-base", *args],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, **kw)


@pytest.mark.slow
@pytest.mark.parametrize("link", ["pty", "tcp:0", "pty+symlink"])
def test_cli_serves_config_world_and_exits_cleanly(link, tmp_path):
    cfg = REPO / "configs" / "serial_hil.yaml"
    extra = ["--symlink", str(tmp_path / "vbase")] if link == "pty+symlink" else []
    proc = _cli(str(cfg), "--link", link.split("+")[0], "--lockstep", *extra)
    try:
        url = proc.stdout.readline().strip()
        expected = {"pty": "/dev/pts/", "tcp:0": "socket://127.0.0.1:",
                    "pty+symlink": str(tmp_path / "vbase")}[link]
        assert url.startswith(expected), url
        if extra:
            assert os.path.realpath(url).startswith("/dev/pts/")
        from apfnav.config import load_config
        c = load_config(cfg)
        with SerialDriveBase(url, lockstep=True,
                             control_rate_hz=c.session.control_rate_hz) as base:
            served = script(base)
        world, sim = make_sim(spec=c.world_spec(), seed=c.session.seed,
                              control_rate_hz=c.session.control_rate_hz)
        try:
            direct = script(sim)
        finally:
            world.close()
        assert served == direct
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
        assert "stopped after" in proc.stderr.read()
        if extra:
            assert not os.path.lexists(url)  # the symlink is removed on exit
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.parametrize("argv, message", [
    (["configs/serial_hil.yaml", "--link", "serial9"], "serial9"),
    (["configs/does_not_exist.yaml", "--link", "pty"], "does_not_exist"),
])
def test_cli_bad_input_exit_2(argv, message):
    proc = _cli(*argv)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert message in err and "Traceback" not in err
    assert out == ""


@pytest.mark.slow
def test_session_over_serial_lockstep_equals_direct_sim_session(tmp_path):
    """Switching the driver is one line of config: `apfnav run configs/serial_hil.yaml`
    (virtual base on a pty, lockstep) and the same with driver.kind=sim give the same
    session, to the last bit of every summary figure."""
    import json

    summaries = {}
    for kind in ("serial", "sim"):
        out = tmp_path / kind
        res = subprocess.run(
            [sys.executable, "-m", "apfnav", "run", "configs/serial_hil.yaml", "--out",
             str(out), "--set", f"driver.kind={kind}", "--set", "output.plot=false",
             "--set", "output.progress=false"],
            cwd=REPO, capture_output=True, text=True, timeout=240)
        assert res.returncode in (0, 1), res.stderr[-2000:]
        summaries[kind] = json.loads((out / "summary.json").read_text())
    serial, sim = summaries["serial"], summaries["sim"]
    assert serial["driver"].startswith("serial") and sim["driver"] == "sim"
    for key in ("reached_goal", "collisions", "time_s", "path_length_m", "min_clearance_m",
                "replans", "odometry_error_m"):
        assert serial[key] == sim[key], key
