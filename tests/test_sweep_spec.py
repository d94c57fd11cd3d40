"""Experiment files: validation (exit 2 naming file, line and key), expansion, run ids;
and the results statistics (Wilson and t intervals) against their defining equations."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from apfnav.cli import main
from apfnav.sweep_results import aggregate, mean_interval, wilson_interval
from apfnav.sweep_spec import load_experiment, run_id

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "exp.yaml"
    p.write_text(text)
    return p


def bad(tmp_path, capsys, text: str) -> str:
    exp = write(tmp_path, text)
    code = main(["sweep", str(exp), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    assert not (tmp_path / "out" / "runs").exists()  # nothing was run
    return err


def test_expansion_order_names_and_seeds(tmp_path):
    exp = write(tmp_path, f"bases: [{CONFIGS / 'crossing.yaml'}, {CONFIGS / 'u_trap.yaml'}]\n"
                "variants:\n  full: {}\n  off: {avoidance.enabled: false}\n"
                "set: {session.timeout_s: 5}\ngrid: {nav.g: [1, 2]}\nseeds: [3, 7]\n")
    runs = load_experiment(exp).runs
    assert len(runs) == 2 * 2 * 2 * 2
    assert [(r.scenario, r.variant, r.params.get("nav.g"), r.seed) for r in runs[:4]] == [
        ("crossing", "full", 1, 3), ("crossing", "full", 1, 7),
        ("crossing", "full", 2, 3), ("crossing", "full", 2, 7)]
    assert runs[4].variant == "off" and runs[4].params["avoidance.enabled"] is False
    assert runs[-1].scenario == "u_trap"
    assert len({r.run_id for r in runs}) == len(runs)
    # the same experiment loads to the same ids
    assert [r.run_id for r in load_experiment(exp).runs] == [r.run_id for r in runs]


def test_run_id_is_stable_and_order_free():
    a = run_id("s", "v", {"nav.g": 1, "avoidance.enabled": False}, 3)
    assert a == run_id("s", "v", {"avoidance.enabled": False, "nav.g": 1}, 3)
    assert a.startswith("s__v__s3__")
    assert len({a, run_id("s", "v", {"nav.g": 2, "avoidance.enabled": False}, 3),
                run_id("s", "v", {"nav.g": 1, "avoidance.enabled": False}, 4),
                run_id("s", "w", {"nav.g": 1, "avoidance.enabled": False}, 3)}) == 4


def test_no_seeds_uses_the_base_seed(tmp_path):
    exp = write(tmp_path, f"base: {CONFIGS / 'crossing.yaml'}\n")
    (run,) = load_experiment(exp).runs
    assert run.seed == 3 and run.variant == "default"  # crossing.yaml's session.seed


def test_unknown_top_key_did_you_mean(tmp_path, capsys):
    err = bad(tmp_path, capsys, f"base: {CONFIGS / 'crossing.yaml'}\nvarients: {{a: {{}}}}\n")
    assert "exp.yaml:2: varients: unknown key, did you mean variants?" in err


def test_unknown_config_key_in_variant_is_located(tmp_path, capsys):
    err = bad(tmp_path, capsys, f"base: {CONFIGS / 'crossing.yaml'}\nvariants:\n  ok: {{}}\n"
              "  typo:\n    avoidance.enabld: false\n")
    assert "exp.yaml:5: variants.typo.avoidance.enabld=false: avoidance.enabld: unknown key, " \
           "did you mean enabled?" in err


def test_invalid_grid_value_named_under_the_grid_entry(tmp_path, capsys):
    err = bad(tmp_path, capsys, f"base: {CONFIGS / 'crossing.yaml'}\nseeds: 3\n"
              "grid:\n  nav.g: [1.0, -2.0]\n")
    assert "exp.yaml:4: grid.nav.g=-2.0: nav.g:" in err
    assert "session.seed" not in err


def test_grid_value_pointing_to_a_corrupt_map(tmp_path, capsys):
    (tmp_path / "good.map").write_text("type octile\nheight 6\nwidth 8\nmap\n" +
                                       "........\n" * 6)
    (tmp_path / "corrupt.map").write_text("type octile\nheight 6\nwidth x\nmap\n@@\n")
    (tmp_path / "base.yaml").write_text("world:\n  resolution_m: 0.5\n  map: {file: good.map}\n"
                                        "session:\n  start: {xy_m: [0.75, 0.75]}\n"
                                        "  goal_xy_m: [3.25, 2.25]\n")
    err = bad(tmp_path, capsys, "base: base.yaml\nseeds: 2\n"
              f"grid:\n  world.map.file: [{tmp_path / 'good.map'}, {tmp_path / 'corrupt.map'}]\n")
    assert "exp.yaml:4: grid.world.map.file=" in err and "corrupt.map" in err
    assert "world.map.file: cannot load map file" in err


@pytest.mark.parametrize("text, expected", [
    ("seeds: 0\n", "exp.yaml:2: seeds: must be >= 1"),
    ("seeds: [1, 1]\n", "lists a seed twice"),
    ("seeds: 2\nset: {session.seed: 4}\n", "set.session.seed: the seed is set by 'seeds'"),
    ("grid: {nav.g: 3}\n", "exp.yaml:2: grid.nav.g: must be a non-empty list"),
    ("variants: {'bad name': {}}\n", "variants.bad name: a variant name is"),
])
def test_bad_entries(tmp_path, capsys, text, expected):
    err = bad(tmp_path, capsys, f"base: {CONFIGS / 'crossing.yaml'}\n" + text)
    assert expected in err


def test_missing_base_file(tmp_path, capsys):
    err = bad(tmp_path, capsys, "bases: [crossing.yaml, nothere.yaml]\n")
    assert "exp.yaml:1: bases.0: no such config file" in err


# ------------------------------------------------------------------ statistics

@pytest.mark.parametrize("k, n", [(0, 2), (1, 2), (8, 10), (20, 20), (37, 100)])
def test_wilson_bounds_solve_the_score_equation(k, n):
    """Wilson's interval is the set of p with |p_hat - p| <= z sqrt(p (1 - p) / n):
    its bounds solve (p_hat - p)^2 = z^2 p (1 - p) / n."""
    z = 1.959963984540054
    lo, hi = wilson_interval(k, n)
    p_hat = k / n
    for p in (lo, hi):
        assert (p_hat - p) ** 2 == pytest.approx(z * z * p * (1 - p) / n, abs=1e-12)
    assert lo <= p_hat <= hi


def test_wilson_known_values():
    # Brown, Cai & DasGupta (2001) style example: 8 of 10 -> [0.490, 0.943]
    lo, hi = wilson_interval(8, 10)
    assert (round(lo, 3), round(hi, 3)) == (0.490, 0.943)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_mean_interval_matches_t_distribution():
    from scipy import stats

    x = np.array([1.0, 2.0, 4.0, 7.0])
    m, lo, hi = mean_interval(list(x))
    ref = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert m == pytest.approx(3.5)
    assert (lo, hi) == pytest.approx(ref)
    assert math.isnan(mean_interval([2.0])[1])


def test_aggregate_groups_and_pools_variants():
    def row(s, v, seed, ok=True, success=True, collisions=0, t=10.0):
        return {"scenario": s, "variant": v, "seed": seed, "status": "ok" if ok else "failed",
                "success": success if ok else None, "reached_goal": success if ok else None,
                "collisions": collisions if ok else None, "time_s": t,
                "path_length_m": 5.0 + seed, "min_clearance_m": 0.3, "min_separation_m": 0.5}

    rows = [row("a", "m", 0), row("a", "m", 1, success=False, collisions=2),
            row("a", "m", 2, ok=False), row("b", "m", 0), row("a", "cv", 0, t=20.0)]
    groups = {(g["scenario"], g["variant"]): g for g in aggregate(rows)}
    g = groups[("a", "m")]
    assert (g["n"], g["n_failed"]) == (2, 1)
    assert g["success_rate"] == 0.5 and g["collision_rate"] == 0.5
    assert g["success_ci"] == pytest.approx(wilson_interval(1, 2))
    assert g["mean_time_to_goal_s"] == 10.0  # over the run that reached the goal
    assert g["mean_path_length_m"] == 5.5
    assert g["min_separation_m"] == 0.5 and math.isnan(g["discomfort_fraction"])
    pooled = {g["variant"]: g for g in aggregate(rows, ("variant",))}
    assert pooled["m"]["n"] == 3 and pooled["m"]["success_rate"] == pytest.approx(2 / 3)
    assert pooled["cv"]["mean_time_to_goal_s"] == 20.0


@pytest.mark.parametrize("name, runs, scenarios", [("quick.yaml", 8, 2),
                                                   ("g_gamma.yaml", None, None),
                                                   ("study.yaml", 1000, 20)])
def test_shipped_experiment_files_validate(name, runs, scenarios):
    """The example experiments load (every base exists and every run's config builds):
    a renamed scenario file would make ``apfnav sweep`` exit 2 before running anything."""
    exp = load_experiment(CONFIGS / "experiments" / name)
    if runs is not None:
        assert len(exp.runs) == runs
        assert len({r.scenario for r in exp.runs}) == scenarios
    assert len({r.run_id for r in exp.runs}) == len(exp.runs)
