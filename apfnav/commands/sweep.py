"""``apfnav sweep EXPERIMENT.yaml --out DIR``: many sessions and a results table."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep", help="run many sessions (a grid of config overrides) and tabulate them",
        description="Run every combination of an experiment file's grid of overrides on "
        "its base config. Writes DIR/run_NNN/ per session plus DIR/results.json and "
        "DIR/results.csv, and prints the table. See apfnav.sweep for the file format.",
        epilog="Exit codes: 0 every run succeeded; 1 some run failed; 2 bad input.")
    p.add_argument("experiment", type=Path, help="experiment YAML (base, set, grid)")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--workers", type=int, default=1,
                   help="parallel sessions (processes; default 1)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from apfnav.errors import InputError
    from apfnav.sweep import RESULT_KEYS, run_sweep

    if args.workers < 1:
        raise InputError(f"--workers must be >= 1, got {args.workers}")

    def show(row: dict) -> None:
        params = " ".join(f"{k}={v}" for k, v in row.items()
                          if k not in RESULT_KEYS and k not in ("run", "success"))
        print(f"run {row['run']:3d} {params}: {row['end_reason']}, "
              f"collisions={row['collisions']}, time_s={row['time_s']:.1f}, "
              f"path_length_m={row['path_length_m']:.2f}", flush=True)

    rows = run_sweep(args.experiment, args.out, workers=args.workers, on_result=show)
    ok = sum(r["success"] for r in rows)
    print(f"{ok}/{len(rows)} runs succeeded; table: {args.out}/results.csv")
    return 0 if ok == len(rows) else 1
