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
# this folder holds benchmarks/tracking.py, which would hide the tracking package
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(ROOT))


def _run(config: Path, overrides: list[str]) -> tuple[dict, object]:
    from apfnav.config import load_config
    from apfnav.session import Session

    cfg = load_config(config, overrides)
    return Session(cfg, None, progress=False).run().summary, cfg


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--quick", action="store_true",
                    help="smaller camera, shorter run, no rasteriser peer")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "demo.yaml")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args(argv)

    overrides = list(args.overrides)
    if args.quick:
        overrides += ["robot.kinect.width=320", "robot.kinect.height=240",
                      "session.timeout_s=20"]
    s, cfg = _run(args.config, overrides)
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
    if not args.quick:
        # peer in the same run: the identical session with PyBullet's EGL rasteriser
        # (TinyRenderer where EGL does not load) rendering the Kinect
        peer, _ = _run(args.config, overrides + ["robot.kinect.renderer=raster"])
        result["peer"] = {"renderer": peer["renderer"], "rtf": peer["rtf"],
                          "sense_mean_ms": peer["timing_ms"]["sense"]["mean_ms"],
                          "tick_p99_ms": peer["timing_ms"]["tick"]["p99_ms"],
                          "reached_goal": peer["reached_goal"]}
        result["rtf_ratio_vs_peer"] = s["rtf"] / peer["rtf"]
        print(f"peer ({peer['renderer']} renderer): rtf {peer['rtf']:.2f}, sense mean "
              f"{result['peer']['sense_mean_ms']:.1f} ms, tick p99 "
              f"{result['peer']['tick_p99_ms']:.1f} ms; ours/peer rtf "
              f"{result['rtf_ratio_vs_peer']:.1f}x")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
