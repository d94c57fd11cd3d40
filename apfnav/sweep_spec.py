"""Experiment files: loading, validation and expansion into runs.

An experiment file is YAML (paths relative to the experiment file)::

    bases: [../encounters/crossing.yaml, ../u_trap.yaml]   # or  base: one.yaml
    variants:                        # named override sets (default: {default: {}})
      full: {}
      cv: {tracking.prediction.model: cv}
      off: {avoidance.enabled: false}
    set: {robot.kinect.width: 320}   # applied to every run
    grid: {nav.g: [1, 2]}            # Cartesian product (optional)
    seeds: 20                        # 0..19, or a list [0, 3, 7]; sets session.seed

Runs are the product scenario x variant x grid point x seed, in that order.
Every distinct configuration is validated (once per scenario, variant and grid
point; the seed only sets ``session.seed``) before anything is simulated; a
problem is reported as ``EXPERIMENT:LINE: grid.nav.g=-1: nav.g: message`` naming
the experiment entry that caused it.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from apfnav.config_yaml import (
    Loc,
    SourceMap,
    apply_override,
    did_you_mean,
    load_yaml_with_lines,
)
from apfnav.errors import InputError

TOP_KEYS = ("name", "description", "base", "bases", "variants", "set", "grid", "seeds")
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class Override:
    """One ``key.path: value`` from the experiment file.

    Attributes
    ----------
    key: dotted config path (``nav.g``).
    value: the YAML value.
    origin: the experiment entry it came from (``set``, ``variants.cv``, ``grid``, ``seeds``).
    line: its 1-based line in the experiment file (0: not from a line).
    """

    key: str
    value: Any
    origin: str
    line: int


@dataclass(frozen=True)
class RunSpec:
    """One session of a sweep (picklable: it crosses to worker processes).

    Attributes
    ----------
    run_id: stable id, see :func:`run_id`.
    scenario: the base config's file stem.
    variant: the variant name.
    base: absolute path of the base session config.
    overrides: set, then variant, then grid point, then ``session.seed``.
    seed: ``session.seed`` of the run.
    """

    run_id: str
    scenario: str
    variant: str
    base: str
    overrides: tuple[Override, ...]
    seed: int

    @property
    def params(self) -> dict[str, Any]:
        """Override key -> value (without ``session.seed``, which is the ``seed`` column)."""
        return {o.key: o.value for o in self.overrides if o.origin != "seeds"}


@dataclass(frozen=True)
class Experiment:
    """A loaded experiment: its file and its runs in order."""

    path: Path
    runs: tuple[RunSpec, ...]

    @property
    def param_keys(self) -> list[str]:
        """Every override key, in order of first appearance."""
        keys: dict[str, None] = {}
        for r in self.runs:
            keys.update(dict.fromkeys(r.params))
        return list(keys)


def run_id(scenario: str, variant: str, overrides: dict[str, Any], seed: int) -> str:
    """Stable run id: ``SCENARIO__VARIANT__sSEED__HASH``.

    ``HASH`` is the first 10 hex digits of SHA-1 over the canonical JSON of the
    scenario, variant, overrides (sorted by key) and seed, so the same run in a
    rerun of the same experiment gets the same id whatever order the file lists it.
    """
    canon = json.dumps({"scenario": scenario, "variant": variant, "seed": int(seed),
                        "overrides": sorted(overrides.items())},
                       sort_keys=True, separators=(",", ":"), default=str)
    digest = hashlib.sha1(canon.encode("utf-8")).hexdigest()[:10]
    return f"{scenario}__{variant}__s{seed}__{digest}"


def _key_loc(key: Any, where: str) -> Loc:
    if not isinstance(key, str) or not key:
        raise InputError(f"{where}: keys must be dotted config paths, got {key!r}")
    parts: list[str | int] = []
    for part in key.split("."):
        if not part:
            raise InputError(f"{where}: empty part in key path {key!r}")
        parts.append(int(part) if part.isdigit() else part)
    return tuple(parts)


class _ExperimentSourceMap(SourceMap):
    """A base config's source map whose overridden paths point into the experiment file."""

    def __init__(self, base: SourceMap, exp_file: str) -> None:
        super().__init__(base.file, dict(base.lines))
        self.exp_file = exp_file
        self.entries: dict[Loc, Override] = {}

    def locate(self, loc) -> str:
        loc = tuple(loc)
        for n in range(len(loc), -1, -1):
            o = self.entries.get(loc[:n])
            if o is not None:
                return (f"{self.exp_file}:{o.line}: {o.origin}.{o.key}="
                        f"{json.dumps(o.value, default=str)}: ")
        return super().locate(loc)


def build_config(base: str | Path, overrides: tuple[Override, ...] | list[Override],
                 exp_file: str = "<experiment>"):
    """Load ``base``, apply the overrides, validate -> :class:`apfnav.config.ExperimentConfig`.

    Raises
    ------
    InputError
        An error caused by an override is located at its experiment-file line.
    """
    from apfnav.config import validate_data

    data, src = load_yaml_with_lines(base)
    esrc = _ExperimentSourceMap(src, exp_file)
    for o in overrides:
        loc = _key_loc(o.key, f"{exp_file}:{o.line}: {o.origin}")
        try:
            apply_override(data, loc, o.value, SourceMap(exp_file))
        except InputError as exc:
            msg = str(exc).split(": ", 1)[-1]
            raise InputError(f"{exp_file}:{o.line}: {o.origin}.{o.key}: {msg}") from None
        esrc.entries[loc] = o
    return validate_data(data, esrc, source_path=Path(base).resolve())


def _mapping(data: Any, name: str, where: str) -> dict[str, Any]:
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise InputError(f"{where}: {name}: must be a mapping of key.path: value")
    return data


def load_experiment(path: str | Path) -> Experiment:
    """Read and validate an experiment file; expand it into runs.

    Raises
    ------
    InputError
        ``FILE:LINE: key: message`` for a bad experiment entry, with "did you mean"
        for unknown top-level keys and config paths.
    """
    shown = str(path)
    path = Path(path)
    data, src = load_yaml_with_lines(path)
    line = src.lines.get

    def at(*loc: str | int) -> str:
        for n in range(len(loc), 0, -1):
            if loc[:n] in src.lines:
                return f"{shown}:{src.lines[loc[:n]]}"
        return shown

    for key in data:
        if key not in TOP_KEYS:
            raise InputError(f"{at(key)}: {key}: unknown key{did_you_mean(key, TOP_KEYS)} "
                             f"(expected one of {', '.join(TOP_KEYS)})")
    if ("base" in data) == ("bases" in data):
        raise InputError(f"{shown}: give 'base: FILE' or 'bases: [FILE, ...]' (exactly one)")
    if "base" in data:
        if not isinstance(data["base"], str):
            raise InputError(f"{at('base')}: base: must be a file name")
        bases = [(data["base"], ("base",))]
    else:
        if not isinstance(data["bases"], list) or not data["bases"]:
            raise InputError(f"{at('bases')}: bases: must be a non-empty list of files")
        bases = [(b, ("bases", i)) for i, b in enumerate(data["bases"])]
    scenarios: list[tuple[str, Path]] = []
    for b, loc in bases:
        if not isinstance(b, str):
            raise InputError(f"{at(*loc)}: {'.'.join(map(str, loc))}: must be a file name")
        p = (path.parent / b).resolve()
        if not p.is_file():
            raise InputError(f"{at(*loc)}: {'.'.join(map(str, loc))}: no such config file {p}")
        if p.stem in (s for s, _ in scenarios):
            raise InputError(f"{at(*loc)}: {'.'.join(map(str, loc))}: two bases named "
                             f"{p.stem!r}; scenarios are named by file stem")
        scenarios.append((p.stem, p))

    fixed = _mapping(data.get("set"), "set", at("set"))
    variants = data.get("variants")
    if variants is None:
        variants = {"default": {}}
    if not isinstance(variants, dict) or not variants:
        raise InputError(f"{at('variants')}: variants: must be a mapping name: "
                         "{key.path: value, ...}")
    for name, ov in variants.items():
        if not _NAME_RE.match(name):
            raise InputError(f"{at('variants', name)}: variants.{name}: a variant name is "
                             "letters, digits, '_', '-', '.'")
        _mapping(ov, f"variants.{name}", at("variants", name))
    grid = _mapping(data.get("grid"), "grid", at("grid"))
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise InputError(f"{at('grid', key)}: grid.{key}: must be a non-empty list "
                             "of values")

    seeds_given = "seeds" in data
    seeds_raw = data.get("seeds")
    if not seeds_given:
        seeds: list[int | None] = [None]
    elif isinstance(seeds_raw, bool) or not isinstance(seeds_raw, (int, list)):
        raise InputError(f"{at('seeds')}: seeds: must be a count N (seeds 0..N-1) or a list "
                         "of seeds")
    elif isinstance(seeds_raw, int):
        if seeds_raw < 1:
            raise InputError(f"{at('seeds')}: seeds: must be >= 1, got {seeds_raw}")
        seeds = list(range(seeds_raw))
    else:
        if not seeds_raw or any(isinstance(s, bool) or not isinstance(s, int) or s < 0
                                for s in seeds_raw):
            raise InputError(f"{at('seeds')}: seeds: must be a non-empty list of integers "
                             f">= 0, got {seeds_raw}")
        if len(set(seeds_raw)) != len(seeds_raw):
            raise InputError(f"{at('seeds')}: seeds: {seeds_raw} lists a seed twice")
        seeds = list(seeds_raw)

    def ov(key: str, value: Any, origin: str, loc: tuple) -> Override:
        if seeds_given and key == "session.seed":
            raise InputError(f"{at(*loc)}: {origin}.{key}: the seed is set by 'seeds'; "
                             "remove one of them")
        return Override(key, value, origin, line(loc, 0))

    set_ov = [ov(k, v, "set", ("set", k)) for k, v in fixed.items()]
    var_ov = {n: [ov(k, v, f"variants.{n}", ("variants", n, k)) for k, v in (o or {}).items()]
              for n, o in variants.items()}
    keys = list(grid)
    points = [[ov(k, v, "grid", ("grid", k, i)) for k, (i, v) in zip(keys, combo, strict=True)]
              for combo in itertools.product(*(list(enumerate(grid[k])) for k in keys))]

    runs: list[RunSpec] = []
    seen: dict[str, RunSpec] = {}
    for scenario, base in scenarios:
        for vname, vov in var_ov.items():
            for point in points:
                overrides = tuple(set_ov + vov + point)
                cfg = build_config(base, overrides, shown)  # validate once per combination
                for seed in seeds:
                    full = overrides
                    if seed is not None:
                        full = overrides + (Override("session.seed", seed, "seeds",
                                                     line(("seeds",), 0)),)
                    s = cfg.session.seed if seed is None else seed
                    params = {o.key: o.value for o in full}
                    rid = run_id(scenario, vname, params, s)
                    spec = RunSpec(rid, scenario, vname, str(base), full, s)
                    if rid in seen:
                        raise InputError(f"{shown}: two runs are identical ({rid}); remove "
                                         "the duplicate variant or grid value")
                    seen[rid] = spec
                    runs.append(spec)
    return Experiment(path.resolve(), tuple(runs))
