"""``apfnav run CONFIG.yaml``: one drive session."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="run one drive session from a YAML config",
        description=(
            "Run one drive session: the simulated (or serial) base drives from the "
            "config's start to its goal(s), planning with bidirectional-APF midpoints "
            "and avoiding predicted collisions with tracked movers. Writes "
            "DIR/summary.json, DIR/log.jsonl (one line per control tick) and "
            "DIR/session.png."
        ),
        epilog="Exit codes: 0 goal reached without collision; 1 the session ran but "
        "failed (timeout, collision, no path, interrupted); 2 bad input (config, map, "
        "port): one message naming the file, line and key; nothing is simulated.",
    )
    p.add_argument("config", type=Path, help="experiment YAML (e.g. configs/demo.yaml)")
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (default: the config's output.dir, else "
                   "runs/<config name>)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY.PATH=VALUE",
                   help="override a config field, e.g. --set session.seed=3 "
                   "(repeatable; VALUE is parsed as YAML)")
    p.add_argument("--gui", action="store_true", help="open the PyBullet GUI")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from apfnav.config import load_config
    from apfnav.session import Session

    cfg = load_config(args.config, args.overrides)
    out = args.out or (Path(cfg.output.dir) if cfg.output.dir else
                       Path("runs") / args.config.stem)
    outcome = Session(cfg, out, gui=args.gui, progress=not args.quiet).run()
    s = outcome.summary
    print(
        f"{args.config.name}: {s['end_reason']}; reached_goal={s['reached_goal']} "
        f"collisions={s['collisions']} time_s={s['time_s']:.2f} "
        f"path_length_m={s['path_length_m']:.2f} replans={s['replans']} "
        f"predicted_collisions={s['predicted_collisions']} rtf={s['rtf']:.2f}\n"
        f"outputs: {out}/summary.json, {out}/log.jsonl"
        + (f", {out}/session.png" if cfg.output.plot else ""),
        file=sys.stdout,
    )
    return 0 if outcome.success else 1
