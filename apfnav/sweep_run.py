"""One sweep run in its worker, and the run records on disk.

Each run owns ``DIR/runs/<run_id>/``: the session writes ``summary.json``,
``log.jsonl`` and ``session.png`` there; a run that raised or whose worker died
gets ``failure.json`` (``status``, ``exit_code``, ``error``) and, when it raised,
``traceback.txt``. A run is *done* when its directory holds a complete
``summary.json`` of a session that was not interrupted, or a ``failure.json``.
"""

from __future__ import annotations

import json
import traceback
from pathlib import Path
from typing import Any

from apfnav import errors
from apfnav.outputs import to_jsonable, write_json
from apfnav.sweep_spec import RunSpec, build_config

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = errors.EXIT_OK, errors.EXIT_FAILED, errors.EXIT_BAD_INPUT
EXIT_INTERNAL = errors.EXIT_INTERNAL
"""Exit status recorded for a run that raised an unexpected exception (a bug)."""


def _bad_input_types() -> tuple[type[BaseException], ...]:
    return errors.input_error_types()


def run_dir(out_dir: str | Path, run_id: str) -> Path:
    """``DIR/runs/<run_id>``."""
    return Path(out_dir) / "runs" / run_id


def record(spec: RunSpec, status: str, exit_code: int, error: str,
           summary: dict[str, Any] | None) -> dict[str, Any]:
    """The plain record of one run (what a task returns and results.csv is built from)."""
    return {"run_id": spec.run_id, "scenario": spec.scenario, "variant": spec.variant,
            "seed": spec.seed, "status": status, "exit_code": exit_code, "error": error,
            "params": spec.params, "summary": summary or {}}


def failed(spec: RunSpec, out_dir: str | Path, exit_code: int, error: str,
           tb: str | None = None) -> dict[str, Any]:
    """Record a failed run: write ``failure.json`` (and ``traceback.txt``); return its record."""
    d = run_dir(out_dir, spec.run_id)
    d.mkdir(parents=True, exist_ok=True)
    if tb:
        (d / "traceback.txt").write_text(tb, encoding="utf-8")
    write_json(d / "failure.json", {"run_id": spec.run_id, "status": "failed",
                                    "exit_code": exit_code, "error": error})
    return record(spec, "failed", exit_code, error, None)


def execute_run(spec: RunSpec, out_dir: str, exp_file: str = "<experiment>") -> dict[str, Any]:
    """Run one session into ``DIR/runs/<run_id>/`` and return its record.

    Builds the config and its own PyBullet client inside this process (the
    session disconnects it at the end). Never raises for a failing run: an
    exception becomes a ``failed`` record with ``exit_code`` 2 (bad input) or
    :data:`EXIT_INTERNAL`, and its traceback goes to ``traceback.txt``.
    """
    from apfnav.session import Session

    d = run_dir(out_dir, spec.run_id)
    d.mkdir(parents=True, exist_ok=True)
    for stale in ("failure.json", "traceback.txt"):
        (d / stale).unlink(missing_ok=True)
    try:
        cfg = build_config(spec.base, spec.overrides, exp_file)
        outcome = Session(cfg, d, progress=False).run()
    except Exception as exc:  # noqa: BLE001 - recorded as a failed run, never dropped
        code = EXIT_BAD_INPUT if isinstance(exc, _bad_input_types()) else EXIT_INTERNAL
        return failed(spec, out_dir, code, f"{type(exc).__name__}: {exc}",
                      traceback.format_exc())
    # plain JSON types, exactly as summary.json holds them (a resumed run reads that file)
    summary = json.loads(json.dumps(to_jsonable(outcome.summary)))
    summary.setdefault("success", outcome.success)
    if not (d / "summary.json").exists():  # the session writes it; make sure
        write_json(d / "summary.json", summary)
    return record(spec, "ok", EXIT_OK if outcome.success else EXIT_FAILED, "", summary)


def load_done(spec: RunSpec, out_dir: str | Path) -> dict[str, Any] | None:
    """The record of a finished run from its directory, or ``None`` if it must (re)run.

    A ``summary.json`` that is missing, unreadable or from an interrupted
    session means not done.
    """
    d = run_dir(out_dir, spec.run_id)
    try:
        summary = json.loads((d / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        summary = None
    if isinstance(summary, dict) and not summary.get("interrupted", False):
        success = bool(summary.get("success", summary.get("reached_goal")
                                   and summary.get("collisions") == 0))
        summary.setdefault("success", success)
        return record(spec, "ok", EXIT_OK if success else EXIT_FAILED, "", summary)
    try:
        fail = json.loads((d / "failure.json").read_text(encoding="utf-8"))
        return record(spec, "failed", int(fail["exit_code"]), str(fail["error"]), None)
    except (OSError, ValueError, KeyError, TypeError):
        return None


def write_returned(rec: dict[str, Any], out_dir: str | Path) -> None:
    """Write a record returned by a remote task where the driver can read it
    (``summary.json`` or ``failure.json``), unless the task already did (shared disk)."""
    d = run_dir(out_dir, rec["run_id"])
    d.mkdir(parents=True, exist_ok=True)
    if rec["status"] == "ok" and not (d / "summary.json").exists():
        write_json(d / "summary.json", rec["summary"])
    if rec["status"] == "failed" and not (d / "failure.json").exists():
        write_json(d / "failure.json", {"run_id": rec["run_id"], "status": "failed",
                                        "exit_code": rec["exit_code"], "error": rec["error"]})
