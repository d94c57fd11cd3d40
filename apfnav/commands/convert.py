"""``apfnav convert RUN_DIR --to mcap``: a recording from an existing run's log."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "convert", help="build session.mcap (Foxglove / Lichtblick) from a run's log.jsonl",
        description="Build a recording of a run made without output.mcap from its "
        "DIR/log.jsonl (and DIR/summary.json): /tf, /pose/true, /pose/odom, /cmd, "
        "/summary, /plan (the next waypoint only), /tracks, /predictions, /movers/true, "
        "/log; "
        "/map and the camera frame with --config. The log holds no costmap, point "
        "clouds or midpoints: record those live with 'apfnav run ... --mcap'. "
        "See docs/viewing.md.",
        epilog="Exit codes: 0 written; 2 bad input (no run directory or log, a corrupt "
        "log line, an existing output without --force, the viz extra missing); "
        "3 internal error (a bug).")
    p.add_argument("run_dir", type=Path, help="a run's output directory (holds log.jsonl)")
    p.add_argument("--to", choices=("mcap",), default="mcap", help="output format (mcap)")
    p.add_argument("--out", type=Path, default=None,
                   help="output file (default RUN_DIR/session.mcap)")
    p.add_argument("--config", type=Path, default=None,
                   help="the run's config YAML: adds /map and the camera frame")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY.PATH=VALUE", help="config override, as for 'apfnav run'")
    p.add_argument("--force", action="store_true", help="replace an existing output file")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from apfnav.recording import require_viz

    require_viz("apfnav convert")
    cfg = None
    if args.config is not None:
        from apfnav.config import load_config
        cfg = load_config(args.config, args.overrides)
    from apfnav.recording.convert import convert_log

    out = convert_log(args.run_dir, args.out, cfg=cfg, overwrite=args.force)
    print(f"wrote {out}", file=sys.stdout)
    return 0
