"""Defaults are stated once: every config section that mirrors a library parameter class
has the same default as that class for every field they share (issue 15)."""

from __future__ import annotations

import inspect
import math

import pytest
from apfnav.nav.recovery import RecoveryParams
from apfnav.robot.drive import WheelParams
from apfnav.robot.sim_kinect import SimKinect
from apfnav.robot.sim_lidar import SimLidar
from pydantic import BaseModel

from apfnav.config import MIRRORS, ExperimentConfig, Mirror, _Section, defaults_of


def _section(path: str) -> type[BaseModel]:
    """The section model at a dotted path below :class:`ExperimentConfig`."""
    model: type[BaseModel] = ExperimentConfig
    for part in path.split("."):
        model = model.model_fields[part].annotation
    return model


def _is_section(annotation) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def _plain(v):
    return tuple(v) if isinstance(v, list) else v


def _mismatches(mirror: Mirror, section: type[BaseModel]) -> tuple[list[str], int]:
    """(fields whose defaults differ, number of shared fields) of one mirror."""
    lib = vars(defaults_of(mirror.owner))
    bad, shared = [], 0
    for name, field in section.model_fields.items():
        lib_name = mirror.rename.get(name, name)
        if lib_name not in lib or name in mirror.unrelated or _is_section(field.annotation):
            continue  # a subsection is a mirror of its own
        shared += 1
        cfg_default = _plain(field.get_default(call_default_factory=True))
        if name in mirror.derived:
            if cfg_default is not None:
                bad.append(f"{name}: derived, config default must be None, is {cfg_default!r}")
            continue
        want = mirror.to_config.get(name, lambda v: v)(_plain(lib[lib_name]))
        if cfg_default != want:
            bad.append(f"{name}: config {cfg_default!r} != {mirror.owner.__name__}.{lib_name} "
                       f"{want!r}")
    return bad, shared


@pytest.mark.parametrize("mirror", MIRRORS, ids=lambda m: f"{m.section}:{m.owner.__name__}")
def test_every_shared_field_has_the_library_default(mirror: Mirror):
    section = _section(mirror.section)
    bad, shared = _mismatches(mirror, section)
    assert shared >= 1, f"{mirror.section} shares no field with {mirror.owner.__name__}"
    for key in (*mirror.rename, *mirror.to_config, *mirror.derived, *mirror.unrelated):
        assert key in section.model_fields, f"{mirror.section} has no field {key}"
    assert not bad, "\n".join(bad)


def test_a_drifted_default_is_caught():
    """The check fails when one side is changed (a literal in place of the library value)."""
    class DriftedWheel(_Section):
        radius_m: float = 0.036          # WheelParams.radius_m is 0.035
        separation_m: float = 0.230

    bad, shared = _mismatches(Mirror("robot.wheel", WheelParams),
                              DriftedWheel)
    assert shared == 2 and len(bad) == 1 and bad[0].startswith("radius_m")
    bad, _ = _mismatches(Mirror("nav.recovery", RecoveryParams,
                                rename={"spin_angle_deg": "spin_angle_rad"}),
                         _section("nav.recovery"))
    assert bad and bad[0].startswith("spin_angle_deg")  # 360 deg != 2 pi rad without to_config


def test_the_walk_covers_every_section_with_a_library_peer():
    """Sections known to feed a library parameter class are all in MIRRORS."""
    mirrored = {m.section for m in MIRRORS}
    for path in ("robot.wheel", "robot.kinect", "robot.lidar", "robot.odometry", "nav",
                 "nav.costmap", "nav.controller", "nav.recovery", "tracking.detector",
                 "tracking.tracker", "tracking.prediction", "avoidance",
                 "avoidance.local_replan", "safety", "safety.memory", "anticipation",
                 "anticipation.lane"):
        assert path in mirrored, path


@pytest.mark.parametrize(("path", "sim"), [("robot.kinect", SimKinect), ("robot.lidar", SimLidar)])
def test_simulated_sensors_take_the_same_defaults(path, sim):
    """The simulated sensors' keyword defaults (rate, frame, scan height) match the config."""
    section = _section(path)
    params = inspect.signature(sim).parameters
    shared = [n for n in section.model_fields if n in params
              and params[n].default is not inspect.Parameter.empty]
    assert len(shared) >= 2
    for n in shared:
        assert section.model_fields[n].default == params[n].default, n


def test_unit_converted_defaults_are_exact():
    cfg = ExperimentConfig()
    assert cfg.nav.recovery.spin_angle_deg == 360.0
    assert cfg.safety.memory.bin_deg == pytest.approx(1.0, abs=1e-12)
    assert math.radians(cfg.nav.recovery.spin_angle_deg) == pytest.approx(2 * math.pi)
