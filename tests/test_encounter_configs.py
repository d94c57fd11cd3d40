"""The encounter library validates; mover behaviour, lidar and walker-speed inputs fail clearly."""

from __future__ import annotations

from pathlib import Path

import pytest

from apfnav.cli import main
from apfnav.config import load_config
from apfnav.errors import InputError

_LIBRARY = Path(__file__).resolve().parents[1] / "configs" / "encounters"
ENCOUNTERS = sorted(_LIBRARY.glob("*.yaml"))
HOLDOUT = sorted((_LIBRARY / "holdout").glob("*.yaml"))


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "exp.yaml"
    p.write_text(text)
    return p


def test_the_encounter_library_covers_the_kinds():
    names = {p.stem for p in ENCOUNTERS}
    assert len(names) >= 10
    for kind in ("cross_", "head_on_corridor", "overtake", "dwell", "doorway", "corner",
                 "two_walkers", "crowd", "patrol"):
        assert any(kind in n for n in names), kind


def test_the_holdout_encounters_exist():
    assert len(HOLDOUT) >= 3


@pytest.mark.parametrize("path", ENCOUNTERS + HOLDOUT, ids=lambda p: p.stem)
def test_encounter_validates_and_varies_per_seed(path: Path):
    text = path.read_text()
    assert text.startswith(f"# {path.name} -- "), "each encounter opens with what it tests"
    cfg = load_config(path)
    assert cfg.name == path.stem
    assert 40 <= cfg.session.timeout_s <= 90
    assert cfg.world.movers
    # seeds are different encounters: every mover varies in something
    for m in cfg.world.movers:
        assert (m.speed_band_m_s is not None or m.start_time_jitter_s > 0
                or any(m.offset_jitter_m)), m.name
        assert m.top_speed_m_s <= cfg.tracking.prediction.max_speed_m_s
        # a walker the robot could only avoid by out-running it is not fair: the
        # walkers are at most 1.2 m/s and the robot's limit is what it is
        assert m.top_speed_m_s <= 1.2
    spec = cfg.world_spec()
    assert len(spec["movers"]) == len(cfg.world.movers)


def test_dwell_encounter_passes_its_stop_to_the_world():
    cfg = load_config(next(p for p in ENCOUNTERS if p.stem == "dwell_on_path"))
    m = cfg.world_spec()["movers"][0]
    assert m["behaviour"] == "dwell" and m["dwell"] == {"at": [1], "duration_s": 5.0}
    # behaviours switch with one --set, the stops are kept for the reactive walker
    cfg = load_config(next(p for p in ENCOUNTERS if p.stem == "dwell_on_path"),
                      ["world.movers.0.behaviour=reactive"])
    assert cfg.world_spec()["movers"][0]["behaviour"] == "reactive"


def test_plain_movers_give_the_old_world_spec():
    """Existing configs' mover specs carry exactly the old keys (and their name)."""
    cfg = load_config(Path(__file__).resolve().parents[1] / "configs" / "crossing.yaml")
    for m in cfg.world_spec()["movers"]:
        assert set(m) == {"radius_m", "height_m", "waypoints_m", "speed_m_s", "mode",
                          "start_time_s", "name"}


def test_lidar_defaults_are_the_rplidar_a1_class_and_off():
    lidar = load_config(ENCOUNTERS[0]).robot.lidar
    assert not lidar.enabled
    assert (lidar.range_min_m, lidar.range_max_m, lidar.angle_step_deg, lidar.rate_hz) == (
        0.15, 12.0, 1.0, 10.0)
    model = load_config(ENCOUNTERS[0], ["robot.lidar.range_max_m=6",
                                        "robot.lidar.angle_step_deg=0.5"]).robot.lidar.model()
    assert model.range_max_m == 6.0 and model.n_beams == 720 and model.noise


MOVER = "world:\n  movers:\n    - waypoints_m: [[1, 3], [6, 3]]\n"


@pytest.mark.parametrize("text, line, key, message", [
    (MOVER + "      behaviour: wander\n", 4, "world.movers.0.behaviour",
     "unknown mover behaviour 'wander'; choose one of dwell, reactive, scripted"),
    (MOVER + "      behaviour: dwell\n", 3, "world.movers.0", "needs dwell"),
    (MOVER + "      speed_band_m_s: [0.5, 1.4]\n", 4, "world.movers.0.speed_band_m_s",
     r"1.4 m/s is faster than the predictor represents: raise "
     r"tracking.prediction.max_speed_m_s \(now 1\) to at least 1.4"),
    (MOVER + "      speed_m_s: 1.3\n", 4, "world.movers.0.speed_m_s",
     "raise tracking.prediction.max_speed_m_s"),
    (MOVER + "      offset_jitter_m: [0.0, 3.5]\n", 4, "world.movers.0.offset_jitter_m",
     "leaves the world"),
    ("robot:\n  lidar:\n    range_min_m: 5.0\n    range_max_m: 2.0\n", 2, "robot.lidar",
     r"range_min_m \(5.0\) must be < range_max_m \(2.0\)"),
    ("robot:\n  lidar:\n    enabled: true\n    rate_hz: 60\n", 4, "robot.lidar.rate_hz",
     "less than or equal to 40"),
])
def test_bad_mover_and_lidar_input_names_file_line_and_key(tmp_path, capsys, text, line, key,
                                                           message):
    path = write(tmp_path, text)
    with pytest.raises(InputError, match=rf"exp.yaml:{line}: {key}: .*{message}"):
        load_config(path)
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert f"exp.yaml:{line}: {key}:" in err and "Traceback" not in err


def test_mover_behaviour_override_makes_every_walker_reactive():
    from apfnav.config_world import mover_spec

    cfg = load_config(next(p for p in ENCOUNTERS if p.stem == "dwell_on_path"),
                      ["world.mover_behaviour=reactive"])
    specs = [mover_spec(m, cfg.world.mover_behaviour) for m in cfg.world.movers]
    assert specs and all(s["behaviour"] == "reactive" for s in specs)
    assert any("dwell" in s for s in specs)  # the stop stays
