"""session.mcap from real sessions (reduced Kinect 160x120, short timeouts), read back
with the mcap reader: channels and schemas, counts, the map cell for cell, poses
equal to the log's, a valid file after Ctrl-C, failed-only recordings, conversion."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from apfnav.cli import main
from apfnav.config import load_config
from apfnav.errors import InputError
from apfnav.recording import messages as fm
from apfnav.recording import reader
from apfnav.recording.convert import convert_log
from apfnav.session import Session

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"
SMALL = ["robot.kinect.width=160", "robot.kinect.height=120", "output.plot=false"]
SCHEMAS = {"/map": "foxglove.Grid", "/costmap": "foxglove.Grid",
           "/tf": "foxglove.FrameTransforms", "/pose/true": "foxglove.PoseInFrame",
           "/pose/odom": "foxglove.PoseInFrame", "/camera/points": "foxglove.PointCloud",
           "/plan": "foxglove.SceneUpdate", "/midpoints": "foxglove.SceneUpdate",
           "/tracks": "foxglove.SceneUpdate", "/predictions": "foxglove.SceneUpdate",
           "/movers/true": "foxglove.SceneUpdate", "/log": "foxglove.Log", "/cmd": "apfnav.cmd",
           "/summary": "apfnav.summary"}

SHORT = ("world: {size_m: [3.0, 2.0], resolution_m: 0.05, enclose: true}\n"
         "session: {start: {xy_m: [0.6, 1.0], yaw_rad: 0.0}, goal_xy_m: [1.6, 1.0],"
         " timeout_s: 20}\n"
         "robot: {kinect: {width: 160, height: 120}}\n"
         "output: {plot: false}\n")


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    """6 s of the demo (a timeout: a failed run, so ``mcap: failed`` keeps its file),
    every Kinect frame's points recorded."""
    out = tmp_path_factory.mktemp("demo")
    cfg = load_config(DEMO, [*SMALL, "session.timeout_s=6", "output.mcap=failed",
                             "output.mcap_points_rate_hz=1000", "output.mcap_points_max=500"])
    outcome = Session(cfg, out, progress=False).run()
    log = [json.loads(x) for x in (out / "log.jsonl").read_text().splitlines()]
    return cfg, out, outcome.summary, log, reader.read_topics(out / "session.mcap")


CROSSING = ROOT / "configs" / "encounters" / "cross_diagonal_front.yaml"


@pytest.fixture(scope="module")
def crossing_run(tmp_path_factory):
    """7 s of a diagonal crossing (seed 0): the walker is a moving track from about 3 s,
    recorded; and the same run without a recording."""
    runs = {}
    for mcap in ("true", "false"):
        out = tmp_path_factory.mktemp(f"crossing_{mcap}")
        cfg = load_config(CROSSING, [*SMALL, "session.timeout_s=7", f"output.mcap={mcap}"])
        Session(cfg, out, progress=False).run()
        runs[mcap] = out
    return runs


@pytest.mark.slow
def test_predictions_draw_the_sessions_markov_forecast(crossing_run):
    """``/predictions`` holds the session predictor's forecast of each moving track (the
    Markov chain: occupancy cubes of its 0.25 m cells at 1..4 s ahead, opacity by
    probability, and its mean path), for tracks ``/tracks`` holds at that frame, and
    drawing it changed nothing the robot did: the log equals the unrecorded run's."""
    rec, plain = crossing_run["true"], crossing_run["false"]
    assert (rec / "log.jsonl").read_text() == (plain / "log.jsonl").read_text()
    assert not (plain / "session.mcap").exists()
    msgs = reader.read_topics(rec / "session.mcap", ["/tracks", "/predictions"])
    tracks_at = {fm.time_ns(t): {e.id.split("/")[1] for e in sc.entities}
                 for t, sc in msgs["/tracks"]}
    frames_with = 0
    for t, sc in msgs["/predictions"]:
        ents = [e for e in sc.entities if e.id.startswith("prediction/")]
        frames_with += bool(ents)
        for e in ents:
            meta = {m.key: m.value for m in e.metadata}
            assert meta["model"] == "markov" and meta["horizon_s"] == "4"
            assert e.id.split("/")[1] in tracks_at[fm.time_ns(t)]
            assert len(e.cubes) == int(meta["cells"]) > 0
            assert all(c.size.x == pytest.approx(0.95 * 0.25) for c in e.cubes)
            assert {round(c.pose.position.z, 6) for c in e.cubes} <= {0.01, 0.02, 0.03, 0.04}
            assert max(c.color.a for c in e.cubes) == pytest.approx(0.65)
            assert len(e.lines[0].points) == 17           # the mean, every 0.25 s to 4 s
            assert e.texts[0].text.endswith("markov +4.0 s")
    assert frames_with >= 30


@pytest.mark.slow
def test_channels_and_schemas(demo_run):
    _, out, s, _, _ = demo_run
    assert s["end_reason"] == "timeout" and not s["success"]
    ch = reader.channels(out / "session.mcap")
    assert {t: c.schema_name for t, c in ch.items()} == SCHEMAS
    assert all(c.message_encoding == ("json" if t in ("/cmd", "/summary") else "protobuf")
               for t, c in ch.items())


@pytest.mark.slow
def test_message_counts_match_ticks_and_frames(demo_run):
    _, out, s, log, msgs = demo_run
    counts = reader.message_counts(out / "session.mcap")
    ticks, frames = len(log), s["tracking"]["kinect_frames"]
    assert ticks == s["ticks"] and frames > 0
    for topic in ("/tf", "/pose/true", "/pose/odom", "/cmd", "/movers/true"):
        assert counts[topic] == ticks, topic
    assert counts["/summary"] == ticks + 1           # + the final summary
    assert counts["/tracks"] == frames
    # /predictions on frames, at most output.mcap_predictions_rate_hz (10 Hz)
    want, last = [], -math.inf
    for t, _ in msgs["/tracks"]:
        if t - last >= 0.1 - 1e-9:
            want.append(fm.time_ns(t))
            last = t
    assert [fm.time_ns(t) for t, _ in msgs["/predictions"]] == want
    assert counts["/camera/points"] == frames        # rate 1000 Hz: every frame
    assert counts["/map"] == 1 and 1 <= counts["/costmap"] <= 1 + s["time_s"] * 1.0
    assert all(len(fm.point_cloud_xyz(m)) <= 500 for _, m in msgs["/camera/points"])
    final = msgs["/summary"][-1][1]
    assert final["final"] is True and final["summary"]["end_reason"] == "timeout"
    assert final["summary"]["ticks"] == ticks
    # stamped after every tick's running figures: time order cannot put it elsewhere
    times = [t for t, _ in msgs["/summary"]]
    assert times[-1] > max(times[:-1])
    logs = [m for _, m in msgs["/log"]]
    assert logs[0].message.startswith("plan 1: ") and logs[-1].message.startswith("end: timeout")


@pytest.mark.slow
def test_map_grid_equals_the_occupancy_cell_for_cell(demo_run):
    cfg, _, _, _, msgs = demo_run
    grid = cfg.static_grid()
    (t, msg), = msgs["/map"]
    assert msg.frame_id == "map" and msg.column_count == grid.cols
    assert msg.cell_size.x == msg.cell_size.y == grid.resolution_m
    assert (msg.pose.position.x, msg.pose.position.y) == grid.origin_m
    values = fm.grid_values(msg)
    assert values.shape == grid.occupied.shape
    assert np.array_equal(values == fm.MAP_OCCUPIED, grid.occupied)
    assert np.array_equal(values == fm.MAP_FREE, ~grid.occupied)
    # the costmap starts from the known map (knowledge: known), plus what the first
    # frame marked
    first_costmap = fm.grid_values(msgs["/costmap"][0][1])
    assert (first_costmap[grid.occupied] == fm.MAP_OCCUPIED).all()


@pytest.mark.slow
def test_poses_and_transforms_at_a_time_equal_the_log(demo_run):
    _, _, _, log, msgs = demo_run
    true_by_t = {fm.time_ns(t): m for t, m in msgs["/pose/true"]}
    odom_by_t = {fm.time_ns(t): m for t, m in msgs["/pose/odom"]}
    tf_by_t = {fm.time_ns(t): m for t, m in msgs["/tf"]}
    for rec in (log[0], log[len(log) // 3], log[-1]):
        ns = fm.time_ns(rec["t"])
        for m, key in ((true_by_t[ns], "pose_true"), (odom_by_t[ns], "pose_odom")):
            x, y, yaw = rec[key]
            assert fm.time_ns(m.timestamp.seconds + m.timestamp.nanos * 1e-9) == ns
            assert (m.pose.position.x, m.pose.position.y) == (x, y)
            assert fm.quaternion_yaw(m.pose.orientation) == pytest.approx(yaw, abs=1e-12)
        tf = {(f.parent_frame_id, f.child_frame_id): f for f in tf_by_t[ns].transforms}
        assert set(tf) == {("map", "odom"), ("odom", "base_link"), ("base_link", "camera")}
        ob = tf["odom", "base_link"]
        assert (ob.translation.x, ob.translation.y) == tuple(rec["pose_odom"][:2])
        # the camera looks forward: its optical z axis is the base's +x
        q = tf["base_link", "camera"].rotation
        assert 1 - 2 * (q.x * q.x + q.y * q.y) == pytest.approx(0.0, abs=1e-9)  # R[2, 2]
        assert 2 * (q.x * q.z + q.y * q.w) == pytest.approx(1.0, abs=1e-9)       # R[0, 2]


@pytest.mark.slow
def test_tracks_and_predictions_carry_ids_and_text(demo_run):
    _, _, _, log, msgs = demo_run
    # the log's confirmed tracks at the last frame appear as entities with their ids
    t_last, scene = msgs["/tracks"][-1]
    rec = next(r for r in reversed(log) if fm.time_ns(r["t"]) == fm.time_ns(t_last))
    ids = {e.id for e in scene.entities}
    assert {f"track/{tid}" for tid, *_ in rec["tracks"]} <= ids
    for e in scene.entities:
        assert e.texts and e.texts[0].text.startswith(f"#{e.id.split('/')[1]} ")
    assert scene.deletions[0].type == scene.deletions[0].Type.ALL


@pytest.mark.slow
def test_a_localized_run_records_the_localized_pose_and_the_map_to_odom_correction(tmp_path):
    """With ``localization.kind: amcl``: ``/pose/localized`` every tick, equal to the log's
    ``pose_loc``; ``/pose/odom`` the log's odometry; and on ``/tf`` the ``map -> odom``
    correction composed with ``odom -> base_link`` gives the localized pose."""
    yaml = tmp_path / "short.yaml"
    yaml.write_text(SHORT.replace("timeout_s: 20", "timeout_s: 3"))
    cfg = load_config(yaml, ["localization.kind=amcl", "output.mcap=true"])
    out = tmp_path / "amcl"
    Session(cfg, out, progress=False).run()
    log = [json.loads(x) for x in (out / "log.jsonl").read_text().splitlines()]
    msgs = reader.read_topics(out / "session.mcap", ["/pose/localized", "/pose/odom", "/tf"])
    assert len(msgs["/pose/localized"]) == len(msgs["/tf"]) == len(log)
    for k in (0, len(log) // 2, len(log) - 1):
        rec = log[k]
        (_, loc), (_, odom), (_, tf) = (msgs[c][k] for c in ("/pose/localized", "/pose/odom",
                                                             "/tf"))
        assert loc.frame_id == "map" and odom.frame_id == "odom"
        assert (loc.pose.position.x, loc.pose.position.y) == tuple(rec["pose_loc"][:2])
        assert (odom.pose.position.x, odom.pose.position.y) == tuple(rec["pose_odom"][:2])
        f = {(t.parent_frame_id, t.child_frame_id): t for t in tf.transforms}
        mo, ob = f["map", "odom"], f["odom", "base_link"]
        a = fm.quaternion_yaw(mo.rotation)
        x = mo.translation.x + math.cos(a) * ob.translation.x - math.sin(a) * ob.translation.y
        y = mo.translation.y + math.sin(a) * ob.translation.x + math.cos(a) * ob.translation.y
        yaw = a + fm.quaternion_yaw(ob.rotation)
        assert (x, y) == pytest.approx(tuple(rec["pose_loc"][:2]), abs=1e-9)
        assert math.remainder(yaw - rec["pose_loc"][2], 2 * math.pi) == pytest.approx(0, abs=1e-9)


@pytest.mark.slow
def test_recording_of_a_successful_run_is_dropped_with_mcap_failed(tmp_path):
    yaml = tmp_path / "short.yaml"
    yaml.write_text(SHORT.replace("plot: false", "plot: false, mcap: failed"))
    out = tmp_path / "ok"
    assert main(["run", str(yaml), "--out", str(out), "--quiet"]) == 0
    assert json.loads((out / "summary.json").read_text())["success"] is True
    assert not (out / "session.mcap").exists()
    # --mcap records whatever the outcome
    out2 = tmp_path / "ok2"
    assert main(["run", str(yaml), "--out", str(out2), "--quiet", "--mcap"]) == 0
    counts = reader.message_counts(out2 / "session.mcap")
    assert counts["/tf"] == len((out2 / "log.jsonl").read_text().splitlines())


@pytest.mark.slow
def test_sweep_records_failed_runs_only(tmp_path):
    (tmp_path / "short.yaml").write_text(SHORT)
    exp = tmp_path / "exp.yaml"
    exp.write_text("base: short.yaml\n"
                   "variants: {ok: {}, late: {session.timeout_s: 1.0}}\n"
                   "seeds: [0]\n")
    out = tmp_path / "sweep"
    assert main(["sweep", str(exp), "--out", str(out), "--quiet", "--mcap", "failed"]) == 0
    runs = {d.name.split("__")[1]: d for d in (out / "runs").iterdir()}
    assert json.loads((runs["ok"] / "summary.json").read_text())["success"] is True
    assert not (runs["ok"] / "session.mcap").exists()
    assert json.loads((runs["late"] / "summary.json").read_text())["end_reason"] == "timeout"
    counts = reader.message_counts(runs["late"] / "session.mcap")
    assert counts["/tf"] == len((runs["late"] / "log.jsonl").read_text().splitlines())
    header = (out / "results.csv").read_text().splitlines()[0]
    assert "output.mcap" not in header   # not a parameter of the experiment


@pytest.mark.slow
def test_recording_is_valid_after_ctrl_c(tmp_path):
    out = tmp_path / "int"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "apfnav", "run", str(DEMO), "--out", str(out), "--quiet",
         "--mcap", *[a for kv in SMALL for a in ("--set", kv)],
         "--set", "session.timeout_s=600"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=tmp_path)
    log = out / "log.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not log.exists() or log.stat().st_size < 20000):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err.decode()
    lines = log.read_text().splitlines()
    counts = reader.message_counts(out / "session.mcap")   # has its summary section
    assert counts["/tf"] == counts["/pose/odom"] == len(lines)
    final = reader.read_topics(out / "session.mcap", ["/summary"])["/summary"][-1][1]
    assert final["summary"]["interrupted"] is True
    assert final["summary"]["end_reason"] == "interrupted"


@pytest.mark.slow
def test_convert_log_to_mcap(demo_run, tmp_path, capsys):
    cfg, out, s, log, _ = demo_run
    run = tmp_path / "run"
    run.mkdir()
    for name in ("log.jsonl", "summary.json"):
        shutil.copy(out / name, run / name)
    with open(run / "log.jsonl", "a") as fh:
        fh.write('{"t": 6.1, "pose_tr')             # torn last line: skipped
    assert main(["convert", str(run), "--to", "mcap", "--config", str(DEMO),
                 *[a for kv in SMALL for a in ("--set", kv)]]) == 0
    path = run / "session.mcap"
    counts = reader.message_counts(path)
    assert counts["/tf"] == counts["/pose/true"] == counts["/cmd"] == len(log)
    assert counts["/summary"] == len(log) + 1
    assert not {"/costmap", "/camera/points", "/midpoints"} & set(counts)
    ends = [m.message for _, m in reader.read_topics(path, ["/log"])["/log"]]
    assert ends[-1].startswith("end: timeout")
    msgs = reader.read_topics(path, ["/map", "/pose/true", "/tracks"])
    assert np.array_equal(fm.grid_values(msgs["/map"][0][1]) == 100, cfg.static_grid().occupied)
    k = len(log) // 2
    t, m = msgs["/pose/true"][k]
    assert fm.time_ns(t) == fm.time_ns(log[k]["t"])
    assert (m.pose.position.x, m.pose.position.y) == tuple(log[k]["pose_true"][:2])
    assert math.isclose(fm.quaternion_yaw(m.pose.orientation), log[k]["pose_true"][2],
                        abs_tol=1e-12)
    # an existing recording is not replaced without --force; a corrupt line is bad input
    assert main(["convert", str(run)]) == 2
    assert "already exists" in capsys.readouterr().err
    lines = (run / "log.jsonl").read_text().splitlines()
    (run / "log.jsonl").write_text("\n".join([lines[0], "{oops", *lines[1:3]]) + "\n")
    assert main(["convert", str(run), "--force"]) == 2
    assert "log.jsonl:2" in capsys.readouterr().err
    with pytest.raises(InputError, match="no such log"):
        convert_log(tmp_path, tmp_path / "x.mcap")


@pytest.mark.slow
def test_foxglove_layout_shows_what_the_recording_holds(demo_run):
    """docs/foxglove_layout.json: every topic and plotted field is in a live recording."""
    _, _, _, _, msgs = demo_run
    layout = json.loads((ROOT / "docs" / "foxglove_layout.json").read_text())
    panels = layout["configById"]
    optional = {"/lidar/points", "/pose/localized"}   # with a lidar, with a localizer
    shown = set(panels["3D!apfnav"]["topics"])
    assert shown - optional <= set(msgs) and "/map" in shown and "/tracks" in shown
    for pid in ("Plot!speed", "Plot!clearance"):
        for path in panels[pid]["paths"]:
            topic, field = path["value"].split(".")
            assert field in msgs[topic][0][1], path["value"]
    assert panels["Log!events"]["topicToRender"] in msgs
    assert panels["RawMessages!summary"]["topicPath"] in msgs

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    # every 3D topic has a schema the 3D panel draws; it follows a frame /tf has
    ch = reader.channels(demo_run[1] / "session.mcap")
    drawable = {"foxglove.Grid", "foxglove.PointCloud", "foxglove.SceneUpdate",
                "foxglove.PoseInFrame"}
    assert {ch[t].schema_name for t in shown - optional} <= drawable
    frames = {f.child_frame_id for f in msgs["/tf"][0][1].transforms}
    assert panels["3D!apfnav"]["followTf"] in frames


def test_foxglove_layout_panels_and_topics_are_the_recorders():
    """Without a session: the layout's panels are Foxglove / Lichtblick panel types, each
    panel of the tree is configured, and every topic it names is a channel the recorder
    writes (the always-present TOPICS, the lidar's and the localized pose)."""
    from apfnav.recording.session import POINT_TOPICS, TOPICS

    layout = json.loads((ROOT / "docs" / "foxglove_layout.json").read_text())
    panels = layout["configById"]
    assert {pid.split("!")[0] for pid in panels} == {"3D", "Plot", "Log", "RawMessages"}
    written = set(TOPICS) | set(POINT_TOPICS.values()) | {"/pose/localized"}
    named = set(panels["3D!apfnav"]["topics"])
    named |= {p["value"].split(".")[0] for pid in ("Plot!speed", "Plot!clearance")
              for p in panels[pid]["paths"]}
    named |= {panels["Log!events"]["topicToRender"], panels["RawMessages!summary"]["topicPath"]}
    assert named <= written
    assert {"/map", "/costmap", "/camera/points", "/plan", "/midpoints", "/tracks",
            "/predictions", "/pose/true", "/pose/odom"} <= named
    assert panels["3D!apfnav"]["followTf"] == "base_link"
