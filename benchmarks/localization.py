"""Localization: pose error of odometry, gyro-fused odometry and AMCL; convergence,
kidnap recovery and the filter's update time.

    python benchmarks/localization.py [--quick] [--json FILE]

* ``update_ms_500``, ``update_ms_2000``: one filter update (motion model, 60-beam
  likelihood field, low-variance + KLD resampling, cluster estimate) with 500 and
  2000 particles (KLD bounds pinned so the count stays), median (and ``_min``) of 30,
  wall clock, and ``update_cpu_ms_*`` the median thread CPU time (what the update
  costs when the shared machine's other jobs are not counted), in the
  synthetic non-symmetric room of :mod:`apfnav.localization.synthetic`.
* ``converge_updates``, ``converge_s``: updates (and seconds of turning on the spot
  at 0.5 rad/s) until the estimate stays within 10 cm / 3 deg, from a 0.5 m /
  20 deg initial error (Kinect-tuned parameters of docs/localization.md).
* ``kidnap_detect_updates``, ``kidnap_recover_updates``: after a 4 m teleport
  (beam-fit check; ``_likelihood``: the likelihood-ratio check instead).
* The long patrol (``configs/long_patrol.yaml``; ``--quick``: its first 4 goals,
  Kinect at 160x120): ``odom_error_m_p95`` (odometry only), ``gyro_odom_error_m_p95``
  (gyro-fused heading), ``amcl_error_m_mean``, ``amcl_error_m_p95``,
  ``amcl_error_deg_p95``, and goals reached / collisions of each run.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from apfnav.localization.synthetic import ROOM_START as START  # noqa: E402
from apfnav.localization.synthetic import cast_scan, kinect_angles  # noqa: E402
from apfnav.localization.synthetic import pose_error as _err  # noqa: E402
from apfnav.localization.synthetic import room_filter as _filter  # noqa: E402


def update_ms(n: int, repeats: int = 30) -> tuple[float, float, float]:
    amcl, field, rng = _filter(0, min_particles=n, max_particles=n)
    amcl.set_initial_pose(START, [0.01, 0.01, 0.003])
    times, cpu = [], []
    odom = np.zeros(3)
    truth = START.copy()
    for _ in range(repeats):
        truth = truth + [0.0, 0.0, 0.25]
        odom = odom + [0.0, 0.0, 0.25]
        scan = cast_scan(field, truth, kinect_angles(160), noise_m=0.01, rng=rng)
        t0, c0 = time.perf_counter(), time.thread_time()
        amcl.update(odom, scan)
        _ = amcl.pose
        times.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    return (float(np.median(times) * 1e3), float(np.min(times) * 1e3),
            float(np.median(cpu) * 1e3))


def _spin(amcl, field, rng, steps, kidnap_at=None, kidnap_to=None):
    truth, odom = START.copy(), np.zeros(3)
    out = []
    for k in range(steps):
        if kidnap_at is not None and k == kidnap_at:
            truth = kidnap_to.copy()
        truth = truth + [0.0, 0.0, 0.05]
        odom = odom + [0.0, 0.0, 0.0505]
        scan = cast_scan(field, truth, kinect_angles(160), noise_m=0.01, rng=rng)
        if amcl.update(odom, scan):
            out.append((amcl.updates, amcl.lost_events, *_err(amcl.pose, truth)))
    return np.array(out)


def _settled(log: np.ndarray, after: float = 0) -> int | None:
    """First update from which the error stays under 10 cm / 3 deg."""
    ok = (log[:, 2] < 0.10) & (log[:, 3] < 3.0) & (log[:, 0] >= after)
    for i in range(len(log)):
        if ok[i:].all() and log[i, 0] >= after:
            return int(log[i, 0])
    return None


def convergence(seeds: list[int]) -> dict:
    ups = []
    for s in seeds:
        amcl, field, rng = _filter(s)
        amcl.set_initial_pose(START + [0.4, 0.3, math.radians(20)], [0.25, 0.25, 0.12])
        ups.append(_settled(_spin(amcl, field, rng, 260)))
    good = [u for u in ups if u is not None]
    return {"converge_updates": float(np.median(good)) if good else None,
            "converge_s": (float(np.median(good)) * 0.2 / 0.5 if good else None),
            "converge_failures": len(ups) - len(good)}


def kidnap(check: str = "beam_fit") -> dict:
    """Kidnap detection and recovery with the beam-fit check (``lost_beam_fit: 0.5``)
    or the likelihood check (``lost_likelihood_ratio: 0.5``, keys ``*_likelihood``)."""
    lost_kw = ({"lost_beam_fit": 0.5} if check == "beam_fit"
               else {"lost_likelihood_ratio": 0.5})
    amcl, field, rng = _filter(1, max_particles=5000, recovery_alpha_slow=0.001,
                               recovery_alpha_fast=0.1, **lost_kw)
    amcl.set_initial_pose(START, [0.01, 0.01, 0.003])
    log = _spin(amcl, field, rng, 600, kidnap_at=150, kidnap_to=np.array([5.5, 1.0, 2.0]))
    at = int(150 * 0.0505 / 0.2)
    lost = log[log[:, 1] >= 1]
    det = int(lost[0, 0]) if len(lost) else None
    rec = _settled(log, after=at + 1)
    sfx = "" if check == "beam_fit" else "_likelihood"
    return {f"kidnap_detect_updates{sfx}": None if det is None else det - at,
            f"kidnap_recover_updates{sfx}": None if rec is None else rec - at}


def patrol(quick: bool) -> dict:
    from apfnav.config import load_config
    from apfnav.session import Session

    base = load_config(ROOT / "configs" / "long_patrol.yaml")
    runs = {"odom": {"localization": {"kind": "odometry"}},
            "gyro_odom": {"localization": {"kind": "odometry"},
                          "robot": {"odometry": {"heading": "gyro"}}},
            "amcl": {}}
    out: dict = {}
    for name, over in runs.items():
        data = base.model_dump()
        for sec, vals in over.items():
            for k, v in vals.items():
                if isinstance(v, dict):
                    data[sec][k].update(v)
                else:
                    data[sec][k] = v
        data["output"].update(plot=False, log=False, progress=False)
        if quick:
            data["session"]["goals_xy_m"] = data["session"]["goals_xy_m"][:4]
            data["session"]["timeout_s"] = 240
            data["robot"]["kinect"].update(width=160, height=120)
        cfg = type(base).model_validate(data)
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            s = Session(cfg, Path(tmp), progress=False).run().summary
        e = s.get("localization_error_m") or {}
        d = s.get("localization_error_deg") or {}
        out[f"{name}_error_m_mean"] = e.get("mean")
        out[f"{name}_error_m_p95"] = e.get("p95")
        out[f"{name}_error_deg_p95"] = d.get("p95")
        out[f"{name}_goals_reached"] = s.get("goals_reached")
        out[f"{name}_collisions"] = s.get("collisions")
        out[f"{name}_path_m"] = s.get("path_length_m")
        out[f"{name}_time_s"] = s.get("time_s")
        out[f"{name}_wall_s"] = time.perf_counter() - t0
    out["goals_total"] = len(cfg.goals)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer seeds, a short patrol")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--no-patrol", action="store_true", help="skip the session runs")
    args = ap.parse_args(argv)
    res: dict = {"machine": platform.machine(), "python": platform.python_version(),
                 "quick": args.quick}
    for n in (500, 2000):
        # the minimum is the better estimate of the cost on a shared machine
        res[f"update_ms_{n}"], res[f"update_ms_{n}_min"], res[f"update_cpu_ms_{n}"] = \
            update_ms(n)
    res.update(convergence([1, 2] if args.quick else [1, 2, 3, 4, 5]))
    res.update(kidnap())
    res.update(kidnap("likelihood"))
    if not args.no_patrol:
        res.update(patrol(args.quick))
    width = max(len(k) for k in res)
    for k, v in res.items():
        print(f"{k:<{width}}  {v:.4g}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
