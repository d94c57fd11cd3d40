"""Benchmark: the floor-plan library's tours, with and without a prior map, midpoint
planner against A* as the global planner (same controller), through `apfnav sweep`.

    python benchmarks/floors.py [--quick] [--seeds N] [--workers 2] [--out DIR] [--json FILE]
                                [--holdout]

Prints the sweep's progress, then a table per floor and variant (with each run's
end reason), the wall time, and writes JSON with per variant ``tour_completion``
(goals reached over goals in all runs), ``stuck_runs``, ``collisions`` (runs with
any), ``angle_over_length_rad_m`` (median over runs), ``plan_angle_over_length_rad_m``
(median of the planned tours'), ``aol_ratio`` (median of driven / planned per
run), ``aol_ratio_without_looks`` (the same with the look turns and the turns back
in place after them taken out, :func:`turn_split`; reported beside, never instead of,
``aol_ratio``), ``look_turn_share`` (median share of the heading change that is look
turns and turns back), ``looks``, ``ghost_tracks`` (total), and ``per_floor`` with
the same figures and every
run's ``end_reason``, ``goals_reached``/``goals_total`` and failing goal.
Targets (issue 14): tour_completion 1.0 with a prior map and >= 0.95 without,
0 collisions, 0 stuck runs, 0 ghost tracks, driven angle over length <= 1.5x the
planned path's.

``--quick``: one seed, Kinect 160x120, and each tour cut to its first goals whose
straight-line legs add up to at most ``QUICK_TOUR_M`` (at least one goal), with a
timeout of ``60 s + 4 s/m`` of those legs: every floor and variant, in about a
quarter of an hour on two idle cores -- a check, not the measurement (the full
tours are 5-8 minutes each).

``--floors office,home`` and ``--variants midpoint_known,astar_known`` run a subset
(a loaded machine). The sweep is resumable: rerunning with the same ``--out`` only
runs what is missing, and tabulates everything finished.

``--holdout``: also run the floors in ``configs/floors/holdout/`` (floors the
navigation was never tuned on).
"""

from __future__ import annotations

import argparse
import json
import math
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
RETURN_S = 4.0
"""turn_split: the turn back after a look is looked for this long (s)."""
QUICK_TOUR_M = 15.0
"""--quick: straight-line length of the tour prefix each floor keeps (m)."""


def quick_base(src: Path, dst_dir: Path) -> Path:
    """A copy of the floor config ``src`` with its tour cut for --quick (module doc);
    relative map paths are made absolute so the copy loads from ``dst_dir``."""
    import yaml

    d = yaml.safe_load(src.read_text(encoding="utf-8"))
    s = d["session"]
    here = list(s["start"]["xy_m"])
    goals, legs = [], 0.0
    for g in s.get("goals_xy_m") or [s["goal_xy_m"]]:
        leg = math.hypot(g[0] - here[0], g[1] - here[1])
        if goals and legs + leg > QUICK_TOUR_M:
            break
        goals.append(g)
        legs += leg
        here = g
    s.pop("goal_xy_m", None)
    s["goals_xy_m"] = goals
    s["timeout_s"] = round(60.0 + 4.0 * legs)
    m = (d.get("world") or {}).get("map")
    if isinstance(m, dict) and "file" in m and not Path(m["file"]).is_absolute():
        m["file"] = str((src.parent / m["file"]).resolve())
    dst_dir.mkdir(parents=True, exist_ok=True)
    dst = dst_dir / src.name
    dst.write_text(yaml.safe_dump(d, sort_keys=False), encoding="utf-8")
    return dst


def turn_split(log_path: Path) -> dict | None:
    """Where a run's heading change comes from, from its ``log.jsonl`` (true poses).

    ``total_rad``: sum of ``|wrap(yaw[k+1] - yaw[k])|`` over the ticks (the numerator
    of ``angle_over_length_rad_m``); ``look_rad``: on ticks whose command came from a
    look (``cmd_source == "look"``); ``return_rad``: the turn back to the path after a
    look -- from the end of a look, the turning against the look's net turn, up to
    that net turn's size, within ``RETURN_S`` (in place or while driving on);
    ``length_m``: the driven length. ``None`` without a log or true poses.
    """
    try:
        lines = log_path.read_text(encoding="utf-8").splitlines()
    except OSError:
        return None
    t, yaw, xy, src = [], [], [], []
    for ln in lines:
        r = json.loads(ln)
        if r.get("pose_true") is None:
            continue
        t.append(r["t"])
        yaw.append(r["pose_true"][2])
        xy.append(r["pose_true"][:2])
        src.append(r.get("cmd_source"))
    if len(yaw) < 2:
        return None
    total = look = back = length = 0.0
    net = 0.0      # the running look's signed turn
    budget = 0.0   # what is left of the turn back
    until = -math.inf
    for k in range(len(yaw) - 1):
        d = math.remainder(yaw[k + 1] - yaw[k], math.tau)
        length += math.hypot(xy[k + 1][0] - xy[k][0], xy[k + 1][1] - xy[k][1])
        total += abs(d)
        if src[k] == "look":
            look += abs(d)
            net += d
            continue
        if net != 0.0:  # a look just ended: turn back by up to its net turn
            budget, sign, until, net = abs(net), -math.copysign(1.0, net), t[k] + RETURN_S, 0.0
        if budget > 0 and t[k] <= until and d * sign > 0:
            take = min(abs(d), budget)
            back += take
            budget -= take
    return {"total_rad": total, "look_rad": look, "return_rad": back, "length_m": length}


def _num(r: dict, key: str) -> float | None:
    v = r.get(key)
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def figures(rs: list[dict], splits: dict | None = None) -> dict:
    """The benchmark's figures over result rows (module docstring); ``splits``: run id
    -> :func:`turn_split` for the look figures."""
    ok = [r for r in rs if r.get("status") == "ok"]
    sp = [(r, x) for r in ok if (x := (splits or {}).get(str(r.get("run_id")))) is not None]
    share = [(x["look_rad"] + x["return_rad"]) / x["total_rad"] for _, x in sp
             if x["total_rad"] > 0]
    ratio_nl = [(x["total_rad"] - x["look_rad"] - x["return_rad"]) / x["length_m"] / p
                for r, x in sp
                if x["length_m"] > 1e-3 and (p := _num(r, "plan_angle_over_length_rad_m"))]
    reached = sum(int(_num(r, "goals_reached") or 0) for r in ok)
    total = sum(int(_num(r, "goals_total") or 0) for r in ok)
    aol = [v for r in ok if (v := _num(r, "angle_over_length_rad_m")) is not None]
    paol = [v for r in ok if (v := _num(r, "plan_angle_over_length_rad_m")) is not None]
    ratio = [a / p for r in ok
             if (a := _num(r, "angle_over_length_rad_m")) is not None
             and (p := _num(r, "plan_angle_over_length_rad_m"))]
    return {"runs": len(ok), "failed_runs": len(rs) - len(ok),
            "goals_reached": reached, "goals_total": total,
            "tour_completion": reached / total if total else None,
            "stuck_runs": sum(r.get("end_reason") == "stuck" for r in ok),
            "collisions": sum((_num(r, "collisions") or 0) > 0 for r in ok),
            "angle_over_length_rad_m": statistics.median(aol) if aol else None,
            "plan_angle_over_length_rad_m": statistics.median(paol) if paol else None,
            "aol_ratio": statistics.median(ratio) if ratio else None,
            "look_turn_share": statistics.median(share) if share else None,
            "aol_ratio_without_looks": statistics.median(ratio_nl) if ratio_nl else None,
            "looks": sum(int(_num(r, "looks.looks") or 0) for r in ok),
            "ghost_tracks": sum(int(_num(r, "ghost_tracks") or 0) for r in ok),
            "recoveries": sum(int(_num(r, "recoveries.attempts") or 0) for r in ok),
            "plan_failures": sum(int(_num(r, "plan_failures") or 0) for r in ok)}


def _summary(out: Path, row: dict) -> dict:
    """The run's own summary.json (lists such as ``stuck_goal_xy_m`` are not in the CSV)."""
    p = out / "runs" / str(row.get("run_id")) / "summary.json"
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _fmt(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def main(argv: list[str] | None = None) -> int:
    import yaml

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--holdout", action="store_true")
    ap.add_argument("--floors", help="comma-separated floor names (default: all)")
    ap.add_argument("--variants", help=f"comma-separated, of {','.join(VARIANTS)}")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "bench_floors")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    args.out = args.out.resolve()   # the experiment file names its bases absolutely

    from apfnav.sweep_results import read_results

    overrides: dict = {"output.plot": False}
    seeds = args.seeds
    floors = sorted((ROOT / "configs" / "floors").glob("*.yaml"))
    if args.holdout:
        floors += sorted((ROOT / "configs" / "floors" / "holdout").glob("*.yaml"))
    if args.floors:
        keep = set(args.floors.split(","))
        floors = [f for f in floors if f.stem in keep]
    variants = VARIANTS
    if args.variants:
        variants = {k: v for k, v in VARIANTS.items() if k in args.variants.split(",")}
    args.out.mkdir(parents=True, exist_ok=True)
    if args.quick:
        overrides.update({"robot.kinect.width": 160, "robot.kinect.height": 120})
        seeds = 1
        floors = [quick_base(f, args.out / "quick_bases") for f in floors]
    exp = {"name": "floors", "bases": [str(f) for f in floors], "variants": variants,
           "set": overrides, "seeds": seeds}
    path = args.out / "experiment.yaml"
    path.write_text(yaml.safe_dump(exp, sort_keys=False), encoding="utf-8")
    n_runs = len(floors) * len(variants) * seeds
    print(f"floors benchmark: {len(floors)} floors x {len(variants)} variants x {seeds} "
          f"seed(s) = {n_runs} runs, {args.workers} workers, out {args.out}", flush=True)
    wall0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "apfnav", "sweep", str(path), "--out",
                    str(args.out), "--workers", str(args.workers)], check=False, cwd=ROOT)
    wall_s = time.perf_counter() - wall0
    csv = args.out / "results.csv"
    rows = read_results(csv) if csv.exists() else []

    splits = {str(r.get("run_id")): turn_split(args.out / "runs" / str(r.get("run_id"))
                                               / "log.jsonl") for r in rows}
    print(f"\nfloors benchmark: {len(rows)} runs, wall {wall_s:.0f} s")
    print(f"{'floor':12s} {'variant':17s} {'goals':>6s} {'stuck':>5s} {'coll':>4s} "
          f"{'ang/len':>7s} {'plan':>6s} {'ratio':>5s} {'no-look':>7s} {'looks':>5s} "
          f"{'ghosts':>6s} {'recov':>5s}  end reasons")
    groups: dict = {}
    for r in rows:
        groups.setdefault((r.get("scenario"), r.get("variant")), []).append(r)
    per_floor: dict = {}
    for (floor, var), rs in groups.items():
        f = figures(rs, splits)
        f["end_reasons"] = [r.get("end_reason") or r.get("status") for r in rs]
        f["stuck_goals"] = [g for r in rs if (g := _summary(args.out, r).get("stuck_goal_xy_m"))]
        per_floor.setdefault(str(floor), {})[str(var)] = f
        print(f"{str(floor):12s} {str(var):17s} {f['goals_reached']:>3d}/{f['goals_total']:<2d} "
              f"{f['stuck_runs']:5d} {f['collisions']:4d} "
              f"{_fmt(f['angle_over_length_rad_m'], '7.3f')} "
              f"{_fmt(f['plan_angle_over_length_rad_m'], '6.3f')} "
              f"{_fmt(f['aol_ratio'], '5.2f')} {_fmt(f['aol_ratio_without_looks'], '7.2f')} "
              f"{f['looks']:5d} {f['ghost_tracks']:6d} "
              f"{f['recoveries']:5d}  {','.join(map(str, f['end_reasons']))}")
    result = {"runs": len(rows), "wall_s": wall_s, "quick": args.quick, "seeds": seeds,
              "floors": [f.stem for f in floors],
              "variants": {v: figures([r for r in rows if r.get("variant") == v], splits)
                           for v in variants},
              "per_floor": per_floor}
    print("\nby variant (A* is the peer: same controller, same tours)")
    for v, f in result["variants"].items():
        print(f"  {v:17s} tour_completion {_fmt(f['tour_completion'], '.2f')}  stuck "
              f"{f['stuck_runs']}  collisions {f['collisions']}  ang/len "
              f"{_fmt(f['angle_over_length_rad_m'], '.3f')} (x{_fmt(f['aol_ratio'], '.2f')} "
              f"of planned; x{_fmt(f['aol_ratio_without_looks'], '.2f')} without the look "
              f"turns, looks {_fmt(f['look_turn_share'], '.0%')} of the turning)  "
              f"ghosts {f['ghost_tracks']}")
    print(f"wall time {wall_s:.0f} s")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
