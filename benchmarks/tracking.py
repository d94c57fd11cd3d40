"""Benchmark: moving-obstacle tracking and prediction on synthetic ground truth.

Prints a table and writes JSON with keys

* ``rmse_m``, ``id_switches``: 5 well-separated crossing movers, Kinect-like
  detection noise, 10 % missed frames, 30 Hz (peer: the raw detections' RMSE,
  ``rmse_raw_m``);
* ``ade_m``, ``fde_m`` (Markov, 2 s horizon, mean predicted position) against
  ``ade_cv_m``, ``fde_cv_m`` (constant velocity from the same Kalman track), on
  patrol-loop movers after 4 learned laps; ``*_turn_*`` restricted to windows
  with a turn of more than 60 deg, ``*_straight_*`` to straight movers;
* ``window_error_s``: the conflict window ``window_s`` (q = 0.5) of a robot
  standing at the crossing point, at 2 s lead: mean over trials of the larger of
  |t_in - true t_in| and |t_out - true t_out| (true: the mover's centre within
  ``R`` of the predicted point); ``window_error_cv_s`` for the CV peer;
* ``intrusion_time_error_s``: |predicted expected first entry - true first
  entry| into the robot's path at 2 s lead, :func:`predict_intrusions`
  (interpolated between two rasters; ``intrusion_time_error_raster_s`` with the
  single half-cell raster; peer ``intrusion_time_error_cv_s``: distance to the
  corridor / normal speed of the same Kalman track);
* ``step_ms_10_tracks``, ``step_ms_50_tracks``: one frame of detection (from a
  synthetic ~20k-point cloud, static walls in the map) + tracking + learning +
  collision prediction (3 s horizon) with every confirmed track predicted, with
  10 / 50 movers, median wall ms; the phases and the pruned prediction (tracks
  that cannot reach the robot skipped) in ``step_10`` / ``step_50``;
* ``predict_ms``: :meth:`MarkovPredictor.predict` full-grid output, 3 s
  horizon, 200 x 200 grid (peer: ``propagate_full_grid_ms``, the same 12
  mat-vecs on the whole 40 000-state sparse matrix instead of the reachable window);
* ``detect_depth_640x480``: depth image -> points -> detections for an analytic
  640x480 image (3 cylinders in a mapped room) at stride 1, 2, 4: min wall ms
  of ``detect`` and of ``points_from_depth``, detections found, max centroid error.

    python benchmarks/tracking.py [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

# this file is named like the package it measures: drop its own directory from
# the import path so ``import tracking`` finds the package, not this script
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import numpy as np  # noqa: E402
from apfnav.nav.grid import GridMap  # noqa: E402
from apfnav.tracking.chain import propagate  # noqa: E402
from apfnav.tracking.collision import path_cells, predict_collision, predict_intrusions  # noqa: E402
from apfnav.tracking.cv import ConstantVelocityPredictor  # noqa: E402
from apfnav.tracking.detect import detect  # noqa: E402
from apfnav.tracking.markov import MarkovPredictor  # noqa: E402
from apfnav.tracking.metrics import MotAccumulator, ade_fde  # noqa: E402
from apfnav.tracking.synthetic import (  # noqa: E402
    PolylineMover,
    crossing_scenario,
    noisy_detection,
    straight_mover,
    visible_cylinder_points,
)
from apfnav.tracking.tracker import MultiTargetTracker  # noqa: E402

SENSOR = np.array([0.0, -4.5])
DT = 1 / 30


def bench_tracking(seeds: int) -> dict:
    switches, sq, n_sq, raw = 0, 0.0, 0, []
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        movers = []
        for i in range(5):
            th = np.pi * i / 5 + rng.uniform(-0.1, 0.1)
            v = rng.uniform(0.6, 1.0) * np.array([np.cos(th), np.sin(th)])
            movers.append(straight_mover(-v * (2.0 + 1.6 * i), v, 30.0))
        trk, acc = MultiTargetTracker(), MotAccumulator()
        for k, t in enumerate(np.arange(0, 13.0, DT)):
            dets = []
            for m in movers:
                if rng.random() < 0.1:
                    continue
                d = noisy_detection(m.position(t), SENSOR, rng)
                raw.append(np.sum((d.centroid_m - m.position(t)) ** 2))
                dets.append(d)
            trk.update(dets, t)
            if k >= 10:
                acc.update({i: m.position(t) for i, m in enumerate(movers)}, trk.confirmed_tracks)
        switches += acc.id_switches
        sq += acc.sq_err
        n_sq += acc.matches
    return {"rmse_m": float(np.sqrt(sq / n_sq)), "rmse_raw_m": float(np.sqrt(np.mean(raw))),
            "id_switches": int(switches), "tracking_runs": seeds}


def loops() -> list[PolylineMover]:
    return [PolylineMover(np.array([[-2, -1.2], [1.5, -1.2], [1.5, 1.3], [-2, 1.3]]), 0.7),
            PolylineMover(np.array([[-2, -1.5], [2, -1.5], [0, 1.8]]), 0.6),
            PolylineMover(np.array([[-2, -1], [1, -1], [1, 0.5], [2.2, 0.5], [2.2, 1.8],
                                    [-2, 1.8]]), 0.8)]


def bench_prediction(eval_laps: float) -> dict:
    out = {k: [] for k in ("mk", "cv", "mk_turn", "cv_turn", "mk_straight", "cv_straight")}
    tn = np.arange(1, 9) * 0.25
    for j, m in enumerate(loops()):
        rng = np.random.default_rng(100 + j)
        lap = m.length_m / m.speed_m_s
        trk = MultiTargetTracker()
        pred = MarkovPredictor((-4, -4, 4, 4), 0.25, 0.25)
        for k in range(int((4 + eval_laps) * lap / DT)):
            t = k * DT
            trk.update([noisy_detection(m.position(t), SENSOR, rng)]
                       if rng.random() > 0.1 else [], t)
            pred.learn(trk.confirmed_tracks)
            if t > 4 * lap and k % 15 == 0 and trk.confirmed_tracks:
                tr = trk.confirmed_tracks[0]
                truth = m.position(t + tn)
                mk = ade_fde(pred.window_mean_xy(pred.predict_window(tr, 2.0))[1:], truth)
                cv = ade_fde(tr.position + np.outer(tn, tr.velocity), truth)
                out["mk"].append(mk)
                out["cv"].append(cv)
                d0, d1 = truth[1] - truth[0], truth[-1] - truth[-2]
                if d0 @ d1 / (np.linalg.norm(d0) * np.linalg.norm(d1) + 1e-12) < 0.5:
                    out["mk_turn"].append(mk)
                    out["cv_turn"].append(cv)
    # straight movers: the velocity prior should make Markov ~ constant velocity
    rng = np.random.default_rng(7)
    for _ in range(5):
        th = rng.uniform(0, 2 * np.pi)
        v = rng.uniform(0.4, 0.9) * np.array([np.cos(th), np.sin(th)])
        m = straight_mover(-3.0 * v / np.linalg.norm(v), v, 20.0)
        trk = MultiTargetTracker()
        pred = MarkovPredictor((-5, -5, 5, 5), 0.25, 0.25)
        for k in range(int(5.0 / DT)):
            t = k * DT
            trk.update([noisy_detection(m.position(t), SENSOR, rng)]
                       if rng.random() > 0.1 else [], t)
            pred.learn(trk.confirmed_tracks)
            if t > 2.0 and k % 15 == 0:
                tr = trk.confirmed_tracks[0]
                truth = m.position(t + tn)
                out["mk_straight"].append(
                    ade_fde(pred.window_mean_xy(pred.predict_window(tr, 2.0))[1:], truth))
                out["cv_straight"].append(ade_fde(tr.position + np.outer(tn, tr.velocity), truth))
    mean = {k: np.mean(v, axis=0) for k, v in out.items()}
    return {"ade_m": float(mean["mk"][0]), "fde_m": float(mean["mk"][1]),
            "ade_cv_m": float(mean["cv"][0]), "fde_cv_m": float(mean["cv"][1]),
            "fde_turn_m": float(mean["mk_turn"][1]), "fde_cv_turn_m": float(mean["cv_turn"][1]),
            "fde_straight_m": float(mean["mk_straight"][1]),
            "fde_cv_straight_m": float(mean["cv_straight"][1]),
            "prediction_windows": len(out["mk"]), "turn_windows": len(out["mk_turn"])}


def bench_intrusion(trials: int) -> dict:
    rng = np.random.default_rng(42)
    r_robot = 0.2
    errs, errs_cv, errs_raster, signed = [], [], [], []
    win_mk, win_cv = [], []
    cvp = ConstantVelocityPredictor((-5, -5, 5, 5), 0.25, 0.25, window_quantile=0.5)
    for _ in range(trials):
        # the robot's path: a horizontal line at a random offset within one cell
        # (its alignment with the grid aliases the entry by up to cell / 2 / speed)
        sc = crossing_scenario(rng, dt_s=DT, robot_radius_m=r_robot)
        path, m, ts, t_entry, yc = sc.path_xy_m, sc.mover, sc.times_s, sc.entry_s, sc.path_y_m
        trk = MultiTargetTracker()
        pred = MarkovPredictor((-5, -5, 5, 5), 0.25, 0.25)
        for t in ts:
            trk.update([noisy_detection(m.position(t), SENSOR, rng)]
                       if rng.random() > 0.1 else [], t)
            pred.learn(trk.confirmed_tracks)
            if t >= t_entry - 2.0:
                tr = trk.confirmed_tracks[0]
                A = path_cells(pred, path, r_robot + tr.radius_m)
                _, et_raster = pred.first_entry(tr, A, 24)
                errs_raster.append(abs(et_raster - (t_entry - t)))
                et = predict_intrusions(path, r_robot, [tr], pred, horizon_s=6.0)[0].time_s
                errs.append(abs(et - (t_entry - t)))
                signed.append(et - (t_entry - t))
                gap = abs(tr.position[1] - yc) - (r_robot + tr.radius_m)
                vn = -np.sign(tr.position[1] - yc) * tr.velocity[1]
                errs_cv.append(abs((gap / vn if vn > 0 else np.inf) - (t_entry - t)))
                # conflict window (q = 0.5) of a robot standing at the crossing point
                robot = np.repeat(sc.crossing_xy_m[None], 2, axis=0)
                for p_, out in ((MarkovPredictor((-5, -5, 5, 5), 0.25, 0.25,
                                                 window_quantile=0.5), win_mk), (cvp, win_cv)):
                    c = p_.predict_collision(np.array([0.0, 1.0]), robot, r_robot, [tr],
                                             horizon_s=4.0, clearance_m=0.1)
                    if c is None:
                        continue
                    R = r_robot + tr.radius_m + 0.1
                    tt = np.arange(0.0, 10.0, 0.005)
                    ins = np.hypot(*(m.position(t + tt) - c.point_m).T) <= R
                    if ins.any():
                        t_in, t_out = tt[np.argmax(ins)], tt[len(tt) - 1 - np.argmax(ins[::-1])]
                        out.append(max(abs(c.window_s[0] - t_in), abs(c.window_s[1] - t_out)))
                break
    return {"intrusion_time_error_s": float(np.mean(errs)),
            "intrusion_time_error_p90_s": float(np.quantile(errs, 0.9)),
            "intrusion_time_bias_s": float(np.mean(signed)),
            "intrusion_time_error_raster_s": float(np.mean(errs_raster)),
            "intrusion_time_error_cv_s": float(np.mean(errs_cv)), "intrusion_trials": trials,
            "window_error_s": float(np.mean(win_mk)) if win_mk else float("nan"),
            "window_error_cv_s": float(np.mean(win_cv)) if win_cv else float("nan"),
            "window_trials": len(win_mk), "window_trials_cv": len(win_cv)}


def timing_scene(n_movers: int, rng: np.random.Generator):
    side = int(np.ceil(np.sqrt(n_movers)))
    half = 1.3 * side
    centres = [np.array([(i % side - (side - 1) / 2) * 2.6, (i // side - (side - 1) / 2) * 2.6])
               for i in range(n_movers)]
    movers = [PolylineMover(c + 0.7 * np.array([[np.cos(a), np.sin(a)] for a in
                                                np.linspace(0, 2 * np.pi, 13)[:-1]]),
                            0.5, t0_s=-rng.uniform(0, 8)) for c in centres]
    res = 0.05
    n = int(round(2 * (half + 1) / res))
    occ = np.zeros((n, n), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    static = GridMap(occ, res, (-(half + 1), -(half + 1)))
    s = np.linspace(-(half + 1) + 0.03, half + 1 - 0.03, 250)
    w = half + 1 - 0.03
    wall_xy = np.concatenate([np.column_stack([s, np.full_like(s, w)]),
                              np.column_stack([s, np.full_like(s, -w)]),
                              np.column_stack([np.full_like(s, w), s]),
                              np.column_stack([np.full_like(s, -w), s])])
    wall = np.concatenate([np.column_stack([wall_xy, np.full(len(wall_xy), h)])
                           for h in np.linspace(0.1, 1.8, 8)])
    floor = np.column_stack([rng.uniform(-half, half, (10000, 2)), rng.normal(0, 0.005, 10000)])
    bounds = (-(half + 1), -(half + 1), half + 1, half + 1)
    return movers, static, np.concatenate([wall, floor]), bounds


def bench_step(n_movers: int, frames: int) -> dict:
    """Per-frame cost; ``total_ms`` predicts every confirmed track (no pruning)."""
    rng = np.random.default_rng(n_movers)
    movers, static, background, bounds = timing_scene(n_movers, rng)
    sensor = np.zeros(2) + 0.01
    trk = MultiTargetTracker()
    pred = MarkovPredictor(bounds, 0.25, 0.25)
    rt = np.linspace(0, 3.0, 13)
    rxy = np.stack([-1.3 + 0.5 * rt, 0.2 * rt], axis=1)
    ph = {"detect": [], "track": [], "predict": [], "predict_pruned": []}
    n_pts, n_conf = [], []
    for k in range(frames):
        t = k * DT
        pts = np.concatenate([background] + [
            visible_cylinder_points(m.position(t), m.radius_m, sensor, rng)
            for m in movers])
        n_pts.append(len(pts))
        t0 = time.perf_counter()
        dets = detect(pts, static, sensor)
        t1 = time.perf_counter()
        trk.update(dets, t)
        t2 = time.perf_counter()
        pred.learn(trk.confirmed_tracks)
        a = predict_collision(rt, rxy, 0.2, trk.confirmed_tracks, pred, horizon_s=3.0,
                              prune=False)
        t3 = time.perf_counter()
        b = predict_collision(rt, rxy, 0.2, trk.confirmed_tracks, pred, horizon_s=3.0)
        t4 = time.perf_counter()
        assert (a is None) == (b is None)
        if k >= 10:
            ph["detect"].append(t1 - t0)
            ph["track"].append(t2 - t1)
            ph["predict"].append(t3 - t2)
            ph["predict_pruned"].append(t4 - t3)
            n_conf.append(len(trk.confirmed_tracks))
    med = {k: 1e3 * float(np.median(v)) for k, v in ph.items()}
    base = np.array(ph["detect"]) + np.array(ph["track"])
    return {"total_ms": 1e3 * float(np.median(base + np.array(ph["predict"]))),
            "total_pruned_ms": 1e3 * float(np.median(base + np.array(ph["predict_pruned"]))),
            "p90_ms": 1e3 * float(np.quantile(base + np.array(ph["predict"]), 0.9)),
            "detect_ms": med["detect"], "track_ms": med["track"],
            "predict_ms": med["predict"], "predict_pruned_ms": med["predict_pruned"],
            "points": int(np.mean(n_pts)), "confirmed_tracks": float(np.mean(n_conf)),
            "frames": frames}


def bench_predict(reps: int) -> dict:
    from apfnav.tracking.tracker import Track

    pred = MarkovPredictor((-25, -25, 25, 25), 0.25, 0.25)
    assert pred.shape == (200, 200)
    tr = Track(id=1, x=np.array([0.3, 0.6, -0.2, 0.4]), P=np.diag([1e-3, 0.01, 1e-3, 0.01]),
               confirmed=True)

    def med(fn):
        fn()
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        return 1e3 * float(np.median(ts))

    PT = pred.transition_matrix(tr).T.tocsr()
    pi0 = pred.predict(tr, 0.0)[0].ravel()
    return {"predict_ms": med(lambda: pred.predict(tr, 3.0)),
            "predict_window_ms": med(lambda: pred.predict_window(tr, 3.0)),
            "propagate_full_grid_ms": med(lambda: propagate(PT, pi0, 12)),
            "transition_matrix_full_grid_ms": med(lambda: pred.transition_matrix(tr))}


def bench_detect_depth(reps: int) -> dict:
    """Detection from an analytic 640x480 depth image: 3 cylinders in a mapped room."""
    from apfnav.robot.camera import (
        OPTICAL_TO_BODY,
        CameraIntrinsics,
        planar_pose_matrix,
        pose_matrix,
    )
    from apfnav.tracking.detect import points_from_depth
    from apfnav.tracking.synthetic import render_depth

    K = CameraIntrinsics.from_fov(640, 480, 57.0, 43.0)
    T = planar_pose_matrix(0.0, 0.0, 0.0, 0.5) @ pose_matrix(np.zeros(3), OPTICAL_TO_BODY)
    room = (-1.0, -3.0, 5.0, 3.0)
    cyl = [(2.5, 0.3, 0.2, 1.5), (1.8, -0.6, 0.25, 1.7), (3.4, 1.0, 0.2, 1.6)]
    depth = render_depth(K, T, cyl, room_m=room)
    occ = np.zeros((120, 120), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    static = GridMap(occ, 0.05, (-1.0, -3.0))
    out = {}
    for stride in (1, 2, 4):
        ts, tp, err = [], [], []
        for _ in range(reps):
            t0 = time.perf_counter()
            pts = points_from_depth(depth, K, T, stride=stride)
            t1 = time.perf_counter()
            dets = detect(pts, static, np.zeros(2))
            t2 = time.perf_counter()
            tp.append(t1 - t0)
            ts.append(t2 - t1)
        for cx, cy, _, _ in cyl:
            err.append(min(np.hypot(*(d.centroid_m - [cx, cy])) for d in dets))
        out[f"stride_{stride}"] = {"ms": 1e3 * float(np.min(ts)),
                                   "points_from_depth_ms": 1e3 * float(np.min(tp)),
                                   "points": len(pts), "detections": len(dets),
                                   "max_centroid_error_m": float(np.max(err))}
    return {"detect_depth_640x480": out}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer runs")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    args = ap.parse_args(argv)
    q = args.quick
    r = {"quick": q}
    r.update(bench_tracking(2 if q else 10))
    r.update(bench_prediction(1.0 if q else 3.0))
    r.update(bench_intrusion(10 if q else 40))
    s10 = bench_step(10, 60 if q else 300)
    s50 = bench_step(50, 30 if q else 150)
    r["step_ms_10_tracks"], r["step_ms_50_tracks"] = s10["total_ms"], s50["total_ms"]
    r["step_10"], r["step_50"] = s10, s50
    r.update(bench_predict(20 if q else 100))
    r.update(bench_detect_depth(3 if q else 10))

    print("tracking benchmark" + (" (quick)" if q else ""))
    rows = [
        ("tracking RMSE (m)", r["rmse_m"], f"raw detections {r['rmse_raw_m']:.4f}"),
        ("id switches", r["id_switches"], f"{r['tracking_runs']} runs x 5 crossing movers"),
        ("ADE 2 s Markov / CV (m)", r["ade_m"], f"CV {r['ade_cv_m']:.3f}"),
        ("FDE 2 s Markov / CV (m)", r["fde_m"], f"CV {r['fde_cv_m']:.3f}"),
        ("FDE at turns Markov / CV (m)", r["fde_turn_m"], f"CV {r['fde_cv_turn_m']:.3f}"),
        ("FDE straight Markov / CV (m)", r["fde_straight_m"],
         f"CV {r['fde_cv_straight_m']:.3f}"),
        ("intrusion time error (s)", r["intrusion_time_error_s"],
         f"CV {r['intrusion_time_error_cv_s']:.3f}, p90 {r['intrusion_time_error_p90_s']:.3f}, "
         f"bias {r['intrusion_time_bias_s']:+.3f}, one raster "
         f"{r['intrusion_time_error_raster_s']:.3f}"),
        ("conflict window error (s)", r["window_error_s"],
         f"CV {r['window_error_cv_s']:.3f} (max of |t_in|, |t_out| errors, q = 0.5; "
         f"{r['window_trials']} / {r['window_trials_cv']} predicted)"),
        ("step 10 movers (ms)", r["step_ms_10_tracks"],
         f"detect {s10['detect_ms']:.2f} track {s10['track_ms']:.2f} "
         f"predict {s10['predict_ms']:.2f} (pruned {s10['predict_pruned_ms']:.2f}), "
         f"{s10['confirmed_tracks']:.1f} tracks, {s10['points']} pts"),
        ("step 50 movers (ms)", r["step_ms_50_tracks"],
         f"detect {s50['detect_ms']:.2f} track {s50['track_ms']:.2f} "
         f"predict {s50['predict_ms']:.2f} (pruned {s50['predict_pruned_ms']:.2f}), "
         f"{s50['confirmed_tracks']:.1f} tracks, {s50['points']} pts"),
        ("predict 3 s, 200x200 (ms)", r["predict_ms"],
         f"window only {r['predict_window_ms']:.3f}, full-grid propagate "
         f"{r['propagate_full_grid_ms']:.3f}"),
    ]
    for s_, d in r["detect_depth_640x480"].items():
        rows.append((f"detect 640x480 {s_} (ms)", d["ms"],
                     f"{d['points']} pts (+{d['points_from_depth_ms']:.1f} ms depth_to_points), "
                     f"{d['detections']}/3 found, max centroid error "
                     f"{d['max_centroid_error_m']:.3f} m"))
    for name, val, note in rows:
        print(f"{name:<30}{val:>10.4g}   {note}")
    if args.json:
        args.json.write_text(json.dumps(r, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
