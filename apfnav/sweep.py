"""Sweeps: many sessions from one experiment file, resumable, tabulated and plotted.

The experiment file format is in :mod:`apfnav.sweep_spec`. Running one::

    DIR/runs/<run_id>/   summary.json, log.jsonl, session.png (or failure.json)
    DIR/results.csv      one row per finished run (:mod:`apfnav.sweep_results`)
    DIR/results.png      the main figures per scenario and variant

Runs already done in ``DIR`` (same run id: same scenario, variant, overrides
and seed) are skipped, so rerunning an interrupted or extended experiment only
runs what is missing. Backends: ``local`` (spawned worker processes,
:mod:`apfnav.sweep_local`) and ``ray`` (Ray tasks, :mod:`apfnav.sweep_ray`).
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from apfnav.sweep_results import aggregate, format_table, to_rows, write_csv
from apfnav.sweep_run import execute_run, load_done
from apfnav.sweep_spec import Experiment, Override, load_experiment

BACKENDS = ("local", "ray")


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    rows: results rows of every finished run, in experiment order.
    total: runs in the experiment.
    skipped: runs already done before this invocation.
    ran: runs finished in this invocation.
    failed: rows with ``status == 'failed'``.
    interrupted: stopped by Ctrl-C before every run finished.
    """

    rows: list[dict[str, Any]]
    total: int
    skipped: int
    ran: int
    failed: int
    interrupted: bool = False


def _sigterm_as_interrupt() -> Callable[[], None]:
    """Treat SIGTERM (a job scheduler stopping the sweep) like Ctrl-C while the runs go on;
    return the function that restores the previous handler."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    return lambda: signal.signal(signal.SIGTERM, previous)


def write_report(out_dir: str | Path, rows: list[dict[str, Any]]) -> str:
    """Write ``results.png`` for ``rows`` and return the grouped text table."""
    from apfnav.sweep_plot import plot_results

    groups = aggregate(rows)
    if groups:
        plot_results(groups, Path(out_dir) / "results.png")
    return format_table(groups)


def run_sweep(path: str | Path, out_dir: str | Path, workers: int = 1, *,
              backend: str = "local", ray_address: str | None = None,
              retry_failed: bool = False, progress: bool = True,
              task: Callable[..., dict[str, Any]] = execute_run,
              mcap: str | None = None) -> SweepResult:
    """Run every session of the experiment not yet done in ``out_dir``.

    Parameters
    ----------
    path: the experiment YAML.
    out_dir: the sweep directory (created).
    workers: parallel sessions (local backend: worker processes).
    backend: ``local`` or ``ray``.
    ray_address: Ray cluster address (``None``: ``RAY_ADDRESS`` or a local instance).
    retry_failed: rerun runs recorded as failed (default: keep their record).
    progress: a progress bar over runs on stderr.
    task: the per-run function (local backend only).
    mcap: ``failed`` or ``all``: each run writes ``session.mcap``, kept only when the run
        failed (``output.mcap: failed``) or always; the run ids stay the same.

    Raises
    ------
    InputError
        A bad experiment file or any run's config (before anything runs).
    KeyboardInterrupt
        After writing ``results.csv`` with the runs that finished.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    exp: Experiment = load_experiment(path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    done: dict[str, dict[str, Any]] = {}
    for spec in exp.runs:
        rec = load_done(spec, out)
        if rec is not None and not (retry_failed and rec["status"] == "failed"):
            done[spec.run_id] = rec
    todo = [s for s in exp.runs if s.run_id not in done]
    if mcap is not None:
        value = {"failed": "failed", "all": True}[mcap]
        todo = [replace(s, overrides=(*s.overrides, Override("output.mcap", value, "--mcap", 0)))
                for s in todo]
    skipped = len(done)
    from tqdm import tqdm

    bar = tqdm(total=len(exp.runs), initial=skipped, desc="sweep", unit="run",
               file=sys.stderr, disable=not progress, dynamic_ncols=True)
    n_failed = sum(r["status"] == "failed" for r in done.values())
    bar.set_postfix(failed=n_failed)
    interrupted = False
    restore = _sigterm_as_interrupt()
    if backend == "local":
        from apfnav.sweep_local import run_local
        records = run_local(todo, str(out), str(path), workers, task=task)
    else:
        from apfnav.sweep_ray import run_ray
        records = run_ray(todo, str(out), str(path), workers, address=ray_address)
    try:
        for rec in records:
            done[rec["run_id"]] = rec
            if rec["status"] == "failed":
                n_failed += 1
                bar.write(f"run {rec['run_id']} failed (exit {rec['exit_code']}): "
                          f"{rec['error']}", file=sys.stderr)
            bar.set_postfix(failed=n_failed)
            bar.update(1)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        records.close()
        bar.close()
        restore()
        # a run that finished on disk just as the sweep stopped counts as finished,
        # even if its record had not reached this loop yet
        for spec in todo:
            if spec.run_id not in done:
                rec = load_done(spec, out)
                if rec is not None and rec["status"] == "ok":
                    done[spec.run_id] = rec
        rows = to_rows([done[s.run_id] for s in exp.runs if s.run_id in done], exp.param_keys)
        write_csv(rows, out / "results.csv")
    result = SweepResult(rows, len(exp.runs), skipped, len(done) - skipped,
                         sum(r["status"] == "failed" for r in rows), interrupted)
    if interrupted:
        raise KeyboardInterrupt(result)
    return result
