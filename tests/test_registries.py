"""Planners, controllers, predictors, mover behaviours and sensors are chosen by name from
one registry each; an unknown name is bad input that lists the names (issue 15)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from apfnav.nav.controller import CONTROLLERS
from apfnav.nav.registry import PLANNERS, make_planner
from apfnav.robot import movers
from apfnav.robot.movers import WALKERS, MoverParams, make_walker
from apfnav.robot.sensors import SENSORS, make_sensor
from apfnav.tracking.predictors import PREDICTORS

from apfnav.cli import EXIT_BAD_INPUT
from apfnav.cli import main as cli_main
from apfnav.config import ExperimentConfig, validate_data
from apfnav.errors import InputError

DATA = Path(__file__).parent / "data"
MOVER = {"waypoints_m": [[1.0, 1.0], [3.0, 1.0]]}


@pytest.mark.parametrize(("key", "registry", "what"), [
    ("nav.planner", PLANNERS, "planner"),
    ("nav.controller.kind", CONTROLLERS, "controller"),
    ("tracking.prediction.model", PREDICTORS, "prediction model"),
])
def test_unknown_name_in_config_exits_2_with_file_line_key_and_names(tmp_path, capsys, key,
                                                                      registry, what):
    parts = key.split(".")
    text = "".join("  " * i + f"{p}:\n" for i, p in enumerate(parts[:-1]))
    text += "  " * (len(parts) - 1) + f"{parts[-1]}: nosuch\n"
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("session:\n  timeout_s: 1\n" + text)
    rc = cli_main(["run", str(cfg), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == EXIT_BAD_INPUT
    line = 2 + len(parts)
    assert f"bad.yaml:{line}: {key}: unknown {what} 'nosuch'; choose one of " \
           f"{', '.join(sorted(registry))}" in err
    assert "Traceback" not in err


def test_unknown_mover_behaviour_names_the_registered_ones(tmp_path, capsys):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("world:\n  movers:\n    - waypoints_m: [[1, 1], [3, 1]]\n"
                   "      behaviour: teleport\n")
    rc = cli_main(["run", str(cfg), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == EXIT_BAD_INPUT
    assert ("bad.yaml:4: world.movers.0.behaviour: unknown mover behaviour 'teleport'; "
            "choose one of dwell, reactive, scripted") in err


def test_a_registered_behaviour_is_accepted_by_the_config(monkeypatch):
    """Adding a behaviour is one registry entry: the config takes its name at once."""
    with pytest.raises(InputError, match="unknown mover behaviour 'still'"):
        validate_data({"world": {"movers": [{**MOVER, "behaviour": "still"}]}})
    monkeypatch.setitem(WALKERS, "still", WALKERS["scripted"])
    cfg = validate_data({"world": {"movers": [{**MOVER, "behaviour": "still"}]}})
    assert cfg.world.movers[0].behaviour == "still"


def test_make_walker_builds_each_registered_behaviour():
    params = movers.realise(0, waypoints_m=MOVER["waypoints_m"], speed_m_s=0.5,
                            rng=np.random.default_rng(0))
    assert isinstance(params, MoverParams)
    dwell = movers.Dwell(at=(1,), duration_s=1.0)
    for name in WALKERS:
        w = make_walker(name, params, dwell=dwell)
        assert w.agent() is not None
    with pytest.raises(ValueError, match="must be one of scripted, dwell, reactive"):
        make_walker("teleport", params)


def test_plan_cli_takes_its_planners_from_the_registry(capsys):
    for name in PLANNERS:
        rc = cli_main(["plan", "--map", str(DATA / "u_trap.map"), "--start", "28,20",
                       "--goal", "50,20", "--json", "--planner", name])
        out = json.loads(capsys.readouterr().out)
        assert rc in (0, 1) and out["planner"] == make_planner(name).name
    with pytest.raises(SystemExit) as exc:
        cli_main(["plan", "--map", str(DATA / "u_trap.map"), "--start", "28,20",
                  "--goal", "50,20", "--planner", "rrt"])
    assert exc.value.code == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert all(name in err for name in PLANNERS)


def test_every_sensor_name_is_a_robot_section_that_can_be_switched_off():
    for name in SENSORS:
        section = ExperimentConfig.model_fields["robot"].annotation.model_fields[name]
        assert "enabled" in section.annotation.model_fields, name


def test_sensor_settings_follow_the_enabled_sections():
    cfg = ExperimentConfig()
    assert set(cfg.sensor_settings()) == {"kinect"}  # lidar off by default
    cfg = validate_data({"robot": {"lidar": {"enabled": True}, "kinect": {"enabled": False}}})
    settings = cfg.sensor_settings()
    assert set(settings) == {"lidar"}
    assert settings["lidar"]["range_max_m"] == cfg.robot.lidar.range_max_m
    assert "enabled" not in settings["lidar"]


def test_make_sensor_builds_the_configured_sensors():
    from apfnav.robot.sim_kinect import SimKinect
    from apfnav.robot.sim_lidar import SimLidar
    from apfnav.robot.sim_world import SimWorld

    cfg = validate_data({"robot": {"lidar": {"enabled": True, "angle_step_deg": 2.0},
                                   "kinect": {"width": 160, "height": 120}}})
    with SimWorld({}, rng=np.random.default_rng(0)) as world:
        built = {n: make_sensor(n, world, **s) for n, s in cfg.sensor_settings().items()}
        assert isinstance(built["kinect"], SimKinect) and isinstance(built["lidar"], SimLidar)
        assert built["kinect"].intrinsics.width == 160
        assert built["lidar"].model.angles_rad.shape == (180,)
        with pytest.raises(ValueError, match="unknown sensor 'sonar'; choose one of kinect, "
                                             "lidar"):
            make_sensor("sonar", world)


def test_a_registered_planner_is_accepted_by_the_config(monkeypatch):
    """Adding a planner is one registry entry: ``nav.planner`` takes its name at once."""
    with pytest.raises(InputError, match="unknown planner 'straight'"):
        validate_data({"nav": {"planner": "straight"}})
    monkeypatch.setitem(PLANNERS, "straight", PLANNERS["astar"])
    assert validate_data({"nav": {"planner": "straight"}}).nav.planner == "straight"
