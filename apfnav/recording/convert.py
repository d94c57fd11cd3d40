"""A recording from an existing run's ``log.jsonl`` (``apfnav convert RUN_DIR --to mcap``).

The log holds one line per control tick (:func:`apfnav.session_report.log_record`):
poses, command, speed scale and limit, the *next* waypoint, the confirmed tracks
``[id, x, y, vx, vy]``, the predicted collision and the true movers. From it come
the same channels as a live recording (:mod:`apfnav.recording.session`) as far
as the log holds the data:

* ``/tf``, ``/pose/true``, ``/pose/odom``, ``/cmd``, ``/summary`` every tick;
* ``/plan``: the line from the robot to its next waypoint (the log has no whole
  plan), when the waypoint changes;
* ``/tracks`` and ``/predictions`` when they change: the log holds no predictor
  state, so the forecasts are the tracks' constant-velocity paths (model
  ``constant velocity (log)``, not the live recording's Markov cells), + the predicted
  collision; track radii are not logged (drawn at
  ``track_radius_m``);
* ``/movers/true`` every tick with movers; ``/log``: predicted collisions appearing,
  contacts and the end;
* ``/map`` (and the camera on ``/tf``) only with the run's config;
* the last ``/summary`` message holds ``summary.json`` when the run has one.

Not in the log, so never in a converted recording: ``/costmap``, ``/camera/points``,
``/midpoints``.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from apfnav.errors import InputError
from apfnav.recording import messages as fm
from apfnav.recording.session import BELIEF_FRAME, FINAL_AFTER_S, TRUTH_FRAME, map_values
from apfnav.recording.writer import McapRecording

if TYPE_CHECKING:
    from apfnav.config import ExperimentConfig

TRACK_RADIUS_M = 0.25
"""Radius drawn for a converted track (the log does not hold it)."""


def read_log(path: Path) -> Iterator[tuple[int, dict[str, Any]]]:
    """``(line_number, record)`` of a ``log.jsonl``; a torn last line (a crash in the
    middle of a write) is skipped, a bad line elsewhere raises :class:`InputError`."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise InputError(f"{path}: no such log (run the session with output.log: true)"
                         ) from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    for i, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            float(rec["t"])
        except (ValueError, KeyError, TypeError) as exc:
            if i == len(lines):
                return
            raise InputError(f"{path}:{i}: not a log record ({type(exc).__name__}: {exc})"
                             ) from None
        yield i, rec


def convert_log(run_dir: str | Path, out_path: str | Path | None = None, *,
                cfg: ExperimentConfig | None = None, overwrite: bool = False) -> Path:
    """Write ``RUN_DIR/session.mcap`` (or ``out_path``) from ``RUN_DIR/log.jsonl``.

    Parameters
    ----------
    run_dir : a run's output directory (``log.jsonl``, optionally ``summary.json``).
    out_path : the recording (default ``run_dir/session.mcap``).
    cfg : the run's config: adds ``/map``, the camera frame and the prediction horizon.
    overwrite : replace an existing file (default: refuse, it may be a live recording).

    Returns
    -------
    The path written.

    Raises
    ------
    InputError
        No log, a corrupt log line, or an existing output without ``overwrite``.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: no such run directory")
    out = Path(out_path) if out_path is not None else run_dir / "session.mcap"
    if out.exists() and not overwrite:
        raise InputError(f"{out}: already exists (a live recording?); pass --force to "
                         "replace it")
    records = list(read_log(run_dir / "log.jsonl"))
    summary = None
    try:
        summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        pass
    step_s, horizon_s, camera, grid = 0.5, 4.0, None, None
    if cfg is not None:
        step_s, horizon_s = cfg.tracking.prediction.step_s, cfg.tracking.prediction.horizon_s
        grid = cfg.static_grid()
        if cfg.robot.kinect.enabled:
            camera = _camera_in_base(cfg)
    tmp = out.with_suffix(out.suffix + ".tmp")
    meta = {"apfnav": {"source": str(run_dir / "log.jsonl"), "converted": "true",
                       "time": "simulated session time"}}
    with McapRecording(tmp, metadata=meta) as rec:
        _write(rec, records, grid, camera, step_s, horizon_s, summary)
    tmp.replace(out)
    return out


def _camera_in_base(cfg: ExperimentConfig) -> np.ndarray:
    """The Kinect's optical frame in ``base_link``, from the URDF (as SimKinect builds it)."""
    from apfnav.robot.camera import OPTICAL_TO_BODY
    from apfnav.robot.sim_kinect import CAMERA_LINK, link_in_base
    from apfnav.robot.sim_world import default_urdf_path

    urdf = cfg.resolve_path(cfg.robot.urdf) if cfg.robot.urdf else default_urdf_path()
    T = link_in_base(urdf, CAMERA_LINK)
    T[:3, :3] = T[:3, :3] @ OPTICAL_TO_BODY
    return T


def _write(rec: McapRecording, records: list[tuple[int, dict]], grid: Any,
           camera: np.ndarray | None, step_s: float, horizon_s: float,
           summary: dict | None) -> None:
    last_wp: Any = ()
    last_tracks: Any = ()
    last_pred: Any = ()
    collisions = 0
    t = 0.0
    for n, (_, r) in enumerate(records):
        t = float(r["t"])
        odom = r.get("pose_odom") or [0.0, 0.0, 0.0]
        if n == 0 and grid is not None:
            rec.write_proto("/map", fm.grid_message(map_values(grid), grid.resolution_m,
                                                    grid.origin_m, TRUTH_FRAME, t), t)
        rec.write_proto("/tf", fm.tf_tree(t, odom, camera_in_base=camera), t)
        if r.get("pose_true") is not None:
            rec.write_proto("/pose/true", fm.pose_in_frame(r["pose_true"], TRUTH_FRAME, t), t)
        rec.write_proto("/pose/odom", fm.pose_in_frame(odom, BELIEF_FRAME, t), t)
        if r.get("movers_true"):
            rec.write_proto("/movers/true", fm.movers_scene(r["movers_true"], TRUTH_FRAME, t), t)
        wp = r.get("waypoint")
        if wp != last_wp:
            path = np.zeros((0, 2)) if wp is None else np.array([odom[:2], wp], dtype=float)
            rec.write_proto("/plan", fm.plan_scene(path, 1, BELIEF_FRAME, t), t)
            last_wp = wp
        tracks = r.get("tracks") or []
        pred = r.get("predicted_collision")
        if pred is not None and last_pred in ((), None):
            rec.write_proto("/log", fm.log_message(
                t, "WARNING", f"collision predicted with track #{pred.get('track_id')} in "
                f"{float(pred.get('time_s') or 0):.1f} s"), t)
        if (r.get("collisions") or 0) > collisions:
            collisions = r["collisions"]
            rec.write_proto("/log", fm.log_message(t, "ERROR", f"contact: collision {collisions}"),
                            t)
        if tracks != last_tracks or pred != last_pred:
            rows = [(tid, x, y, vx, vy, TRACK_RADIUS_M, True) for tid, x, y, vx, vy in tracks]
            rec.write_proto("/tracks", fm.tracks_scene(rows, BELIEF_FRAME, t), t)
            # the log holds no predictor state: the tracks' constant-velocity paths
            futures = fm.constant_velocity_futures(rows, step_s, horizon_s,
                                                   model="constant velocity (log)")
            rec.write_proto("/predictions",
                            fm.predictions_scene(futures, pred, BELIEF_FRAME, t), t)
            last_tracks, last_pred = tracks, pred
        cmd = r.get("cmd") or [0.0, 0.0]
        rec.write_json("/cmd", {"t_s": t, "v_m_s": cmd[0], "omega_rad_s": cmd[1],
                                "source": r.get("cmd_source"),
                                "speed_scale": r.get("speed_scale"),
                                "speed_limit_m_s": r.get("speed_limit_m_s")}, t)
        rec.write_json("/summary", {
            "t_s": t, "final": False, "collisions": r.get("collisions"),
            "speed_scale": r.get("speed_scale"), "goal_index": r.get("goal_index"),
            "tracks_confirmed": len(tracks),
            "predicted_collision_in_s": None if pred is None else pred.get("time_s")}, t)
    if summary is not None:
        t_end = t + FINAL_AFTER_S
        rec.write_json("/summary", {"t_s": t, "final": True, "summary": summary}, t_end)
        rec.write_proto("/log", fm.log_message(
            t_end, "INFO" if summary.get("success") else "WARNING",
            f"end: {summary.get('end_reason')}, reached_goal={summary.get('reached_goal')}, "
            f"collisions={summary.get('collisions')}, time_s={t:.2f}"), t_end)
