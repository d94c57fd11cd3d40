"""Fault injection: a lost link stops the robot and ends the session, a bug is not bad
input, and bad inputs are refused with exit 2.

The device is a real ``apfnav virtual-base CONFIG --link tcp:0`` process (real time);
between it and the host's :class:`SerialDriveBase` sits
:class:`apfnav.bridge.fault_proxy.FaultProxy` on 127.0.0.1, which corrupts, drops,
duplicates, delays and cuts bytes. The base process is killed (SIGKILL) or paused
(SIGSTOP / SIGCONT). No timing thresholds: the tests assert states, counters and the
frames the host sent; ``benchmarks/faults.py`` measures the times.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from apfnav.bridge.fault_proxy import FaultProxy, FaultRates
from apfnav.bridge.protocol import SetWheels
from apfnav.bridge.serial_base import SerialDriveBase

from apfnav.cli import main as cli_main
from apfnav.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERNAL, EXIT_OK
from apfnav.link_watch import BaseGuard, LinkState, LinkWatch

WORLD = """\
world:
  size_m: [6.0, 5.0]
  knowledge: known
robot:
  kinect: {enabled: false}
session:
  start: {xy_m: [1.0, 2.5], yaw_rad: 0.0}
  goal_xy_m: [3.0, 2.5]
  timeout_s: 60
"""

LINK_TIMEOUT_S = 0.3
MAX_TICKS = 600  # 20 s at 30 Hz: a bound on every wait loop, not a threshold


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONUNBUFFERED="1")


@contextlib.contextmanager
def virtual_base(config: Path, *extra: str):
    """``apfnav virtual-base CONFIG --link tcp:0`` in a subprocess: yields (proc, port);
    with ``"--link", "pty"`` in ``extra``: (proc, device path)."""
    link = () if "--link" in extra else ("--link", "tcp:0")
    proc = subprocess.Popen([sys.executable, "-m", "apfnav", "virtual-base", str(config),
                             *link, *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=_env())
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith(("socket://127.0.0.1:", "/dev/")), proc.stderr.read()
        yield proc, (int(url.rsplit(":", 1)[1]) if url.startswith("socket") else url)
    finally:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGCONT)
                proc.terminate()
        proc.wait(timeout=30)
        proc.stdout.close()
        proc.stderr.close()


@pytest.fixture
def world_cfg(tmp_path):
    p = tmp_path / "world.yaml"
    p.write_text(WORLD)
    return p


@contextlib.contextmanager
def host(port: int, rates: FaultRates | None = None, reconnect_s: float = 5.0, seed: int = 0):
    """Proxy + SerialDriveBase + BaseGuard on the virtual base at ``port``."""
    proxy = FaultProxy(port, np.random.default_rng(seed), rates=rates).start()
    base = None
    try:
        base = SerialDriveBase(proxy.url, control_rate_hz=30, link_timeout_s=LINK_TIMEOUT_S,
                               reconnect_interval_s=0.1, connect_timeout_s=10.0)
        yield proxy, base, BaseGuard(base, LinkWatch(LINK_TIMEOUT_S, reconnect_s))
    finally:
        if base is not None:
            base.close()
        proxy.close()


def drive_until(guard: BaseGuard, stop, v: float = 0.2) -> list[LinkState]:
    states = []
    for _ in range(MAX_TICKS):
        states.append(guard.tick(v, 0.0).state)
        if stop(states[-1]):
            return states
    raise AssertionError(f"condition not reached in {MAX_TICKS} ticks: {states[-5:]}")


def ticks_moved(guard: BaseGuard, n: int = 15) -> int:
    """Drive forward for ``n`` ticks, then on until the encoders moved (at most
    MAX_TICKS); return the left encoder's advance."""
    fb = guard.base.latest_feedback()
    before = fb.ticks_left if fb is not None else 0
    for i in range(MAX_TICKS):
        guard.tick(0.2, 0.0)
        moved = guard.base.latest_feedback().ticks_left - before
        if i >= n and moved > 0:
            break
    return moved


# --- bridge level: SerialDriveBase directly, no session -------------------------------

def test_killed_base_link_down_wheels_stop_then_lost(world_cfg):
    with virtual_base(world_cfg) as (proc, port), host(port, reconnect_s=0.5) as (
            proxy, base, guard):
        assert ticks_moved(guard) > 0  # the wheels turn
        t_fault = time.monotonic()
        proc.kill()
        states = drive_until(guard, lambda s: s is LinkState.LOST)
        assert LinkState.STOPPING in states
        first_down = states.index(LinkState.STOPPING)
        assert set(states[first_down + 1:-1]) <= {LinkState.RECONNECTING}
        assert not base.link_up and guard.stops == 1
        # the host's last word to the wheels is a stop, sent after the fault
        assert proxy.first_stop_after(t_fault) is not None
        assert "link timeout 0.3 s" in guard.describe_loss(proxy.url)
        stats = base.link_stats()
        assert stats["frames"] > 0 and stats["link_down_events"] == 1


def test_killed_lockstep_base_on_a_pty_is_lost_with_wheels_stopped(world_cfg):
    with virtual_base(world_cfg, "--link", "pty", "--lockstep") as (proc, path):
        base = SerialDriveBase(path, control_rate_hz=30, lockstep=True,
                               link_timeout_s=LINK_TIMEOUT_S, reconnect_interval_s=0.1,
                               connect_timeout_s=10.0)
        try:
            guard = BaseGuard(base, LinkWatch(LINK_TIMEOUT_S, 0.5))
            assert ticks_moved(guard) > 0
            proc.kill()
            states = drive_until(guard, lambda s: s is LinkState.LOST)
            assert states.count(LinkState.STOPPING) == 1 and guard.stops == 1
            assert not base.link_up and base.stats.link_losses >= 1
        finally:
            base.close()


def test_pause_shorter_than_window_resumes(world_cfg):
    with virtual_base(world_cfg) as (proc, port), host(port, reconnect_s=30.0) as (
            proxy, base, guard):
        assert ticks_moved(guard) > 0
        t_fault = time.monotonic()
        proc.send_signal(signal.SIGSTOP)
        drive_until(guard, lambda s: s is LinkState.RECONNECTING)
        assert proxy.first_stop_after(t_fault) is not None
        proc.send_signal(signal.SIGCONT)
        drive_until(guard, lambda s: s is LinkState.OK)
        assert guard.watch.outages == 1 and guard.watch.recoveries == 1
        assert ticks_moved(guard) > 0  # driving again after the pause
        assert base.stats.link_down_s > 0


def test_pause_longer_than_window_is_lost(world_cfg):
    with virtual_base(world_cfg) as (proc, port), host(port, reconnect_s=0.3) as (
            proxy, base, guard):
        assert ticks_moved(guard) > 0
        proc.send_signal(signal.SIGSTOP)
        states = drive_until(guard, lambda s: s is LinkState.LOST)
        assert states.count(LinkState.STOPPING) == 1
        proc.send_signal(signal.SIGCONT)


def test_cut_cable_reconnects(world_cfg):
    with virtual_base(world_cfg) as (proc, port), host(port, reconnect_s=30.0) as (
            proxy, base, guard):
        assert ticks_moved(guard) > 0
        proxy.cut()
        drive_until(guard, lambda s: s is not LinkState.OK)
        drive_until(guard, lambda s: s is LinkState.OK)
        assert base.stats.reconnects == 1 and base.stats.link_losses == 1
        assert ticks_moved(guard) > 0


def test_one_percent_corruption_drives_and_counts_crc_errors(world_cfg):
    rates = FaultRates(corrupt=0.01, drop=0.002, duplicate=0.002, delay_s=(0.0, 0.01))
    with virtual_base(world_cfg) as (proc, port), host(port, rates=rates) as (
            proxy, base, guard):
        moved = ticks_moved(guard, n=150)
        st = base.stats
        assert moved > 0 and st.crc_errors > 0 and st.frames_good > 100
        assert guard.watch.state is LinkState.OK


# --- session level ---------------------------------------------------------------------

def external_session_cfg(tmp_path: Path, url: str, **serial) -> Path:
    opts = {"port": url, "lockstep": False, "link_timeout_s": 0.5, "reconnect_s": 1.0}
    opts.update(serial)
    text = WORLD + "driver:\n  kind: serial\n  serial:\n" + "".join(
        f"    {k}: {json.dumps(v)}\n" for k, v in opts.items())
    p = tmp_path / "session.yaml"
    p.write_text(text)
    return p


def wait_for_log(log: Path, proc: subprocess.Popen, min_bytes: int = 2000) -> None:
    for _ in range(600):
        if log.exists() and log.stat().st_size >= min_bytes:
            return
        if proc.poll() is not None:
            raise AssertionError(proc.stderr.read().decode())
        time.sleep(0.1)
    raise AssertionError("the session wrote no log")


def wait_for_driving(proxy: FaultProxy, proc: subprocess.Popen) -> None:
    """Until the host has commanded the wheels to turn (a non-zero SET_WHEELS)."""
    for _ in range(1200):
        if any(isinstance(m, SetWheels) and (m.left_rad_s or m.right_rad_s)
               for _, _, m in list(proxy.host_frames)):
            return
        if proc.poll() is not None:
            raise AssertionError(proc.stderr.read().decode())
        time.sleep(0.1)
    raise AssertionError("the session never drove")


def assert_outputs_valid(out: Path) -> dict:
    s = json.loads((out / "summary.json").read_text())
    lines = (out / "log.jsonl").read_text().splitlines()
    assert lines and all(json.loads(x)["t"] >= 0 for x in lines)
    # one builder: a tick whose link was down has the same keys, plus "link"
    keys = [set(json.loads(x)) for x in lines]
    assert all(k - {"link"} == keys[0] for k in keys), [k ^ keys[0] for k in keys]
    assert (out / "session.png").exists()
    return s


@pytest.mark.slow
def test_session_killed_base_ends_link_lost_with_outputs(world_cfg, tmp_path):
    out = tmp_path / "out"
    with virtual_base(world_cfg) as (vb, port):
        proxy = FaultProxy(port, np.random.default_rng(1)).start()
        try:
            cfg = external_session_cfg(tmp_path, proxy.url)
            run = subprocess.Popen([sys.executable, "-m", "apfnav", "run", str(cfg), "--out",
                                    str(out), "--quiet", "--set", "session.timeout_s=600",
                                    "--set", "session.goal_xy_m=[5.5,2.5]"],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env())
            wait_for_driving(proxy, run)
            t_fault = time.monotonic()
            vb.kill()
            _, err = run.communicate(timeout=120)
            assert proxy.first_stop_after(t_fault) is not None
        finally:
            proxy.close()
    assert run.returncode == EXIT_FAILED, err.decode()
    s = assert_outputs_valid(out)
    assert s["end_reason"] == "link_lost" and proxy.url in s["link_lost"]
    assert s["ground_truth"] is False and s["interrupted"] is False
    assert s["link"]["frames"] > 0 and s["link"]["watch"]["outages"] == 1
    assert b"link_lost" in err or b"lost" in err


@pytest.mark.slow
@pytest.mark.parametrize("lockstep", [False, True])
def test_session_killed_pty_base_ends_link_lost_with_wheels_stopped(world_cfg, tmp_path,
                                                                   lockstep):
    """The same over a pty (no proxy in between), lockstep or not: the session's last
    commands are stops, it ends ``link_lost`` naming the device, exit 1, outputs valid."""
    out = tmp_path / "out"
    extra = ("--link", "pty", *(("--lockstep",) if lockstep else ()))
    with virtual_base(world_cfg, *extra) as (vb, path):
        cfg = external_session_cfg(tmp_path, path, lockstep=lockstep)
        run = subprocess.Popen([sys.executable, "-m", "apfnav", "run", str(cfg), "--out",
                                str(out), "--quiet", "--set", "session.timeout_s=600",
                                "--set", "session.goal_xy_m=[5.5,2.5]"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env())
        wait_for_log(out / "log.jsonl", run)
        vb.kill()
        _, err = run.communicate(timeout=120)
    assert run.returncode == EXIT_FAILED, err.decode()
    s = assert_outputs_valid(out)
    assert s["end_reason"] == "link_lost" and path in s["link_lost"]
    assert s["ground_truth"] is False and s["link"]["watch"]["outages"] == 1
    lines = [json.loads(x) for x in (out / "log.jsonl").read_text().splitlines()]
    assert any(x["cmd"] != [0.0, 0.0] for x in lines)  # it drove before the kill
    down = next(i for i, x in enumerate(lines) if "link" in x)
    assert all(x["cmd"] == [0.0, 0.0] for x in lines[down:])
    assert lines[-1]["cmd_source"] == "link_lost"


@pytest.mark.slow
def test_session_paused_base_within_the_reconnect_window_resumes_and_reaches_goal(
        world_cfg, tmp_path):
    """The base process stopped (SIGSTOP) for longer than the link timeout and shorter
    than the reconnect window: the session stops the wheels, pauses its pipeline, resumes
    when the base answers again and still reaches the goal (exit 0)."""
    out = tmp_path / "out"
    with virtual_base(world_cfg) as (vb, port):
        proxy = FaultProxy(port, np.random.default_rng(3)).start()
        try:
            cfg = external_session_cfg(tmp_path, proxy.url, reconnect_s=30.0)
            run = subprocess.Popen([sys.executable, "-m", "apfnav", "run", str(cfg), "--out",
                                    str(out), "--quiet"],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env())
            wait_for_driving(proxy, run)
            t_fault = time.monotonic()
            vb.send_signal(signal.SIGSTOP)
            time.sleep(1.5)  # the scenario: three link timeouts of silence, not a threshold
            vb.send_signal(signal.SIGCONT)
            _, err = run.communicate(timeout=300)
            assert proxy.first_stop_after(t_fault) is not None
        finally:
            proxy.close()
    assert run.returncode == EXIT_OK, err.decode()
    s = assert_outputs_valid(out)
    assert s["end_reason"] == "goal_reached" and s["ground_truth"] is False
    link = s["link"]
    assert link["watch"]["outages"] == 1 and link["watch"]["recoveries"] == 1
    # the link statistics of issue 10, in summary.json
    assert {"frames", "crc_errors", "seq_gaps", "duplicates", "reconnects", "rtt_p50_ms",
            "rtt_p99_ms", "link_down_s"} <= set(link)
    assert link["frames"] > 0 and link["link_down_s"] > 0 and link["link_down_events"] == 1
    assert 0 < link["rtt_p50_ms"] <= link["rtt_p99_ms"]
    lines = [json.loads(x) for x in (out / "log.jsonl").read_text().splitlines()]
    down = [i for i, x in enumerate(lines) if "link" in x]
    assert down and all(lines[i]["cmd"] == [0.0, 0.0] for i in down)
    assert down[-1] < len(lines) - 1 and "link" not in lines[-1]  # driving again after


@pytest.mark.parametrize("during", ["stepping", "sensing"])
def test_session_sim_base_whose_physics_server_dies_ends_link_lost(monkeypatch, world_cfg,
                                                                 tmp_path, during):
    """The PyBullet client of a simulated base is disconnected from outside the base mid-run
    (as when a GUI window is closed or a shared-memory server dies), either inside a physics
    step or after the step while the session reads the world: the base raises
    BaseUnreachable, the wheels are commanded to stop, and after the reconnect window the
    session ends ``link_lost`` with exit 1 and its outputs written."""
    import pybullet as p

    from apfnav import build

    real_build = build.build_session_parts
    seen: dict = {}

    def build_with_a_dying_server(*a, **k):
        parts = real_build(*a, **k)
        world = parts.world

        steps_per_tick = round(240 / parts.base.control_rate_hz)

        def kill() -> None:
            # "sensing": after the last physics step of a tick, so that step succeeds
            boundary = during == "stepping" or world.steps % steps_per_tick == 0
            if "killed_at_s" not in seen and world.time_s >= 1.0 and boundary:
                seen["killed_at_s"] = world.time_s
                seen["cmd_at_kill"] = parts.base.commanded_wheel_velocities
                p.disconnect(physicsClientId=world.client)

        world.add_step_callback(kill, before=during == "stepping")
        seen["parts"] = parts
        return parts

    monkeypatch.setattr(build, "build_session_parts", build_with_a_dying_server)
    out = tmp_path / "out"
    rc = cli_main(["run", str(world_cfg), "--out", str(out), "--quiet",
                   "--set", "session.goal_xy_m=[5.5,2.5]", "--set", "session.timeout_s=600",
                   "--set", "driver.serial.reconnect_s=0.5"])
    assert rc == EXIT_FAILED
    assert seen["cmd_at_kill"] != (0.0, 0.0)  # it was driving when the server died
    assert seen["parts"].base.commanded_wheel_velocities == (0.0, 0.0)
    s = assert_outputs_valid(out)
    assert s["end_reason"] == "link_lost" and s["interrupted"] is False
    assert "physics server" in s["link_lost"] and s["driver"] in s["link_lost"]
    assert s["link"]["watch"]["outages"] == 1 and s["link"]["watch"]["state"] == "lost"
    assert s["time_s"] == pytest.approx(seen["killed_at_s"], abs=0.05)  # its clock stopped
    assert s["ground_truth"] is True and s["path_length_m"] > 0.1


@pytest.mark.slow
def test_session_external_base_with_corruption_reaches_goal_exit_0(world_cfg, tmp_path):
    out = tmp_path / "out"
    with virtual_base(world_cfg) as (vb, port):
        proxy = FaultProxy(port, np.random.default_rng(2),
                           rates=FaultRates(corrupt=0.01)).start()
        try:
            cfg = external_session_cfg(tmp_path, proxy.url, reconnect_s=5.0)
            run = subprocess.run([sys.executable, "-m", "apfnav", "run", str(cfg), "--out",
                                  str(out), "--quiet"], capture_output=True, env=_env(),
                                 timeout=300)
        finally:
            proxy.close()
    assert run.returncode == EXIT_OK, run.stderr.decode()
    s = assert_outputs_valid(out)
    assert s["end_reason"] == "goal_reached" and s["reached_goal"] is True
    assert s["ground_truth"] is False and s["goal_error_m"] is None
    assert s["path_length_m"] > 1.0  # from odometry: the host's world never moved
    assert s["link"]["crc_errors"] > 0


def test_session_clock_starts_at_the_session_start_not_the_device_uptime(world_cfg, tmp_path):
    """A real-time base that has been up for longer than the session's timeout: the
    session still runs its whole timeout (before: it ended after one tick with
    ``timeout``, its clock being the device's uptime)."""
    out = tmp_path / "out"
    timeout_s = 1.0
    with virtual_base(world_cfg) as (vb, port):
        with SerialDriveBase(f"socket://127.0.0.1:{port}", control_rate_hz=30,
                             connect_timeout_s=10.0) as probe:
            for _ in range(MAX_TICKS):  # until the device clock is past the timeout
                fb = probe.tick()
                if fb is not None and fb.device_time_us > 2e6 * timeout_s:
                    break
            assert fb.device_time_us > 2e6 * timeout_s
        cfg = external_session_cfg(tmp_path, f"socket://127.0.0.1:{port}")
        rc = cli_main(["run", str(cfg), "--out", str(out), "--quiet",
                       "--set", f"session.timeout_s={timeout_s}"])
    assert rc == EXIT_FAILED
    s = assert_outputs_valid(out)
    assert s["end_reason"] == "timeout" and s["ground_truth"] is False
    t = [json.loads(x)["t"] for x in (out / "log.jsonl").read_text().splitlines()]
    assert t[0] < 0.1 and t[-1] >= timeout_s and len(t) > 10
    assert s["time_s"] == pytest.approx(t[-1])


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_stops_and_writes_outputs(world_cfg, tmp_path, sig):
    out = tmp_path / "out"
    run = subprocess.Popen([sys.executable, "-m", "apfnav", "run", str(world_cfg), "--out",
                            str(out), "--quiet", "--set", "session.timeout_s=600",
                            "--set", "session.goal_xy_m=[5.5,2.5]"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env())
    wait_for_log(out / "log.jsonl", run)
    run.send_signal(sig)
    _, err = run.communicate(timeout=60)
    assert run.returncode == EXIT_FAILED, err.decode()
    s = assert_outputs_valid(out)
    assert s["interrupted"] is True and s["end_reason"] == "interrupted"


# --- bugs are not bad input --------------------------------------------------------------

def test_internal_error_in_plan_exits_3_with_traceback(monkeypatch, capsys):
    from apfnav.nav.astar import AStarPlanner

    def broken(self, *a, **k):
        raise ValueError("index arithmetic went wrong")  # a bug, though a ValueError

    monkeypatch.setattr(AStarPlanner, "plan", broken)
    rc = cli_main(["plan", "--map", str(Path(__file__).parent / "data" / "u_trap.map"),
                   "--start", "28,20", "--goal", "50,20", "--planner", "astar"])
    err = capsys.readouterr().err
    assert rc == EXIT_INTERNAL
    assert "Traceback" in err and "index arithmetic" in err and "report" in err


def test_internal_error_in_session_exits_3(monkeypatch, capsys, world_cfg, tmp_path):
    from apfnav import build

    def broken(*a, **k):
        raise OSError("a bug in the session builder")  # an OSError is not bad input

    monkeypatch.setattr(build, "build_session_parts", broken)
    rc = cli_main(["run", str(world_cfg), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_INTERNAL and "Traceback" in err and "bug" in err


# --- bad inputs: exit 2, one message naming the file, no traceback --------------------------

def alias_bomb(levels: int = 9) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]"
              for i in range(1, levels + 1)]
    return "\n".join(lines) + "\n"


def make_bad_inputs(d: Path) -> list[tuple[list[str], str]]:
    """(argv, text the message must contain) for each bad input of issue 10."""
    np.save(d / "zero.npy", np.zeros((0, 4), bool))
    (d / "empty.npy").write_bytes(b"")
    (d / "m0.pgm").write_bytes(b"P5 2 2 0\n\0\0\0\0")
    (d / "trunc.pgm").write_bytes(b"P5 4 4 255\n\0\0")
    (d / "neg.pgm").write_bytes(b"P5 -4 4 255\n" + bytes(16))
    for name in ("m0", "trunc", "neg"):
        (d / f"{name}.yaml").write_text(f"image: {name}.pgm\nresolution: 0.05\n"
                                        "origin: [0, 0, 0]\n")
    (d / "list.yaml").write_text("image: [a.pgm, b.pgm]\nresolution: 0.05\norigin: [0, 0, 0]\n")
    (d / "huge.map").write_text("type octile\nheight 1000000\nwidth 1000000\nmap\n")
    (d / "neg.map").write_text("type octile\nheight -3\nwidth 4\nmap\n")
    (d / "bomb.yaml").write_text(alias_bomb())
    (d / "loop.yaml").write_text("world: &w\n  walls: [*w]\n")
    (d / "deep.yaml").write_text("world: " + "[" * 5000 + "]" * 5000 + "\n")
    (d / "bad.urdf").write_text('<robot name="x"><link name="a"></robot')
    (d / "urdf.yaml").write_text("robot:\n  urdf: bad.urdf\n")

    def plan(m: str) -> list[str]:
        return ["plan", "--map", str(d / m), "--start", "0,0", "--goal", "1,1"]

    def run(c: str) -> list[str]:
        return ["run", str(d / c), "--out", str(d / "never"), "--quiet"]

    return [
        (plan("zero.npy"), "zero.npy: expected a non-empty 2-D array"),
        (plan("empty.npy"), "empty.npy: not a valid .npy"),
        (plan("m0.yaml"), "m0.pgm: PGM maxval must be in [1, 65535], got 0"),
        (plan("trunc.yaml"), "trunc.pgm: truncated PGM"),
        (plan("neg.yaml"), "neg.pgm: map dimensions must be >= 1"),
        (plan("list.yaml"), "list.yaml: key 'image' must be a file name"),
        (plan("huge.map"), "huge.map: map of 1000000 x 1000000 = 1e+12 cells exceeds"),
        (plan("neg.map"), "neg.map: map dimensions must be >= 1"),
        (run("bomb.yaml"), "bomb.yaml:"),
        (run("loop.yaml"), "loop.yaml:1: recursive YAML alias"),
        (run("deep.yaml"), "deep.yaml:1: YAML nested deeper than"),
        (run("urdf.yaml"), "bad.urdf:1: not a valid URDF"),
    ]


def test_every_bad_input_exits_2_naming_the_file(tmp_path, capsys):
    for argv, text in make_bad_inputs(tmp_path):
        rc = cli_main(argv)
        err = capsys.readouterr().err
        assert rc == EXIT_BAD_INPUT, (argv, err)
        assert text in err and "Traceback" not in err, (argv, err)
        assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "never").exists()


def test_alias_bomb_is_refused_before_expansion():
    import yaml

    from apfnav.config_yaml import expanded_size
    from apfnav.errors import InputError

    node = yaml.compose(alias_bomb(3), Loader=yaml.SafeLoader)
    # 9 scalars + 1 list, then 9 copies of the level below + 1 per level, plus keys
    assert expanded_size(node, "x") == 1 + 4 + 10 + 91 + 820 + 7381
    with pytest.raises(InputError, match="aliases expand to more than 100000"):
        expanded_size(yaml.compose(alias_bomb(9), Loader=yaml.SafeLoader), "bomb.yaml")


def test_alias_bomb_and_huge_header_are_refused_before_the_heavy_imports(tmp_path):
    """The bomb and the huge header are refused by the light readers alone: neither the
    config schema (pydantic, and through it every parameter class and SciPy) nor NumPy's
    allocation of the map is reached (benchmarks/faults.py measures the time and RSS)."""
    (tmp_path / "bomb.yaml").write_text(alias_bomb())
    (tmp_path / "huge.map").write_text("type octile\nheight 1000000\nwidth 1000000\nmap\n")
    child = ("import json, sys\nfrom apfnav.cli import main\nrc = main(json.loads(sys.argv[1]))\n"
             "print(json.dumps([rc, sorted(m for m in ('apfnav.config', 'scipy', 'pydantic')"
             " if m in sys.modules)]))")
    for argv in (["run", str(tmp_path / "bomb.yaml"), "--quiet"],
                 ["plan", "--map", str(tmp_path / "huge.map"), "--start", "0,0", "--goal",
                  "1,1"]):
        run = subprocess.run([sys.executable, "-c", child, json.dumps(argv)],
                             capture_output=True, text=True, env=_env(), timeout=120)
        rc, heavy = json.loads(run.stdout.splitlines()[-1])
        assert rc == EXIT_BAD_INPUT and "Traceback" not in run.stderr, run.stderr
        assert heavy == [], (argv, heavy)


def test_plan_refused_up_front_when_it_exceeds_the_memory_budget(tmp_path, capsys):
    from apfnav.nav.planner import PLAN_BYTES_PER_CELL, PlanTooLarge, check_plan_size

    need = 10_000 * 10_000 * PLAN_BYTES_PER_CELL["midpoint"]
    with pytest.raises(PlanTooLarge, match=f"needs about {need / 1e9:.1f} GB"):
        check_plan_size((10_000, 10_000), "midpoint")
    assert check_plan_size((100, 100), "midpoint") == 100 * 100 * 64
    np.save(tmp_path / "m.npy", np.zeros((200, 200), bool))
    rc = cli_main(["plan", "--map", str(tmp_path / "m.npy"), "--start", "1,1", "--goal",
                   "5,5", "--max-memory-mb", "1"])
    assert rc == EXIT_BAD_INPUT and "more than the budget" in capsys.readouterr().err
    rc = cli_main(["plan", "--map", str(tmp_path / "m.npy"), "--start", "1,1", "--goal",
                   "5,5", "--max-cells", "1000"])
    assert rc == EXIT_BAD_INPUT and "--max-cells" in capsys.readouterr().err
