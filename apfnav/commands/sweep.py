"""``apfnav sweep EXPERIMENT.yaml --out DIR``: many sessions, a results table and plot."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_INTERRUPTED = 130


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep", help="run many sessions (scenarios x variants x grid x seeds) and tabulate them",
        description="Run every session of an experiment file (bases, variants, set, grid, "
        "seeds; see docs/experiments.md) into DIR/runs/<run_id>/, skipping runs already "
        "done there, then write DIR/results.csv and DIR/results.png and print the table "
        "grouped by scenario and variant. A run that raises or whose worker dies is "
        "recorded as failed and the others go on; Ctrl-C stops the workers and keeps "
        "what finished (run the same command again to resume).",
        epilog="Exit codes: 0 every run finished (whether or not its robot reached the "
        "goal: see the table); 1 some run failed (raised or its worker died: see the "
        "error column); 2 bad experiment file or config (nothing is run); 130 interrupted.")
    p.add_argument("experiment", type=Path, help="experiment YAML")
    p.add_argument("--out", type=Path, required=True, help="sweep directory")
    p.add_argument("--workers", type=int, default=1,
                   help="parallel sessions (worker processes or Ray tasks; default 1)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local worker processes (default) or Ray tasks (pip install "
                   "'apfnav[ray]')")
    p.add_argument("--ray-address", default=None,
                   help="Ray cluster to join (default: $RAY_ADDRESS, else a local instance)")
    p.add_argument("--retry-failed", action="store_true",
                   help="rerun runs recorded as failed (default: keep their record)")
    p.add_argument("--mcap", choices=("failed", "all"), default=None,
                   help="record DIR/runs/<run_id>/session.mcap for the failed runs only, or "
                   "for all (output.mcap; needs apfnav[viz]; see docs/viewing.md)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from apfnav.sweep import run_sweep, write_report
    if args.mcap:
        from apfnav.recording import require_viz
        require_viz("--mcap")

    try:
        res = run_sweep(args.experiment, args.out, args.workers, backend=args.backend,
                        ray_address=args.ray_address, retry_failed=args.retry_failed,
                        progress=not args.quiet, mcap=args.mcap)
    except KeyboardInterrupt as exc:
        res = exc.args[0] if exc.args else None
        if res is not None:
            print(f"interrupted: {len(res.rows)}/{res.total} runs done, kept in "
                  f"{args.out}/results.csv; run the same command again to resume",
                  file=sys.stderr)
        return EXIT_INTERRUPTED
    print(write_report(args.out, res.rows))
    print(f"{res.total} runs: {res.skipped} already done, {res.ran} run now, "
          f"{res.failed} failed; {args.out}/results.csv, {args.out}/results.png")
    return 1 if res.failed else 0
