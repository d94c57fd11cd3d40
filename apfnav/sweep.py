"""Sweeps: many sessions from one experiment file, and their results table.

An experiment file is YAML::

    base: demo.yaml                 # session config, relative to this file
    set:                            # overrides applied to every run (optional)
      session.timeout_s: 60
    grid:                           # Cartesian product of overrides
      session.seed: [0, 1, 2]
      avoidance.enabled: [true, false]

Each run writes its own ``DIR/run_NNN/`` (summary.json, log.jsonl, session.png);
the sweep writes ``DIR/results.json`` and ``DIR/results.csv``.
"""

from __future__ import annotations

import csv
import itertools
import json
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import yaml

from apfnav.errors import InputError

RESULT_KEYS = ("reached_goal", "collisions", "time_s", "path_length_m", "min_clearance_m",
               "replans", "predicted_collisions", "rtf", "end_reason")


@dataclass(frozen=True)
class SweepRun:
    index: int
    overrides: tuple[str, ...]
    params: dict[str, Any]


def _fmt(value: Any) -> str:
    return json.dumps(value) if not isinstance(value, str) else value


def load_experiment(path: Path) -> tuple[Path, list[SweepRun]]:
    """Read an experiment file -> (base config path, runs). Raises InputError."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such experiment file") from None
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: an experiment must be a mapping with 'base' and 'grid'")
    unknown = set(data) - {"base", "set", "grid"}
    if unknown:
        raise InputError(f"{path}: unknown key(s) {sorted(unknown)}; expected base, set, grid")
    if "base" not in data:
        raise InputError(f"{path}: base: missing (the session config to sweep)")
    base = (path.parent / str(data["base"])).resolve()
    fixed = data.get("set") or {}
    grid = data.get("grid") or {}
    if not isinstance(fixed, dict) or not isinstance(grid, dict):
        raise InputError(f"{path}: 'set' and 'grid' must be mappings of key.path: value")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise InputError(f"{path}: grid.{key}: must be a non-empty list of values")
    fixed_ov = tuple(f"{k}={_fmt(v)}" for k, v in fixed.items())
    keys = list(grid)
    runs = []
    for i, combo in enumerate(itertools.product(*(grid[k] for k in keys))):
        params = dict(zip(keys, combo, strict=True))
        ov = fixed_ov + tuple(f"{k}={_fmt(v)}" for k, v in params.items())
        runs.append(SweepRun(i, ov, params))
    return base, runs


def _run_one(base: Path, run: SweepRun, out_dir: Path) -> dict[str, Any]:
    from apfnav.config import load_config
    from apfnav.session import Session

    cfg = load_config(base, list(run.overrides))
    outcome = Session(cfg, out_dir / f"run_{run.index:03d}", progress=False).run()
    row = {"run": run.index, **run.params}
    row.update({k: outcome.summary.get(k) for k in RESULT_KEYS})
    row["success"] = outcome.success
    return row


def run_sweep(path: Path, out_dir: Path, workers: int = 1,
              on_result: Callable[[dict[str, Any]], None] | None = None
              ) -> list[dict[str, Any]]:
    """Run every session of the experiment; return the rows sorted by run index.

    All configs are validated before anything is simulated.
    """
    from apfnav.config import load_config

    base, runs = load_experiment(path)
    for run in runs:  # validate everything first: bad input loses nothing
        load_config(base, list(run.overrides))
    out_dir.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    if workers <= 1:
        for run in runs:
            rows.append(_run_one(base, run, out_dir))
            if on_result:
                on_result(rows[-1])
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as ex:
            futures = [ex.submit(_run_one, base, run, out_dir) for run in runs]
            for fut in futures:
                rows.append(fut.result())
                if on_result:
                    on_result(rows[-1])
    rows.sort(key=lambda r: r["run"])
    (out_dir / "results.json").write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
    with (out_dir / "results.csv").open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ["run"])
        writer.writeheader()
        writer.writerows(rows)
    return rows
