"""Benchmark: the floor-plan library's tours, with and without a prior map, midpoint
planner against A* as the global planner (same controller), through `apfnav sweep`.

    python benchmarks/floors.py [--quick] [--seeds N] [--workers 2] [--out DIR] [--json FILE]

Prints a table per floor and variant, and writes JSON with ``runs``, and per
variant ``tour_completion`` (goals reached over goals in all runs),
``stuck_runs``, ``collisions`` (runs with any), ``angle_over_length_rad_m``
(median over runs) and ``ghost_tracks`` (total), plus the wall time.
Targets (issue 14): tour_completion 1.0 with a prior map and >= 0.95 without,
0 collisions, 0 stuck runs, 0 ghost tracks.

``--quick``: one seed, the first two goals' worth of time (``session.timeout_s``
120), Kinect 160x120 -- a check that the chain runs, not a measurement.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(ROOT))

VARIANTS = {
    "midpoint_known": {},
    "midpoint_unknown": {"world.knowledge": "unknown"},
    "astar_known": {"nav.planner": "astar"},
    "astar_unknown": {"nav.planner": "astar", "world.knowledge": "unknown"},
}


def main(argv: list[str] | None = None) -> int:
    import yaml

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "bench_floors")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)

    from apfnav.sweep_results import read_results

    overrides: dict = {"output.plot": False}
    seeds = args.seeds
    if args.quick:
        overrides.update({"robot.kinect.width": 160, "robot.kinect.height": 120,
                          "session.timeout_s": 120})
        seeds = 1
    bases = sorted(str(p) for p in (ROOT / "configs" / "floors").glob("*.yaml"))
    exp = {"name": "floors", "bases": bases, "variants": VARIANTS, "set": overrides,
           "seeds": seeds}
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "experiment.yaml"
    path.write_text(yaml.safe_dump(exp, sort_keys=False), encoding="utf-8")
    wall0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "apfnav", "sweep", str(path), "--out",
                    str(args.out), "--workers", str(args.workers)], check=False, cwd=ROOT)
    wall_s = time.perf_counter() - wall0
    csv = args.out / "results.csv"
    rows = read_results(csv) if csv.exists() else []

    def figures(rs: list[dict]) -> dict:
        ok = [r for r in rs if r.get("status") == "ok"]
        reached = sum(int(r.get("goals_reached") or 0) for r in ok)
        total = sum(int(r.get("goals_total") or 0) for r in ok)
        aol = [float(r["angle_over_length_rad_m"]) for r in ok
               if isinstance(r.get("angle_over_length_rad_m"), (int, float))]
        return {"runs": len(ok), "tour_completion": reached / total if total else None,
                "stuck_runs": sum(r.get("end_reason") == "stuck" for r in ok),
                "collisions": sum((r.get("collisions") or 0) > 0 for r in ok),
                "angle_over_length_rad_m": statistics.median(aol) if aol else None,
                "ghost_tracks": sum(int(r.get("ghost_tracks") or 0) for r in ok)}

    print(f"\nfloors benchmark: {len(rows)} runs, wall {wall_s:.0f} s")
    print(f"{'floor':12s} {'variant':18s} {'runs':>4s} {'tour':>6s} {'stuck':>5s} "
          f"{'coll':>4s} {'ang/len':>8s} {'ghosts':>6s}")
    groups: dict = {}
    for r in rows:
        groups.setdefault((r.get("scenario"), r.get("variant")), []).append(r)
    for (floor, var), rs in groups.items():
        f = figures(rs)
        tour = "-" if f["tour_completion"] is None else f"{f['tour_completion']:.2f}"
        aol = "-" if f["angle_over_length_rad_m"] is None else \
            f"{f['angle_over_length_rad_m']:.3f}"
        print(f"{str(floor):12s} {str(var):18s} {f['runs']:4d} {tour:>6s} "
              f"{f['stuck_runs']:5d} {f['collisions']:4d} {aol:>8s} {f['ghost_tracks']:6d}")
    result = {"runs": len(rows), "wall_s": wall_s, "quick": args.quick,
              "variants": {v: figures([r for r in rows if r.get("variant") == v])
                           for v in VARIANTS}}
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
