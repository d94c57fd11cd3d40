"""The sweep's results table: ``results.csv`` rows, per-group statistics, the text table.

One row per run: ``scenario, variant, seed, run_id, status, exit_code, error``,
then the experiment's override keys, then every scalar figure of the run's
``summary.json`` (nested mappings flattened with dots, e.g.
``avoidance_actions.wait``; lists are left out).

Statistics over the seeds of a group (runs with ``status == ok`` only; failed
runs are counted in ``n_failed``):

* rates (success, collision = at least one collision) with the Wilson score
  interval (Wilson 1927; Brown, Cai, DasGupta 2001, eq. 4)::

      centre = (p + z^2 / 2n) / (1 + z^2 / n)
      half   = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / 4n^2)

* means (time to goal over the runs that reached it, path length, minimum
  clearance, ...) with the Student-t interval ``mean +- t(0.975, n-1) s / sqrt(n)``.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from apfnav.errors import InputError

ID_COLUMNS = ("scenario", "variant", "seed", "run_id", "status", "exit_code", "error")
Z_95 = 1.959963984540054
"""Standard normal quantile for a two-sided 95 % interval."""
MEAN_FIGURES = ("time_to_goal_s", "path_length_m", "min_clearance_m", "min_separation_m",
                "discomfort_fraction")
"""Figures averaged per group (when the runs have them)."""


def flatten(summary: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Scalar figures of a summary, nested mappings joined with dots; lists dropped."""
    out: dict[str, Any] = {}
    for k, v in summary.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        elif v is None or isinstance(v, (bool, int, float, str)):
            out[key] = v
    return out


def _cell(value: Any) -> Any:
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return value


def to_rows(records: Iterable[dict[str, Any]], param_keys: Sequence[str]) -> list[dict[str, Any]]:
    """Records (see :func:`apfnav.sweep_run.record`) -> results rows."""
    rows = []
    for rec in records:
        row: dict[str, Any] = {k: rec[k] for k in ID_COLUMNS}
        for k in param_keys:
            row[k] = _cell(rec["params"].get(k))
        for k, v in flatten(rec["summary"]).items():
            row.setdefault(k, v)
        rows.append(row)
    return rows


def write_csv(rows: list[dict[str, Any]], path: str | Path) -> None:
    """Write rows to ``path`` (atomically); the header is the union of keys in order."""
    fields: dict[str, None] = dict.fromkeys(ID_COLUMNS)
    for r in rows:
        fields.update(dict.fromkeys(r))
    path = Path(path)
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(fields), restval="")
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(path)


def _parse(text: str) -> Any:
    if text == "":
        return None
    if text in ("True", "true"):
        return True
    if text in ("False", "false"):
        return False
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """Read ``results.csv`` (or a sweep directory holding one) into typed rows.

    Empty cells become ``None``; ``True``/``False``, integers and floats are parsed.

    Raises
    ------
    InputError: no such file, or not a sweep results table.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "results.csv"
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            rows = [{k: (v if k in ("run_id", "error", "scenario", "variant") else _parse(v))
                     for k, v in r.items()} for r in reader]
            header = reader.fieldnames or []
    except FileNotFoundError:
        raise InputError(f"{path}: no such results table (run 'apfnav sweep' first)") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{path}: cannot read results table: {exc}") from None
    missing = [c for c in ("scenario", "variant", "seed", "status") if c not in header]
    if missing:
        raise InputError(f"{path}: not a sweep results table (no column {missing[0]!r})")
    for r in rows:
        r["error"] = r.get("error") or ""
    return rows


def wilson_interval(k: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (``(nan, nan)`` if n = 0)."""
    if n <= 0:
        return math.nan, math.nan
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def mean_interval(values: Sequence[float]) -> tuple[float, float, float]:
    """``(mean, low, high)``: Student-t 95 % interval of the mean (nan bounds if n < 2)."""
    x = np.asarray([v for v in values if v is not None and not math.isnan(v)], float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    if x.size < 2:
        return m, math.nan, math.nan
    from scipy.stats import t

    half = float(t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    return m, m - half, m + half


def _time_to_goal(row: dict[str, Any]) -> float | None:
    v = row.get("time_to_goal_s")
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return float(v)
    if row.get("reached_goal") is True and isinstance(row.get("time_s"), (int, float)):
        return float(row["time_s"])
    return None


def _success(row: dict[str, Any]) -> bool:
    if row.get("success") is not None:
        return bool(row["success"])
    return bool(row.get("reached_goal")) and (row.get("collisions") or 0) == 0


def aggregate(rows: Sequence[dict[str, Any]], by: Sequence[str] = ("scenario", "variant")
              ) -> list[dict[str, Any]]:
    """Per-group statistics, groups in order of first appearance.

    Parameters
    ----------
    rows: results rows (:func:`read_results`).
    by: the grouping columns; ``("variant",)`` pools every scenario per variant.

    Returns
    -------
    One dict per group: the ``by`` columns, ``n`` (ok runs), ``n_failed``,
    ``success_rate``, ``success_ci`` (low, high), ``collision_rate``,
    ``collision_ci``, and for each of :data:`MEAN_FIGURES` present in the rows
    ``mean_<figure>`` and ``<figure>_ci`` (``mean_time_to_goal_s`` over the
    runs that reached the goal; ``nan`` where no run has the figure). Plus the
    plain aliases ``discomfort_fraction`` and ``min_separation_m`` (the means).
    """
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(k) for k in by), []).append(r)
    out = []
    for key, members in groups.items():
        ok = [r for r in members if r.get("status") == "ok"]
        n = len(ok)
        k_s = sum(_success(r) for r in ok)
        k_c = sum((r.get("collisions") or 0) > 0 for r in ok)
        g: dict[str, Any] = dict(zip(by, key, strict=True))
        g.update(n=n, n_failed=len(members) - n,
                 success_rate=k_s / n if n else math.nan, success_ci=wilson_interval(k_s, n),
                 collision_rate=k_c / n if n else math.nan,
                 collision_ci=wilson_interval(k_c, n))
        for fig in MEAN_FIGURES:
            if fig == "time_to_goal_s":
                vals = [_time_to_goal(r) for r in ok]
            else:
                vals = [r.get(fig) for r in ok]
            vals = [float(v) for v in vals
                    if isinstance(v, (int, float)) and not isinstance(v, bool)]
            m, lo, hi = mean_interval(vals)
            g[f"mean_{fig}"], g[f"{fig}_ci"] = m, (lo, hi)
        g["discomfort_fraction"] = g["mean_discomfort_fraction"]
        g["min_separation_m"] = g["mean_min_separation_m"]
        out.append(g)
    return out


def summarize(path: str | Path) -> dict[str, Any]:
    """Read a sweep's results: ``{"rows", "groups" (scenario x variant), "variants"}``."""
    rows = read_results(path)
    return {"rows": rows, "groups": aggregate(rows), "variants": aggregate(rows, ("variant",))}


def _fmt_rate(g: dict[str, Any], name: str) -> str:
    v, (lo, hi) = g[f"{name}_rate"], g[f"{name}_ci"]
    return "-" if math.isnan(v) else f"{v:.2f} [{lo:.2f}, {hi:.2f}]"


def _fmt_mean(g: dict[str, Any], fig: str, digits: int = 2) -> str:
    m, (lo, hi) = g[f"mean_{fig}"], g[f"{fig}_ci"]
    if math.isnan(m):
        return "-"
    if math.isnan(lo):
        return f"{m:.{digits}f}"
    return f"{m:.{digits}f} ±{(hi - lo) / 2:.{digits}f}"


def format_table(groups: Sequence[dict[str, Any]], by: Sequence[str] = ("scenario", "variant")
                 ) -> str:
    """A plain-text table of :func:`aggregate` groups (rates: Wilson 95 % interval;
    means: ± the half-width of the t 95 % interval)."""
    head = [*by, "n", "failed", "success", "collision", "time to goal s", "path m",
            "min clearance m"]
    body = [[*(str(g[k]) for k in by), str(g["n"]), str(g["n_failed"]),
             _fmt_rate(g, "success"), _fmt_rate(g, "collision"),
             _fmt_mean(g, "time_to_goal_s", 1), _fmt_mean(g, "path_length_m"),
             _fmt_mean(g, "min_clearance_m")] for g in groups]
    widths = [max(len(r[i]) for r in [head, *body]) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
             for r in [head, *body]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
