"""Fault matrix: what a lost, paused, cut or noisy link and bad inputs do.

    python benchmarks/faults.py [--quick] [--json FILE] [--seed S]

Link faults (bridge level): the device is ``apfnav virtual-base WORLD --link tcp:0``
(real time) in its own process; the host is a
:class:`apfnav.bridge.serial_base.SerialDriveBase` at 30 Hz with ``link_timeout_s``
0.3 s, driven through :class:`apfnav.link_watch.BaseGuard` (what the session uses),
connected through :class:`apfnav.bridge.fault_proxy.FaultProxy` on 127.0.0.1. Per
fault: the outcome (``lost``, ``resumed``, ``reconnected``, ``drove``), the wall time
from the fault to the host commanding the wheels to stop (the guard's ``stopping``
tick, ms), and whether the outputs (here: the host's link counters) are consistent.
Session level: a real ``apfnav run`` against the external base, the base killed
mid-session (exit 1, ``link_lost``, outputs valid) and SIGTERM (exit 1, outputs); and a
session on the simulated base whose PyBullet physics server is disconnected mid-run
(exit 1, ``link_lost``, outputs valid; stop ms from the disconnect to the STOP).

Lockstep (a pty, ``--lockstep``): the device paused for 0.5 s, longer than the link
timeout and shorter than the exchange budget (the host waits: no stop, it drives on;
docs/protocol.md "Lockstep link timeout"), and the device killed (lost, wheels stopped).

Bad inputs: each bad input of issue 10 through the CLI in a fresh process: refused
when the exit code is 2 with a one-line message and no traceback; reported: the time
inside ``apfnav.cli.main`` (the command's own imports included, as a user runs it), the
time from the start of the child's code, the child's own peak RSS (VmHWM: interpreter
and imports included) and how much ``cli.main`` raised that peak.

JSON keys: ``faults_survived``, ``faults_total``, ``stop_after_link_loss_ms_max``,
``bad_inputs_refused``, ``bad_inputs_total``, and the rows. Target: every fault ends
with the wheels stopped within the link timeout plus one control period, outputs
valid, and every bad input refused with exit 2. The machine is shared and noisy.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from apfnav.bridge.fault_proxy import FaultProxy, FaultRates
from apfnav.bridge.protocol import SetWheels
from apfnav.bridge.serial_base import SerialDriveBase

from apfnav.link_watch import BaseGuard, LinkState, LinkWatch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from test_faults import WORLD, make_bad_inputs, virtual_base  # noqa: E402 - shared

LINK_TIMEOUT_S = 0.3
RATE_HZ = 30
MAX_TICKS = 900


def _until(guard: BaseGuard, cond, v: float = 0.2) -> tuple[LinkState, float | None]:
    """Drive until ``cond(state)``; return the state and the wall time of the first
    ``stopping`` tick seen (or None)."""
    t_stop = None
    for _ in range(MAX_TICKS):
        state = guard.tick(v, 0.0).state
        if state is LinkState.STOPPING and t_stop is None:
            t_stop = time.monotonic()
        if cond(state):
            return state, t_stop
    return guard.watch.state, t_stop


def _finish(row: dict, base: SerialDriveBase, ok: bool, t0: float,
            t_stop: float | None) -> None:
    """Fill a bridge-level row: outputs valid when the host's link counters have frames
    and serialise; survived; stop ms from the fault (``t0``) to the first stopping tick."""
    stats = base.link_stats()
    row["outputs_valid"] = bool(stats["frames"] > 0 and json.dumps(stats))
    row["survived"] = bool(ok)
    if t_stop is not None:
        row["stop_ms"] = (t_stop - t0) * 1e3


def link_fault(world: Path, name: str, seed: int, quick: bool) -> dict:
    """One bridge-level fault; returns the table row."""
    rates = {"corrupt 1%": FaultRates(corrupt=0.01), "drop 1%": FaultRates(drop=0.01),
             "duplicate 1%": FaultRates(duplicate=0.01),
             "delay 0-80 ms": FaultRates(delay_s=(0.0, 0.08))}.get(name)
    window = {"pause 0.5 s": 30.0, "pause > window": 0.5, "cut cable": 30.0}.get(name, 1.0)
    row = {"fault": name, "outcome": "?", "stop_ms": None, "exit": None, "outputs_valid": False}
    with virtual_base(world) as (proc, port):
        proxy = FaultProxy(port, np.random.default_rng(seed), rates=rates).start()
        base = SerialDriveBase(proxy.url, control_rate_hz=RATE_HZ,
                               link_timeout_s=LINK_TIMEOUT_S, reconnect_interval_s=0.1,
                               connect_timeout_s=10.0)
        guard = BaseGuard(base, LinkWatch(LINK_TIMEOUT_S, window))
        try:
            for _ in range(RATE_HZ):  # one second of driving
                guard.tick(0.2, 0.0)
            t0 = time.monotonic()
            if name == "kill base":
                proc.kill()
                state, t_stop = _until(guard, lambda s: s is LinkState.LOST)
                ok = state is LinkState.LOST and proxy.first_stop_after(t0) is not None
                row["outcome"] = "lost, wheels stopped" if ok else state.value
            elif name.startswith("pause"):
                proc.send_signal(signal.SIGSTOP)
                if name == "pause 0.5 s":
                    _, t_stop = _until(guard, lambda s: s is LinkState.RECONNECTING)
                    time.sleep(max(0.0, 0.5 - (time.monotonic() - t0)))
                    proc.send_signal(signal.SIGCONT)
                    state, _ = _until(guard, lambda s: s is LinkState.OK)
                    ok = state is LinkState.OK and guard.watch.recoveries == 1
                    row["outcome"] = "resumed" if ok else state.value
                else:
                    state, t_stop = _until(guard, lambda s: s is LinkState.LOST)
                    proc.send_signal(signal.SIGCONT)
                    ok = state is LinkState.LOST
                    row["outcome"] = "lost, wheels stopped" if ok else state.value
            elif name == "cut cable":
                proxy.cut()
                _, t_stop = _until(guard, lambda s: s is not LinkState.OK)
                state, _ = _until(guard, lambda s: s is LinkState.OK)
                ok = state is LinkState.OK and base.stats.reconnects == 1
                row["outcome"] = "reconnected" if ok else state.value
            else:
                t_stop = None
                n = RATE_HZ * (3 if quick else 10)
                before = base.latest_feedback().ticks_left
                for _ in range(n):
                    guard.tick(0.2, 0.0)
                moved = base.latest_feedback().ticks_left - before
                st = base.stats
                ok = moved > 0 and guard.watch.outages == 0
                if name.startswith("corrupt"):
                    ok = ok and st.crc_errors > 0
                row["outcome"] = (f"drove ({st.crc_errors} CRC errors, {st.seq_gaps} gaps, "
                                  f"{st.duplicates} dups)" if ok else "outage")
            _finish(row, base, ok, t0, t_stop)
        finally:
            base.close()
            proxy.close()
    return row


def lockstep_fault(world: Path, name: str) -> dict:
    """A lockstep device on a pty (``apfnav virtual-base WORLD --link pty --lockstep``):
    ``lockstep pause 0.5 s`` (SIGSTOP for longer than the link timeout, shorter than the
    exchange budget: the host waits, nothing stops, it drives on) or ``lockstep kill
    base`` (the port fails: lost, wheels stopped; stop ms from the kill)."""
    row = {"fault": name, "outcome": "?", "stop_ms": None, "exit": None,
           "outputs_valid": False}
    with virtual_base(world, "--link", "pty", "--lockstep") as (proc, path):
        base = SerialDriveBase(path, control_rate_hz=RATE_HZ, lockstep=True,
                               link_timeout_s=LINK_TIMEOUT_S, reply_timeout_s=5.0,
                               reconnect_interval_s=0.1, connect_timeout_s=10.0)
        guard = BaseGuard(base, LinkWatch(LINK_TIMEOUT_S, 1.0, lockstep=True))
        try:
            for _ in range(RATE_HZ):
                guard.tick(0.2, 0.0)
            t0 = time.monotonic()
            if name == "lockstep kill base":
                proc.kill()
                state, t_stop = _until(guard, lambda s: s is LinkState.LOST)
                ok = state is LinkState.LOST and guard.stops == 1
                row["outcome"] = "lost, wheels stopped" if ok else state.value
            else:
                proc.send_signal(signal.SIGSTOP)
                threading.Timer(0.5, proc.send_signal, (signal.SIGCONT,)).start()
                before = base.latest_feedback().ticks_left
                states = [guard.tick(0.2, 0.0).state for _ in range(RATE_HZ)]
                moved = base.latest_feedback().ticks_left - before
                t_stop = None
                waited = time.monotonic() - t0
                ok = (all(s is LinkState.OK for s in states) and guard.stops == 0
                      and moved > 0 and waited >= 0.5)
                row["outcome"] = (f"waited {waited:.1f} s, no stop, drove" if ok
                                  else f"stops={guard.stops}")
            _finish(row, base, ok, t0, t_stop)
        finally:
            base.close()
    return row


def session_fault(world: Path, tmp: Path, name: str, seed: int) -> dict:
    """A real ``apfnav run``: the external base killed mid-session, or SIGTERM."""
    out = tmp / name.replace(" ", "_")
    row = {"fault": f"session: {name}", "outcome": "?", "stop_ms": None, "exit": None,
           "outputs_valid": False}
    with contextlib.ExitStack() as stack:
        if name == "kill base":
            proc, port = stack.enter_context(virtual_base(world))
            proxy = FaultProxy(port, np.random.default_rng(seed)).start()
            stack.callback(proxy.close)
            cfg = tmp / "session.yaml"
            cfg.write_text(WORLD + "driver:\n  kind: serial\n  serial:\n"
                           f"    port: {proxy.url}\n    lockstep: false\n"
                           f"    link_timeout_s: {LINK_TIMEOUT_S}\n    reconnect_s: 1.0\n")
        else:
            cfg = world
        run = subprocess.Popen([sys.executable, "-m", "apfnav", "run", str(cfg), "--out",
                                str(out), "--quiet", "--set", "session.timeout_s=600",
                                "--set", "session.goal_xy_m=[5.5,2.5]"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        log = out / "log.jsonl"
        for _ in range(1200):  # until the session drives (kill) / has logged (SIGTERM)
            if run.poll() is not None:
                break
            if name == "kill base" and any(
                    isinstance(m, SetWheels) and (m.left_rad_s or m.right_rad_s)
                    for _, _, m in list(proxy.host_frames)):
                break
            if name != "kill base" and log.exists() and log.stat().st_size > 2000:
                break
            time.sleep(0.1)
        t0 = time.monotonic()
        if name == "kill base":
            proc.kill()
        else:
            run.send_signal(signal.SIGTERM)
        run.communicate(timeout=300)
        row["exit"] = run.returncode
        if name == "kill base":
            t_stop = proxy.first_stop_after(t0)
            row["stop_ms"] = None if t_stop is None else (t_stop - t0) * 1e3
    try:
        s = json.loads((out / "summary.json").read_text())
        lines = (out / "log.jsonl").read_text().splitlines()
        valid = bool(lines) and all("t" in json.loads(x) for x in lines)
        row["outputs_valid"] = valid and (out / "session.png").exists()
        row["outcome"] = s["end_reason"]
    except (OSError, ValueError, KeyError):
        row["outcome"] = "no summary"
    want = "link_lost" if name == "kill base" else "interrupted"
    row["survived"] = bool(row["outcome"] == want and row["exit"] == 1
                           and row["outputs_valid"]
                           and (name != "kill base" or row["stop_ms"] is not None))
    return row


def sim_server_fault(world: Path, tmp: Path) -> dict:
    """A real session on the simulated base (in this process) whose PyBullet client is
    disconnected from outside the base after 1 s of simulated time: the time from the
    disconnect to the wheels commanded to stop, the exit code, the end reason, outputs."""
    import pybullet as p

    from apfnav import build
    from apfnav.cli import main as cli_main

    out = tmp / "sim_server"
    row = {"fault": "session: sim server dies", "outcome": "?", "stop_ms": None,
           "exit": None, "outputs_valid": False}
    seen: dict = {}
    real_build = build.build_session_parts

    def build_with_a_dying_server(*a, **k):
        parts = real_build(*a, **k)
        world, base = parts.world, parts.base
        stop = base.stop

        def timed_stop() -> None:
            if "killed" in seen and "stopped" not in seen:
                seen["stopped"] = time.monotonic()
            stop()

        def kill() -> None:
            if "killed" not in seen and world.time_s >= 1.0:
                seen["killed"] = time.monotonic()
                p.disconnect(physicsClientId=world.client)

        base.stop = timed_stop
        world.add_step_callback(kill, before=True)
        return parts

    build.build_session_parts = build_with_a_dying_server
    try:
        row["exit"] = cli_main(["run", str(world), "--out", str(out), "--quiet",
                                "--set", "session.timeout_s=600",
                                "--set", "session.goal_xy_m=[5.5,2.5]",
                                "--set", "driver.serial.reconnect_s=1.0"])
    finally:
        build.build_session_parts = real_build
    if "stopped" in seen:
        row["stop_ms"] = (seen["stopped"] - seen["killed"]) * 1e3
    try:
        s = json.loads((out / "summary.json").read_text())
        lines = (out / "log.jsonl").read_text().splitlines()
        row["outputs_valid"] = bool(lines) and (out / "session.png").exists()
        row["outcome"] = s["end_reason"]
    except (OSError, ValueError, KeyError):
        row["outcome"] = "no summary"
    row["survived"] = bool(row["outcome"] == "link_lost" and row["exit"] == 1
                           and row["outputs_valid"] and row["stop_ms"] is not None)
    return row


_CHILD = """
import sys, time, json
def hwm_kb():  # this process's own peak RSS (VmHWM; ru_maxrss keeps the forking parent's)
    with open("/proc/self/status") as f:
        return int(next(x for x in f if x.startswith("VmHWM:")).split()[1])
t_start = time.perf_counter()
from apfnav.cli import main
rss0 = hwm_kb()
t = time.perf_counter()
try:
    rc = main(json.loads(sys.argv[1]))
finally:
    sys.stderr.write("\\nREFUSE_S %f %f %d %d\\n" % (
        time.perf_counter() - t, time.perf_counter() - t_start, rss0, hwm_kb()))
sys.exit(rc)
"""


def bad_input(argv: list[str], expect: str) -> dict:
    """One bad input through ``apfnav.cli.main`` in a fresh process: exit code, message,
    time inside ``main`` (with the command's imports) and from the child's start (with
    ``apfnav.cli``'s), the process's peak RSS (MB, Linux VmHWM) and how much ``main``
    raised it (MB)."""
    proc = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(argv)],
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    msg, _, figures = proc.stderr.rpartition("REFUSE_S")
    msg = msg.strip()
    t, t_all, rss0, rss1 = (figures.split() + ["", "", "", ""])[:4]
    refused = (proc.returncode == 2 and "Traceback" not in msg and expect in msg
               and len(msg.splitlines()) == 1)
    file = Path(argv[2] if argv[0] == "plan" else argv[1])
    return {"input": file.name,
            "command": argv[0], "exit": proc.returncode,
            "refused": refused, "time_ms": float(t) * 1e3 if t else None,
            "with_imports_ms": float(t_all) * 1e3 if t_all else None,
            "peak_rss_mb": int(rss1) / 1024.0 if rss1 else None,
            "refusal_rss_mb": (int(rss1) - int(rss0)) / 1024.0 if rss1 else None,
            "message": msg.split(": error: ")[-1].replace(f"{file.parent}/", "")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="bridge faults and bad inputs only")
    ap.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    faults = ["kill base", "pause 0.5 s", "pause > window", "cut cable", "corrupt 1%",
              "drop 1%", "duplicate 1%", "delay 0-80 ms"]
    rows, bad = [], []
    with tempfile.TemporaryDirectory(prefix="apfnav-faults-") as d:
        tmp = Path(d)
        world = tmp / "world.yaml"
        world.write_text(WORLD)
        for i, name in enumerate(faults):
            rows.append(link_fault(world, name, args.seed + i, args.quick))
        for name in ("lockstep pause 0.5 s", "lockstep kill base"):
            rows.append(lockstep_fault(world, name))
        if not args.quick:
            for i, name in enumerate(("kill base", "SIGTERM")):
                rows.append(session_fault(world, tmp, name, args.seed + 100 + i))
            rows.append(sim_server_fault(world, tmp))
        inputs = tmp / "inputs"
        inputs.mkdir()
        for argv_, expect in make_bad_inputs(inputs):
            bad.append(bad_input(argv_, expect))
    limit_ms = (LINK_TIMEOUT_S + 1.0 / RATE_HZ) * 1e3
    stops = [r["stop_ms"] for r in rows if r["stop_ms"] is not None]
    print(f"fault matrix (link_timeout_s {LINK_TIMEOUT_S}, {RATE_HZ} Hz; target: wheels "
          f"stopped within {limit_ms:.0f} ms; machine shared, noisy)")
    print(f"{'fault':24s} {'outcome':44s} {'stop ms':>8s} {'exit':>5s} {'outputs':>8s}")
    for r in rows:
        stop = "" if r["stop_ms"] is None else f"{r['stop_ms']:.0f}"
        ex = "" if r["exit"] is None else str(r["exit"])
        print(f"{r['fault']:24s} {r['outcome'][:44]:44s} {stop:>8s} {ex:>5s} "
              f"{'valid' if r['outputs_valid'] else 'INVALID':>8s}")
    print(f"\n{'bad input':14s} {'cmd':5s} {'exit':>4s} {'ms':>7s} {'+import':>8s} "
          f"{'RSS MB':>7s} {'+MB':>5s}  message (ms: cli.main with the command's imports; "
          f"+import: from the child's start; RSS: its peak; +MB: what cli.main added)")
    for b in bad:
        t = "" if b["time_ms"] is None else f"{b['time_ms']:.0f}"
        ta = "" if b["with_imports_ms"] is None else f"{b['with_imports_ms']:.0f}"
        dr = "" if b["refusal_rss_mb"] is None else f"{b['refusal_rss_mb']:.0f}"
        print(f"{b['input']:14s} {b['command']:5s} {b['exit']:>4d} {t:>7s} {ta:>8s} "
              f"{b['peak_rss_mb'] or 0.0:7.0f} {dr:>5s}  {b['message'][:72]}")
    res = {
        "faults_survived": sum(bool(r.get("survived")) for r in rows),
        "faults_total": len(rows),
        "stop_after_link_loss_ms_max": max(stops) if stops else None,
        "stop_target_ms": limit_ms,
        "bad_inputs_refused": sum(b["refused"] for b in bad),
        "bad_inputs_total": len(bad),
        "bad_input_time_ms_max": max((b["time_ms"] or 0.0) for b in bad),
        "bad_input_peak_rss_mb_max": max((b["peak_rss_mb"] or 0.0) for b in bad),
        "bad_input_refusal_rss_mb_max": max((b["refusal_rss_mb"] or 0.0) for b in bad),
        "faults": rows, "bad_inputs": bad,
    }
    print(f"\nfaults survived {res['faults_survived']}/{res['faults_total']}; "
          f"stop after link loss max {res['stop_after_link_loss_ms_max']} ms; "
          f"bad inputs refused {res['bad_inputs_refused']}/{res['bad_inputs_total']}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
