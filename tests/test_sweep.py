"""End-to-end sweeps on quick settings (Kinect off or 80x60, 2 s sessions): rows and
names, resuming, failures recorded (a run that raises, a killed worker), Ctrl-C,
``apfnav report``, and the Ray backend against the local one."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from apfnav.cli import main
from apfnav.sweep import run_sweep
from apfnav.sweep_results import read_results, summarize
from apfnav.sweep_run import execute_run

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
QUICK = ("set:\n  session.timeout_s: 2\n  robot.kinect.enabled: false\n"
         "  output.plot: false\n  nav.plan_budget_ms: 10000\n")
"""Quick and load-independent: no camera, 2 s of sim time, a plan budget no plan hits."""
WALL_CLOCK = ("wall_s", "rtf", "timing_ms.", "planner.mean_ms", "planner.max_ms")


def experiment(tmp_path: Path, body: str, name: str = "exp.yaml") -> Path:
    p = tmp_path / name
    p.write_text(f"bases: [{CONFIGS / 'crossing.yaml'}, {CONFIGS / 'u_trap.yaml'}]\n"
                 + QUICK + body)
    return p


def mtimes(out: Path) -> dict[str, float]:
    return {p.parent.name: p.stat().st_mtime_ns for p in out.glob("runs/*/summary.json")}


@pytest.mark.slow
def test_sweep_rows_resume_and_rerun_of_a_deleted_summary(tmp_path, capsys):
    exp = experiment(tmp_path, "variants:\n  full: {}\n  off: {avoidance.enabled: false}\n"
                     "seeds: 2\n")
    out = tmp_path / "sw"
    assert main(["sweep", str(exp), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    printed = capsys.readouterr().out
    rows = read_results(out)
    assert len(rows) == 8
    assert [(r["scenario"], r["variant"], r["seed"]) for r in rows] == [
        (s, v, seed) for s in ("crossing", "u_trap") for v in ("full", "off") for seed in (0, 1)]
    for r in rows:
        assert r["status"] == "ok" and r["error"] == ""
        assert r["exit_code"] == 1 and r["end_reason"] == "timeout"  # 2 s: honest failures
        assert r["time_s"] == pytest.approx(2.0, abs=0.05)
        assert r["session.timeout_s"] == 2 and r["robot.kinect.enabled"] is False
        assert r["avoidance.enabled"] is (False if r["variant"] == "off" else None)
        assert (out / "runs" / r["run_id"] / "summary.json").exists()
    # every scalar summary figure, nested ones flattened
    assert {"collisions", "path_length_m", "min_clearance_m", "planner.plans",
            "tracking.kinect_frames", "replans"} <= set(rows[0])
    assert "crossing  off" in printed and (out / "results.png").stat().st_size > 0

    before = mtimes(out)
    res = run_sweep(exp, out, workers=2, progress=False)
    assert (res.skipped, res.ran) == (8, 0)
    assert mtimes(out) == before

    victim = rows[5]["run_id"]
    (out / "runs" / victim / "summary.json").unlink()
    res = run_sweep(exp, out, workers=2, progress=False)
    assert (res.skipped, res.ran) == (7, 1)
    after = mtimes(out)
    assert after[victim] != before[victim]
    assert {k: v for k, v in after.items() if k != victim} == {
        k: v for k, v in before.items() if k != victim}
    again = read_results(out)
    assert [r["run_id"] for r in again] == [r["run_id"] for r in rows]
    assert again[5]["path_length_m"] == pytest.approx(rows[5]["path_length_m"])

    # apfnav report regenerates table and plot from results.csv alone
    (out / "results.png").unlink()
    assert main(["report", str(out)]) == 0
    assert capsys.readouterr().out.splitlines()[:6] == printed.splitlines()[:6]
    assert (out / "results.png").exists()
    s = summarize(out)
    assert len(s["groups"]) == 4 and [g["variant"] for g in s["variants"]] == ["full", "off"]
    assert s["variants"][0]["n"] == 4 and s["variants"][0]["success_rate"] == 0.0


def kill_seed_one(spec, out_dir, exp_file):
    """Worker task for the test: the run with seed 1 kills its own worker process."""
    if spec.seed == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return execute_run(spec, out_dir, exp_file)


@pytest.mark.slow
def test_raising_run_and_killed_worker_are_recorded_and_the_rest_goes_on(tmp_path):
    exp = tmp_path / "exp.yaml"
    exp.write_text(f"base: {CONFIGS / 'u_trap.yaml'}\n" + QUICK +
                   "variants:\n  sim: {}\n"
                   "  serial: {driver.kind: serial, driver.serial.port: /nonexistent/ttyX}\n"
                   "grid:\n  session.seed: [0, 1, 2]\n")
    out = tmp_path / "sw"
    res = run_sweep(exp, out, workers=1, progress=False, task=kill_seed_one)
    rows = {(r["variant"], r["session.seed"]): r for r in res.rows}
    assert len(rows) == 6 and res.failed == 4
    for seed in (0, 2):  # the runs after each failure still ran, on the one worker
        assert rows[("sim", seed)]["status"] == "ok"
        assert rows[("sim", seed)]["seed"] == seed
        serial = rows[("serial", seed)]
        assert serial["status"] == "failed" and serial["exit_code"] == 2
        assert "/nonexistent/ttyX" in serial["error"]
        assert "Traceback" in (out / "runs" / serial["run_id"] / "traceback.txt").read_text()
    for variant in ("sim", "serial"):
        killed = rows[(variant, 1)]
        assert killed["status"] == "failed"
        assert killed["exit_code"] == -signal.SIGKILL
        assert "SIGKILL" in killed["error"]
    with (out / "results.csv").open() as fh:
        assert sum(1 for _ in csv.DictReader(fh)) == 6
    # failed runs are kept on a rerun, retried on request
    assert run_sweep(exp, out, progress=False).ran == 0
    res = run_sweep(exp, out, progress=False, retry_failed=True)
    assert res.ran == 4
    assert {(r["variant"], r["status"]) for r in res.rows if r["session.seed"] == 1} == {
        ("sim", "ok"), ("serial", "failed")}


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_keeps_finished_runs_and_the_next_invocation_resumes(tmp_path, sig):
    """Ctrl-C (SIGINT to the foreground process group), or a scheduler's SIGTERM to it."""
    exp = experiment(tmp_path, "seeds: 3\n")
    out = tmp_path / "sw"
    cmd = [sys.executable, "-m", "apfnav", "sweep", str(exp), "--out", str(out),
           "--workers", "1", "--quiet"]
    # SIGINT back to its default in the child: a shell starts background jobs (e.g. a
    # backgrounded pytest) with SIGINT ignored, and a child would inherit that
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 300
        while not list(out.glob("runs/*/summary.json")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no run finished"
            time.sleep(0.2)
        os.killpg(proc.pid, sig)  # Ctrl-C sends SIGINT to the whole foreground group
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "resume" in err
    assert "leaked" not in err  # no semaphore left behind by the killed workers
    kept = read_results(out)
    assert 1 <= len(kept) < 6
    assert all(r["status"] == "ok" for r in kept)  # the runs cut short are not "failed"
    before = mtimes(out)
    res = run_sweep(exp, out, workers=1, progress=False)
    assert res.skipped == len(before) and res.ran == 6 - len(before)
    assert len(res.rows) == 6
    assert {k: v for k, v in mtimes(out).items() if k in before} == before


def comparable(rows):
    return [{k: v for k, v in r.items() if not k.startswith(WALL_CLOCK)} for r in rows]


@pytest.mark.slow
def test_ray_backend_gives_the_local_results(tmp_path):
    pytest.importorskip("ray", reason="ray is not installed (pip install 'apfnav[ray]')")
    exp = experiment(tmp_path, "variants:\n  full: {}\n  off: {avoidance.enabled: false}\n"
                     "seeds: [4]\n")
    local = run_sweep(exp, tmp_path / "local", workers=2, progress=False)
    ray_res = run_sweep(exp, tmp_path / "ray", workers=2, backend="ray", progress=False)
    import ray

    assert not ray.is_initialized()  # the sweep shut down the instance it started
    assert local.ran == ray_res.ran == 4 and ray_res.failed == 0
    assert comparable(read_results(tmp_path / "ray")) == comparable(
        read_results(tmp_path / "local"))
