"""Reference firmware benchmark: round trip through the emulated board vs the virtual base,
the firmware's CPU load at 100 Hz control, and its flash / RAM use.

    python benchmarks/firmware.py [--quick] [--json FILE]

* ``rtt_p50_ms_emulated`` / ``rtt_p50_ms_virtual``: wheel command (SET_WHEELS) to the
  FEEDBACK that acknowledges it, measured by the same host code
  (:class:`apfnav.bridge.serial_base.SerialDriveBase`, 50 Hz commands) against
  ``firmware/build/emulated-base`` (the C firmware on simavr) and against
  ``apfnav virtual-base configs/serial_hil.yaml --link pty`` (the Python device over the
  PyBullet base); alternated in rounds so both see the same machine load. ``rtt_ratio``
  = emulated / virtual.
* ``cpu_fraction_100hz``: share of the AVR's cycles spent awake (not in idle sleep), from
  the emulator's cycle counter over the emulated session above: 100 Hz control, 50 Hz
  feedback, 50 Hz host heartbeats, 50 Hz commands, wheels turning. Target (issue 16):
  under 0.5.
* ``flash_bytes`` (.text + .data) and ``ram_bytes`` (.data + .bss, static) of
  ``apfnav_base.elf`` (``avr-size -A``).

The machine is shared: read the latencies as orders of magnitude.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from apfnav.bridge.serial_base import SerialDriveBase  # noqa: E402

FIRMWARE = ROOT / "firmware"
ELF = FIRMWARE / "build" / "apfnav_base.elf"
HOST = FIRMWARE / "build" / "emulated-base"
CONFIG = ROOT / "configs" / "serial_hil.yaml"


def percentile(values: list[float], q: float) -> float:
    """Nearest-rank percentile (nan if empty)."""
    if not values:
        return math.nan
    s = sorted(values)
    return s[min(len(s) - 1, max(0, math.ceil(q / 100 * len(s)) - 1))]


def sizes() -> dict:
    out = subprocess.run(["avr-size", "-A", str(ELF)], capture_output=True, text=True,
                         check=True).stdout
    sec = {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\.\w+)\s+(\d+)", out, re.M)}
    return {"flash_bytes": sec.get(".text", 0) + sec.get(".data", 0),
            "ram_bytes": sec.get(".data", 0) + sec.get(".bss", 0)}


def drive(url: str, duration_s: float, rate_hz: float = 50.0) -> list[float]:
    """Commands at ``rate_hz`` for ``duration_s``; the RTT samples (ms)."""
    with SerialDriveBase(url, control_rate_hz=30, connect_timeout_s=10.0) as base:
        t0 = time.monotonic()
        k = 0
        while time.monotonic() - t0 < duration_s:
            v = 3.0 + 2.0 * math.sin(0.05 * k)
            base.set_wheel_velocities(v, -v)
            k += 1
            delay = t0 + k / rate_hz - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        time.sleep(0.1)
        samples = base.rtt_samples_ms()
        base.stop()
    return samples


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 rounds of 1.5 s per device")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args()
    rounds, block_s = (2, 1.5) if args.quick else (4, 3.0)

    build = subprocess.run(["make", "-s", "-C", str(FIRMWARE)], capture_output=True, text=True)
    if build.returncode != 0:
        print(build.stdout + build.stderr, file=sys.stderr)
        return 1
    emu = subprocess.Popen([str(HOST), str(ELF)], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    emu_url = emu.stdout.readline().strip()
    virt = subprocess.Popen([sys.executable, "-m", "apfnav", "virtual-base", str(CONFIG),
                             "--link", "pty"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    virt_url = virt.stdout.readline().strip()
    rtt_emu: list[float] = []
    rtt_virt: list[float] = []
    try:
        for _ in range(rounds):
            rtt_emu += drive(emu_url, block_s)
            rtt_virt += drive(virt_url, block_s)
    finally:
        virt.terminate()
        virt.wait(timeout=20)
        emu.send_signal(signal.SIGINT)
        _, report = emu.communicate(timeout=20)
    m = re.search(r"cpu_fraction=([0-9.]+)", report)
    cpu = float(m.group(1)) if m else math.nan
    sim = re.search(r"sim_s=([0-9.]+) wall_s=([0-9.]+)", report)
    res = {
        "rtt_p50_ms_emulated": percentile(rtt_emu, 50),
        "rtt_p99_ms_emulated": percentile(rtt_emu, 99),
        "rtt_p50_ms_virtual": percentile(rtt_virt, 50),
        "rtt_p99_ms_virtual": percentile(rtt_virt, 99),
        "rtt_count_emulated": len(rtt_emu), "rtt_count_virtual": len(rtt_virt),
        "cpu_fraction_100hz": cpu,
        "emulated_sim_over_wall": float(sim.group(1)) / float(sim.group(2)) if sim else math.nan,
        **sizes(),
    }
    res["rtt_ratio"] = res["rtt_p50_ms_emulated"] / res["rtt_p50_ms_virtual"]
    print(f"{'figure':28s} value")
    for key, value in res.items():
        print(f"{key:28s} {value:.4g}" if isinstance(value, float) else f"{key:28s} {value}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
