"""Serial drive bridge benchmark: latency, decoding rate, corruption detection, watchdog.

    python benchmarks/bridge.py [--quick] [--json FILE] [--seed S]

* ``rtt_p50_ms`` / ``rtt_p99_ms``: wheel command (SET_WHEELS) to the feedback frame that
  acknowledges it, at 100 Hz for 10 s (quick: 3 s), over a pty, host
  :class:`apfnav.bridge.serial_base.SerialDriveBase` (its reader thread) in this process and the
  device ``apfnav virtual-base configs/serial_hil.yaml --link pty`` (the PyBullet
  simulated base, real time) in its own process -- the deployment setup. The same
  figures in lockstep mode (the reply then includes one simulated control period) are
  reported as ``lockstep_rtt_*``. Peer in the same run, interleaved in 0.5 s blocks so
  both see the same machine load: ``peer_raw_pty_echo_*``, a bare 24-byte echo through
  a pty by another Python process (the OS floor), and the ratios to it.
* ``decode_frames_per_s``: :class:`apfnav.bridge.protocol.FrameDecoder` over a stream of
  FEEDBACK frames fed in 64-byte reads (and ``decode_frames_per_s_bytewise`` fed one
  byte at a time, the worst case of ``read(in_waiting or 1)``); best of 3.
* ``corrupted_detected_fraction``: a stream of random valid frames with 1 % of its
  bytes XOR-ed with a random non-zero value (seeded); the fraction of frames with a
  damaged byte (delimiters included) that the decoder rejected: "undetected" counts
  every message the decoder returns that is not an undamaged original. Also the
  fraction of undamaged frames recovered.
* ``watchdog_stop_ms``: the host stops sending (wheels at 1.5 rad/s); simulated time
  from the device receiving the last command to the wheels standing still (encoder
  samples constant), including the deceleration at the base's acceleration limit.
  ``watchdog_command_ms``: same start, to the device commanding the stop.
  ``watchdog_flag_wall_ms``: wall time from the host's last command to the host seeing
  WATCHDOG_TRIPPED. Default timeout 0.5 s.

Targets (issue 3): p99 <= 2 ms, decoding >= 20,000 frames/s, every corrupted frame
detected. The machine is shared and noisy: read figures as orders of magnitude.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from apfnav.bridge.links import PtyLink  # noqa: E402
from apfnav.bridge.protocol import Feedback, FrameDecoder, random_message  # noqa: E402
from apfnav.bridge.protocol import encode as encode_msg  # noqa: E402
from apfnav.bridge.serial_base import SerialDriveBase  # noqa: E402
from apfnav.bridge.virtual_base import VirtualBase  # noqa: E402
from apfnav.robot.drive import RecordingDriveBase, StatusFlags  # noqa: E402

CONFIG = ROOT / "configs" / "serial_hil.yaml"


def percentile(values: list[float], q: float) -> float:
    if not values:
        return math.nan
    return float(np.percentile(np.asarray(values), q))


# -- round-trip latency ------------------------------------------------------------------------

_ECHO = """
import os, sys
fd = int(sys.argv[1])
while True:
    data = os.read(fd, 4096)
    if not data:
        break
    os.write(fd, data)
"""


class _RawEcho:
    """Peer: the floor of this machine's pty path -- a 24-byte write echoed by a bare
    Python process (os.read/os.write on the master), no protocol, no simulator."""

    def __init__(self, size: int = 24) -> None:
        import tty

        master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.proc = subprocess.Popen([sys.executable, "-c", _ECHO, str(master)],
                                     pass_fds=(master,))
        os.close(master)
        self.payload = bytes(range(1, size + 1))
        self.samples: list[float] = []

    def ping(self) -> None:
        t = time.monotonic()
        os.write(self.slave, self.payload)
        got = 0
        while got < len(self.payload):
            got += len(os.read(self.slave, len(self.payload) - got))
        self.samples.append((time.monotonic() - t) * 1e3)

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait()
        os.close(self.slave)


def _virtual_base_process(lockstep: bool) -> tuple[subprocess.Popen, str]:
    args = [sys.executable, "-m", "apfnav", "virtual-base", str(CONFIG), "--link", "pty"]
    if lockstep:
        args.append("--lockstep")
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    return proc, proc.stdout.readline().strip()


def rtt_over_pty(duration_s: float, *, lockstep: bool, rate_hz: float = 100.0,
                 block_s: float = 0.5) -> dict:
    """Command -> acknowledging feedback, device in a separate `apfnav virtual-base`,
    interleaved in blocks of ``block_s`` with the raw pty echo peer (same load for both)."""
    proc, url = _virtual_base_process(lockstep)
    echo = _RawEcho()
    late = 0
    n = 0
    try:
        with SerialDriveBase(url, lockstep=lockstep, control_rate_hz=30,
                             connect_timeout_s=10.0) as base:
            per_block = max(1, int(block_s * rate_hz))
            n_blocks = max(1, int(round(duration_s / block_s)))
            t0 = time.monotonic()
            k = 0
            for block in range(2 * n_blocks):
                for _ in range(per_block):
                    delay = t0 + k / rate_hz - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                    else:
                        late += 1
                    k += 1
                    if block % 2:
                        echo.ping()
                        continue
                    n += 1
                    v = 1.0 + 0.5 * math.sin(0.1 * k)
                    base.set_wheel_velocities(v, v)
                    if lockstep:
                        base.tick()  # one exchange (the device steps one 30 Hz period)
            time.sleep(0.1)
            samples = base.rtt_samples_ms()
            stats = base.stats
    finally:
        echo.close()
        proc.terminate()
        proc.wait(timeout=20)
    return {
        "commands": n, "rtt_count": len(samples), "late_sends": late,
        "p50_ms": percentile(samples, 50), "p99_ms": percentile(samples, 99),
        "max_ms": max(samples) if samples else math.nan,
        "echo_p50_ms": percentile(echo.samples, 50), "echo_p99_ms": percentile(echo.samples, 99),
        "seq_gaps": stats.seq_gaps, "crc_errors": stats.crc_errors,
    }


# -- decoding ----------------------------------------------------------------------------------

def decode_rate(n_frames: int, chunk: int) -> float:
    wire = b"".join(encode_msg(Feedback(i * 20_000, i, -i, 0, i & 0xFFFF), i & 0xFFFF)
                    for i in range(n_frames))
    best = math.inf
    for _ in range(3):
        dec = FrameDecoder()
        got = 0
        t = time.perf_counter()
        for k in range(0, len(wire), chunk):
            got += len(dec.feed(wire[k:k + chunk]))
        best = min(best, time.perf_counter() - t)
        assert got == n_frames, (got, n_frames)
    return n_frames / best


# -- corruption --------------------------------------------------------------------------------

def corruption(n_frames: int, flip_fraction: float, rng: np.random.Generator) -> dict:
    msgs = [random_message(rng) for _ in range(n_frames)]
    wires = [encode_msg(m, i) for i, m in enumerate(msgs)]
    spans = []
    stream = bytearray()
    for w in wires:
        spans.append((len(stream), len(stream) + len(w)))  # with both delimiters
        stream += w
    flip = np.flatnonzero(rng.random(len(stream)) < flip_fraction)
    for pos in flip:
        stream[pos] ^= int(rng.integers(1, 256))
    flipped = np.zeros(len(stream), bool)
    flipped[flip] = True
    damaged = np.array([flipped[a:b].any() for a, b in spans])
    dec = FrameDecoder()
    out = [x for x in dec.feed(bytes(stream)) if isinstance(x, tuple)]
    undetected = 0
    recovered = 0
    for seq, msg in out:
        if seq < n_frames and not damaged[seq] and msgs[seq] == msg:
            recovered += 1
        else:
            undetected += 1
    n_damaged = int(damaged.sum())
    return {
        "frames": n_frames, "bytes": len(stream), "bytes_flipped": int(flip.size),
        "damaged_frames": n_damaged, "undetected": undetected,
        "corrupted_detected_fraction": 1.0 - undetected / max(n_damaged, 1),
        "intact_recovered_fraction": recovered / max(n_frames - n_damaged, 1),
    }


# -- watchdog ----------------------------------------------------------------------------------

def watchdog_trial(seed: int) -> dict:
    from apfnav.robot.sim_base import make_sim

    world, sim = make_sim(seed=seed)
    rec = RecordingDriveBase(sim, lambda: sim.world.time_s)
    sim.feedback_log = []
    try:
        with VirtualBase(rec, PtyLink()) as vb:
            vb.start()
            with SerialDriveBase(vb.url, control_rate_hz=30) as base:
                base.set_wheel_velocities(1.5, 1.5)
                for _ in range(10):
                    base.tick()
                base.set_wheel_velocities(1.5, 1.5)  # the last command (sent at once)
                t_last_wall = time.monotonic()
                while not base.latest_feedback().flags & StatusFlags.WATCHDOG_TRIPPED:
                    time.sleep(0.001)
                flag_wall_ms = (time.monotonic() - t_last_wall) * 1e3
                time.sleep(0.3)
                log = list(sim.feedback_log)
    finally:
        world.close()
    t_set = max(t for t, kind in rec.log if kind == "set")
    t_stop = [t for t, kind in rec.log if kind == "stop" and t > t_set][0]
    final = (log[-1].ticks_left, log[-1].ticks_right)
    at_rest = next(fb for fb in log if (fb.ticks_left, fb.ticks_right) == final)
    return {
        "command_ms": (t_stop - t_set) * 1e3,
        "stop_ms": (at_rest.device_time_s - t_set) * 1e3,
        "flag_wall_ms": flag_wall_ms,
    }


# -- main --------------------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="short runs (well under a minute)")
    ap.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    duration = 3.0 if args.quick else 10.0

    rt = rtt_over_pty(duration, lockstep=False)
    ls = rtt_over_pty(duration / 2, lockstep=True)
    dec64 = decode_rate(5000 if args.quick else 20000, 64)
    dec1 = decode_rate(1000 if args.quick else 5000, 1)
    cor = corruption(5000 if args.quick else 50000, 0.01, rng)
    trials = [watchdog_trial(args.seed + k) for k in range(1 if args.quick else 3)]

    res = {
        "rtt_p50_ms": rt["p50_ms"], "rtt_p99_ms": rt["p99_ms"], "rtt_max_ms": rt["max_ms"],
        "rtt_commands": rt["commands"], "rtt_count": rt["rtt_count"],
        "rtt_late_sends": rt["late_sends"], "rtt_seq_gaps": rt["seq_gaps"],
        "peer_raw_pty_echo_p50_ms": rt["echo_p50_ms"],
        "peer_raw_pty_echo_p99_ms": rt["echo_p99_ms"],
        "rtt_p50_over_raw_echo_p50": rt["p50_ms"] / rt["echo_p50_ms"],
        "rtt_p99_over_raw_echo_p99": rt["p99_ms"] / rt["echo_p99_ms"],
        "lockstep_rtt_p50_ms": ls["p50_ms"], "lockstep_rtt_p99_ms": ls["p99_ms"],
        "decode_frames_per_s": dec64, "decode_frames_per_s_bytewise": dec1,
        "corrupted_detected_fraction": cor["corrupted_detected_fraction"],
        "corrupted_damaged_frames": cor["damaged_frames"],
        "corrupted_undetected": cor["undetected"],
        "intact_recovered_fraction": cor["intact_recovered_fraction"],
        "watchdog_stop_ms": float(np.max([t["stop_ms"] for t in trials])),
        "watchdog_command_ms": float(np.max([t["command_ms"] for t in trials])),
        "watchdog_flag_wall_ms": float(np.max([t["flag_wall_ms"] for t in trials])),
        "watchdog_trials": len(trials),
        "watchdog_timeout_ms": 500.0,
        "quick": bool(args.quick), "duration_s": duration,
        "python": platform.python_version(), "machine": platform.machine(),
        "cpus": os.cpu_count(),
    }
    targets = [
        ("rtt_p99_ms", "<= 2 ms", res["rtt_p99_ms"] <= 2.0),
        ("decode_frames_per_s", ">= 20000", res["decode_frames_per_s"] >= 20000),
        ("corrupted_detected_fraction", "== 1", res["corrupted_detected_fraction"] == 1.0),
        ("watchdog_stop_ms", "<= 600 (1.2 x timeout)", res["watchdog_stop_ms"] <= 600.0),
    ]
    res["targets_met"] = {name: bool(ok) for name, _, ok in targets}

    print(f"bridge benchmark ({'quick' if args.quick else 'full'}; machine shared, noisy)")
    print(f"{'figure':34s} {'value':>14s}")
    rows = [
        ("rtt p50 (ms), real time, pty", res["rtt_p50_ms"]),
        ("rtt p99 (ms)", res["rtt_p99_ms"]),
        ("rtt max (ms)", res["rtt_max_ms"]),
        ("commands / answered", f"{rt['commands']} / {rt['rtt_count']}"),
        ("peer: raw pty echo p50 (ms)", res["peer_raw_pty_echo_p50_ms"]),
        ("peer: raw pty echo p99 (ms)", res["peer_raw_pty_echo_p99_ms"]),
        ("rtt p50 / raw echo p50", res["rtt_p50_over_raw_echo_p50"]),
        ("rtt p99 / raw echo p99", res["rtt_p99_over_raw_echo_p99"]),
        ("lockstep rtt p50 (ms)", res["lockstep_rtt_p50_ms"]),
        ("lockstep rtt p99 (ms)", res["lockstep_rtt_p99_ms"]),
        ("decode frames/s (64 B reads)", res["decode_frames_per_s"]),
        ("decode frames/s (1 B reads)", res["decode_frames_per_s_bytewise"]),
        ("corrupted detected fraction", res["corrupted_detected_fraction"]),
        ("damaged / undetected frames", f"{cor['damaged_frames']} / {cor['undetected']}"),
        ("intact frames recovered", res["intact_recovered_fraction"]),
        ("watchdog: wheels at rest (ms)", res["watchdog_stop_ms"]),
        ("watchdog: stop commanded (ms)", res["watchdog_command_ms"]),
        ("watchdog: flag seen, wall (ms)", res["watchdog_flag_wall_ms"]),
    ]
    for name, value in rows:
        text = f"{value:14.4g}" if isinstance(value, float) else f"{value:>14}"
        print(f"{name:34s} {text}")
    print("targets:", ", ".join(f"{n} {t}: {'met' if ok else 'NOT met'}"
                                for n, t, ok in targets))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
