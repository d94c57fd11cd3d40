"""``apfnav report DIR``: the table and plot of a sweep, from its results.csv."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report", help="redraw a sweep's table and results.png from its results.csv",
        description="Read DIR/results.csv (written by 'apfnav sweep'), print the table "
        "grouped by scenario and variant (rates with Wilson 95 % intervals, means with "
        "t 95 % intervals over seeds) and rewrite DIR/results.png. Nothing is rerun.",
        epilog="Exit codes: 0 done; 2 no readable results.csv in DIR.")
    p.add_argument("dir", type=Path, help="sweep directory (or its results.csv)")
    p.add_argument("--by", default="scenario,variant",
                   help="grouping columns for the table (default scenario,variant; "
                   "e.g. variant)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from apfnav.sweep import write_report
    from apfnav.sweep_results import aggregate, format_table, read_results

    rows = read_results(args.dir)
    out = args.dir if args.dir.is_dir() else args.dir.parent
    table = write_report(out, rows)
    by = tuple(c.strip() for c in args.by.split(",") if c.strip())
    unknown = [c for c in by if rows and c not in rows[0]]
    if not by or unknown:
        from apfnav.errors import InputError
        raise InputError(f"--by: no column {unknown[0] if unknown else args.by!r} in "
                         f"{args.dir}; columns include scenario, variant, seed and the "
                         "override keys")
    if by != ("scenario", "variant"):
        table = format_table(aggregate(rows, by), by)
    print(table)
    print(f"{len(rows)} runs; plot: {out}/results.png")
    return 0
