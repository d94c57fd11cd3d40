"""Benchmark: sweep throughput with 1 and 2 local workers and with Ray.

Prints a table and writes JSON with keys ``runs_per_min_1``, ``runs_per_min_2``,
``runs_per_min_ray_2`` (finished runs per wall minute, worker start-up
included), ``speedup_2`` (runs_per_min_2 / runs_per_min_1), ``ray_overhead_s``
(``ray.init`` of a local 2-CPU instance plus one empty task) and
``session_rtf_full_kinect`` (one session at the full 640x480 Kinect, sim s /
wall s, on one core) with ``session_rtf_full_kinect_cpu`` (the same session, sim s
per CPU s of the process: less sensitive to other load on a shared machine), plus
``per_run_wall_s`` (mean session wall time).
Targets (issue 11): ``speedup_2`` >= 1.8, Ray within 10 % of the local
backend once started, ``session_rtf_full_kinect`` >= 5.

    python benchmarks/sweep.py [--quick] [--json FILE] [--no-ray]

The sweep is ``configs/u_trap.yaml`` at 160x120 with 8 s sessions (``--quick``:
4 runs of 4 s); on a shared machine the figures move with the load.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# this folder holds benchmarks/tracking.py, which would hide the tracking package
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(ROOT))


def _experiment(tmp: Path, runs: int, timeout_s: float) -> Path:
    exp = tmp / "bench.yaml"
    exp.write_text(f"base: {ROOT / 'configs' / 'u_trap.yaml'}\n"
                   f"set:\n  session.timeout_s: {timeout_s}\n  robot.kinect.width: 160\n"
                   "  robot.kinect.height: 120\n  output.plot: false\n  output.log: false\n"
                   f"seeds: {runs}\n")
    return exp


def _timed_sweep(exp: Path, out: Path, workers: int, backend: str = "local") -> dict:
    from apfnav.sweep import run_sweep

    t0 = time.perf_counter()
    res = run_sweep(exp, out, workers, backend=backend, progress=False)
    wall = time.perf_counter() - t0
    walls = [r["wall_s"] for r in res.rows if r.get("wall_s") is not None]
    return {"runs": res.ran, "failed": res.failed, "wall_s": wall,
            "runs_per_min": 60.0 * res.ran / wall,
            "per_run_wall_s": sum(walls) / max(1, len(walls))}


def _ray_overhead() -> float | None:
    try:
        import ray
    except ImportError:
        return None
    t0 = time.perf_counter()
    try:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        ray.get(ray.remote(lambda: None).remote())
    except Exception as exc:  # noqa: BLE001 - e.g. the raylet times out on a loaded machine
        print(f"ray did not start: {exc}", file=sys.stderr)
        ray.shutdown()
        return None
    return time.perf_counter() - t0


def _full_kinect_rtf(timeout_s: float) -> tuple[float, float]:
    """Real-time factor of one demo session at the full 640x480 Kinect: simulated s per
    wall s (what ``summary.json``'s ``rtf`` says) and per CPU s of this process (one
    core; on a shared machine the wall figure measures the load, the CPU one less so)."""
    from apfnav.config import load_config
    from apfnav.session import Session

    cfg = load_config(ROOT / "configs" / "demo.yaml", [f"session.timeout_s={timeout_s}",
                                                       "robot.kinect.width=640",
                                                       "robot.kinect.height=480"])
    cpu0 = time.process_time()
    summary = Session(cfg, None, progress=False).run().summary
    cpu_s = time.process_time() - cpu0
    return float(summary["rtf"]), float(summary["time_s"]) / max(cpu_s, 1e-9)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--quick", action="store_true", help="4 runs of 4 s")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--no-ray", action="store_true", help="skip the Ray backend")
    args = ap.parse_args(argv)
    runs, timeout_s = (4, 4.0) if args.quick else (8, 8.0)

    result: dict = {"quick": args.quick, "runs": runs, "session_timeout_s": timeout_s}
    if hasattr(os, "getloadavg"):
        result["load_avg_1min_at_start"] = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        exp = _experiment(tmp, runs, timeout_s)
        one = _timed_sweep(exp, tmp / "w1", 1)
        two = _timed_sweep(exp, tmp / "w2", 2)
        result.update(runs_per_min_1=one["runs_per_min"], runs_per_min_2=two["runs_per_min"],
                      speedup_2=two["runs_per_min"] / one["runs_per_min"],
                      per_run_wall_s=one["per_run_wall_s"],
                      failed=one["failed"] + two["failed"])
        overhead = None if args.no_ray else _ray_overhead()
        result["ray_overhead_s"] = overhead
        if overhead is not None:
            import ray

            try:
                r = _timed_sweep(exp, tmp / "ray", 2, backend="ray")
            finally:
                ray.shutdown()
            result["runs_per_min_ray_2"] = r["runs_per_min"]
            result["ray_vs_local_2"] = r["runs_per_min"] / two["runs_per_min"]
        else:
            result["runs_per_min_ray_2"] = None
    rtf_wall, rtf_cpu = _full_kinect_rtf(5.0 if args.quick else 15.0)
    result["session_rtf_full_kinect"] = rtf_wall
    result["session_rtf_full_kinect_cpu"] = rtf_cpu

    print(f"sweep benchmark: {runs} runs of u_trap, {timeout_s:g} s each, Kinect 160x120")
    for key in ("runs_per_min_1", "runs_per_min_2", "speedup_2", "runs_per_min_ray_2",
                "ray_vs_local_2", "ray_overhead_s", "per_run_wall_s",
                "session_rtf_full_kinect", "session_rtf_full_kinect_cpu"):
        v = result.get(key)
        print(f"  {key:28s} {'-' if v is None else f'{v:.2f}'}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
