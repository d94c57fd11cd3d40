"""Benchmark: the encounter library over seeds, per avoidance mode, through `apfnav sweep`.

Modes (variants of one sweep):

* ``full``  -- Markov prediction + avoidance + anticipation + safety layer (defaults);
* ``cv``    -- constant-velocity prediction instead of Markov;
* ``none``  -- no prediction (``tracking.prediction.model: none``): anticipation and
  the safety layer only;
* ``off``   -- no avoidance at all (prediction, anticipation and safety off).

Walkers are scripted (they never see the robot: the CrowdNav "invisible robot"
case); ``--reactive`` runs the same with social-force walkers that see it.
The full mode gets ``--seeds`` seeds (default 20), the peers ``--peer-seeds``
(default 10). Prints a table per scenario and mode and the pooled figures per
mode, and writes JSON with ``runs`` and, per mode, ``success_rate``,
``collision_rate``, ``mean_time_to_goal_s``, ``discomfort_fraction`` and
``min_separation_m``, plus the wall time.

    python benchmarks/encounters.py [--quick] [--seeds N] [--peer-seeds N]
        [--reactive] [--holdout] [--workers 2] [--out DIR] [--json FILE]

``--holdout`` runs ``configs/encounters/holdout/`` instead: encounters written
before the tuning and never looked at while tuning, so their rates say how
the rules carry over.

``--quick``: 2 seeds per mode, full and off only, Kinect 160x120 -- a check that
the whole chain runs, not a measurement. Targets (issue 13, default Kinect,
scripted walkers, >= 200 runs): full success_rate >= 0.95, collision_rate <= 0.01,
and a lower collision rate than cv and none.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(ROOT))

MODES = {
    "full": {},
    "cv": {"tracking.prediction.model": "cv"},
    "none": {"tracking.prediction.model": "none"},
    "off": {"avoidance.enabled": False, "anticipation.enabled": False,
            "safety.enabled": False},
}


def _experiment(out: Path, modes: list[str], seeds: int, overrides: dict, tag: str,
                library: Path) -> Path:
    import yaml

    bases = sorted(str(p) for p in library.glob("*.yaml"))
    exp = {"name": f"encounters-{tag}", "bases": bases,
           "variants": {m: MODES[m] for m in modes},
           "set": {"output.plot": False, **overrides}, "seeds": seeds}
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"experiment_{tag}.yaml"
    path.write_text(yaml.safe_dump(exp, sort_keys=False), encoding="utf-8")
    return path


def _sweep(exp: Path, out: Path, workers: int) -> None:
    cmd = [sys.executable, "-m", "apfnav", "sweep", str(exp), "--out", str(out),
           "--workers", str(workers)]
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=False, cwd=ROOT)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 seeds, full and off, small camera")
    ap.add_argument("--seeds", type=int, default=20, help="seeds of the full mode")
    ap.add_argument("--peer-seeds", type=int, default=10, help="seeds of cv / none / off")
    ap.add_argument("--reactive", action="store_true",
                    help="social-force walkers that see the robot (world.mover_behaviour)")
    ap.add_argument("--holdout", action="store_true",
                    help="run the held-out encounters (configs/encounters/holdout/), which "
                         "are never tuned on, instead of the library")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--modes", default=None,
                    help="comma-separated subset of full,cv,none,off (default: all)")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "bench_encounters")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY=VALUE", help="extra override for every run")
    args = ap.parse_args(argv)

    from apfnav.sweep_results import aggregate, read_results

    overrides: dict = {}
    for item in args.overrides:
        k, _, v = item.partition("=")
        overrides[k] = yaml_value(v)
    if args.reactive:
        overrides["world.mover_behaviour"] = "reactive"
    walkers = "reactive" if args.reactive else "scripted"
    library = ROOT / "configs" / "encounters"
    if args.holdout:
        library, walkers = library / "holdout", walkers + "-holdout"
    wall0 = time.perf_counter()
    out = args.out / walkers
    if args.quick:
        overrides.update({"robot.kinect.width": 160, "robot.kinect.height": 120})
        plans = [(["full", "off"], 2, "quick")]
    else:
        plans = [(["full"], args.seeds, "full"), (["cv", "none", "off"], args.peer_seeds,
                                                  "peers")]
    if args.modes:
        keep = [m.strip() for m in args.modes.split(",") if m.strip()]
        unknown = sorted(set(keep) - set(MODES))
        if unknown:
            ap.error(f"unknown mode(s) {unknown}; choose from {sorted(MODES)}")
        plans = [([m for m in modes if m in keep], n, tag) for modes, n, tag in plans]
        plans = [p for p in plans if p[0]]
    rows = []
    for modes, seeds, tag in plans:
        exp = _experiment(out, modes, seeds, overrides, tag, library)
        _sweep(exp, out / tag, args.workers)
        csv = out / tag / "results.csv"
        if csv.exists():
            rows += read_results(csv)
    wall_s = time.perf_counter() - wall0

    groups = aggregate(rows, ("scenario", "variant"))
    modes = aggregate(rows, ("variant",))
    print(f"\nencounters benchmark ({walkers} walkers), {len(rows)} runs, wall {wall_s:.0f} s")
    print(f"{'scenario':28s} {'mode':5s} {'n':>3s} {'success':>8s} {'collide':>8s} "
          f"{'t_goal s':>8s} {'min sep m':>9s} {'discomf':>8s}")
    for g in groups:
        print(f"{str(g['scenario']):28s} {str(g['variant']):5s} {g['n']:3d} "
              f"{g['success_rate']:8.2f} {g['collision_rate']:8.2f} "
              f"{g['mean_time_to_goal_s']:8.1f} {g['min_separation_m']:9.2f} "
              f"{g['discomfort_fraction']:8.3f}")
    print()
    for g in modes:
        lo, hi = g["success_ci"]
        print(f"mode {g['variant']:5s} n={g['n']:3d} success {g['success_rate']:.2f} "
              f"[{lo:.2f}, {hi:.2f}] collisions {g['collision_rate']:.2f} "
              f"time to goal {g['mean_time_to_goal_s']:.1f} s")
    result = {
        "walkers": walkers, "runs": len(rows), "wall_s": wall_s, "quick": args.quick,
        "modes": {g["variant"]: {k: g[k] for k in ("n", "n_failed", "success_rate",
                                                   "success_ci", "collision_rate",
                                                   "collision_ci", "mean_time_to_goal_s",
                                                   "discomfort_fraction",
                                                   "min_separation_m")}
                  for g in modes},
        "scenarios": [{k: g[k] for k in ("scenario", "variant", "n", "success_rate",
                                         "collision_rate", "mean_time_to_goal_s",
                                         "discomfort_fraction", "min_separation_m")}
                      for g in groups],
    }
    if args.json:
        args.json.write_text(json.dumps(result, indent=2, default=float) + "\n")
    return 0


def yaml_value(text: str):
    import yaml
    return yaml.safe_load(text)


if __name__ == "__main__":
    raise SystemExit(main())
