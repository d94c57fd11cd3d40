"""Benchmark: the whole drive-session loop on the demo config.

Prints a table and writes JSON with keys ``rtf`` (simulated s / wall s for the
demo session) and ``tick_ms`` ({phase: {mean_ms, p99_ms, max_ms}} for sense,
costmap, track, predict, plan, control, step and the whole tick).
Target: Kinect at 30 Hz, real-time factor >= 1.0 on 2 cores, every tick
<= 33 ms at p99.

    python benchmarks/session.py [--quick] [--json FILE] [--config configs/demo.yaml]

``--quick`` runs the demo with the Kinect at 320x240 and a 20 s timeout.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--quick", action="store_true", help="smaller camera, shorter run")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "demo.yaml")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args(argv)

    from apfnav.config import load_config
    from apfnav.session import Session

    overrides = list(args.overrides)
    if args.quick:
        overrides += ["robot.kinect.width=320", "robot.kinect.height=240",
                      "session.timeout_s=20"]
    cfg = load_config(args.config, overrides)
    outcome = Session(cfg, None, progress=False).run()
    s = outcome.summary
    result = {
        "config": str(args.config), "quick": args.quick, "rtf": s["rtf"],
        "sim_time_s": s["time_s"], "wall_s": s["wall_s"], "reached_goal": s["reached_goal"],
        "collisions": s["collisions"], "renderer": s["renderer"],
        "kinect": f"{cfg.robot.kinect.width}x{cfg.robot.kinect.height}@"
                  f"{cfg.robot.kinect.rate_hz:g}Hz",
        "control_rate_hz": cfg.session.control_rate_hz, "tick_ms": s["timing_ms"],
    }
    print(f"session benchmark: {result['config']} kinect {result['kinect']} "
          f"renderer {result['renderer']}")
    print(f"rtf {result['rtf']:.2f}  sim {result['sim_time_s']:.1f} s  wall "
          f"{result['wall_s']:.1f} s  reached_goal {result['reached_goal']}")
    print(f"{'phase':<10}{'mean ms':>10}{'p99 ms':>10}{'max ms':>10}")
    for phase, row in s["timing_ms"].items():
        print(f"{phase:<10}{row['mean_ms']:>10.2f}{row['p99_ms']:>10.2f}{row['max_ms']:>10.2f}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
