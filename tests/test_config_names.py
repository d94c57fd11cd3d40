"""One name per field: a config key feeds the library parameter of the same name (issue 15).

For every library parameter object the session builds from a config section, each
field of the section is changed in turn and the object is built again; every library
field that changes must carry the config field's name (``a.b.threshold`` feeds
``params.b.threshold``), or differ from it only in the angle unit (``bin_deg`` ->
``bin_rad``, converted exactly). Conversely a library field that shares a config
field's name must change with it (the config really feeds it).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import typing
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from apfnav.robot.sensors import make_sensor
from apfnav.robot.sim_world import SimWorld
from pydantic import BaseModel, ValidationError

from apfnav.config import MIRRORS, ExperimentConfig

Builder = Callable[[ExperimentConfig, Any], Any]


def _enable(*paths: str) -> Callable[[ExperimentConfig], None]:
    def setup(cfg: ExperimentConfig) -> None:
        for path in paths:
            _section(cfg, path).enabled = True
    return setup


def _kinect(cfg: ExperimentConfig, world: SimWorld) -> Any:
    return make_sensor("kinect", world, **cfg.sensor_settings()["kinect"])


def _lidar(cfg: ExperimentConfig, world: SimWorld) -> Any:
    return make_sensor("lidar", world, **cfg.sensor_settings()["lidar"])


# (config section, what the session builds from it, set-up that switches the part on)
PAIRS: list[tuple[str, Builder, Callable[[ExperimentConfig], None] | None]] = [
    ("robot.wheel", lambda c, w: c.robot.wheel.params(), None),
    ("robot.odometry", lambda c, w: c.make_odometry(), None),
    ("robot.kinect", _kinect, None),
    ("robot.lidar", _lidar, _enable("robot.lidar")),
    ("robot.gyro", lambda c, w: c.robot.gyro.params(), _enable("robot.gyro")),
    ("robot.odometry_errors", lambda c, w: c.robot.odometry_errors.errors(),
     _enable("robot.odometry_errors")),
    ("nav", lambda c, w: c.controller_params(), None),
    ("nav", lambda c, w: c.costmap_planner_params(), None),
    ("nav", lambda c, w: c.planner_kwargs(), None),
    ("nav.controller", lambda c, w: c.controller_params(), None),
    ("nav.costmap", lambda c, w: c.make_costmap(), None),
    ("nav.recovery", lambda c, w: c.nav.recovery.params(), None),
    ("nav.recovery", lambda c, w: c.nav.recovery.progress_checker(), None),
    ("tracking.detector", lambda c, w: c.detector_params(), None),
    ("tracking.tracker", lambda c, w: c.tracker_params(), None),
    ("tracking.prediction", lambda c, w: c.predictor_kwargs(), None),
    ("avoidance", lambda c, w: c.avoidance_params(), None),
    ("avoidance.local_replan", lambda c, w: c.avoidance_params(), None),
    ("safety", lambda c, w: c.safety_params(), None),
    ("safety.memory", lambda c, w: c.make_recent_points(), None),
    ("anticipation", lambda c, w: c.anticipation_params(), None),
    ("anticipation.lane", lambda c, w: c.anticipation_params(), None),
    ("anticipation.look", lambda c, w: c.look_params(), None),
    ("anticipation.flank", lambda c, w: c.flank_params(), _enable("anticipation.flank")),
    ("localization.amcl", lambda c, w: c.localization.amcl.params(), None),
    ("anticipation.follow", lambda c, w: c.follow_params(), _enable("anticipation.follow")),
]

TIES = {("nav.recovery", "time_allowance_s"): {"progress_grace_s"}}
"""A config key that also sets a library field of another name, on purpose: recovery
ignores no-progress reports for one progress time allowance after a behaviour."""


def _section(cfg: BaseModel, path: str) -> BaseModel:
    for part in path.split("."):
        cfg = getattr(cfg, part)
    return cfg


def _state(obj: Any, prefix: str = "", depth: int = 0) -> dict[str, Any]:
    """Dotted name -> scalar value of a built library object: a dataclass's fields, a
    dict's items, or the attributes of an object named like its constructor's
    parameters; nested parameter objects are walked."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        items = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    elif isinstance(obj, dict):
        items = dict(obj)
    else:
        names = inspect.signature(type(obj)).parameters
        items = {n: getattr(obj, n) for n in names if hasattr(obj, n)}
    out: dict[str, Any] = {}
    for name, v in items.items():
        if isinstance(v, (bool, int, float, str, type(None))):
            out[prefix + name] = v
        elif isinstance(v, tuple) and all(isinstance(x, (int, float, str)) for x in v):
            out[prefix + name] = v
        elif depth < 2 and not isinstance(v, (np.ndarray, np.random.Generator, SimWorld)) \
                and getattr(type(v), "__module__", "").startswith("apfnav."):
            out.update(_state(v, f"{prefix}{name}.", depth + 1))
    return out


def _candidates(value: Any, annotation: Any) -> list[Any]:
    """Other values to try for a config field (the first valid one is used)."""
    if isinstance(value, bool):
        return [not value]
    if isinstance(value, int):
        return [value + 1, value - 1, value * 2]
    if isinstance(value, float):
        if value == 0.0:
            return [0.05, 0.5, 1.0]
        return [value * 0.9, value * 1.1, value * 0.5, value * 2.0, value + 1.0]
    if isinstance(value, tuple) and value and all(isinstance(x, float) for x in value):
        return [tuple(x * 0.9 if x else 0.05 for x in value)]
    choices = [a for a in _literal_args(annotation) if a != value]
    if choices:
        return choices
    if value is None:
        args = typing.get_args(annotation)
        if any(a is float or typing.get_origin(a) is typing.Annotated for a in args):
            return [0.37, 1.3, 0.05]
    return []


def _literal_args(annotation: Any) -> list[Any]:
    """The choices of a ``Literal`` (also inside ``list[...]``/``Optional``)."""
    if typing.get_origin(annotation) is typing.Literal:
        return list(typing.get_args(annotation))
    return [a for arg in typing.get_args(annotation) for a in _literal_args(arg)]


def _unit_peer(name: str) -> str:
    """``name`` with its angle unit in radians (``bin_deg`` -> ``bin_rad``)."""
    return "_".join("rad" if t == "deg" else t for t in name.split("_"))


def _perturbed(section_path: str, name: str, builder: Builder, setup, world,
               base: dict[str, Any]):
    """(config value, built object) with ``name`` changed to the first candidate value
    that is valid for the config and the library and changes the built object (else
    the last valid one), or ``None`` if no candidate is valid."""
    cfg = ExperimentConfig()
    if setup:
        setup(cfg)
    sec = _section(cfg, section_path)
    field = type(sec).model_fields[name]
    found = None
    for v in _candidates(getattr(sec, name), field.annotation):
        trial = ExperimentConfig()
        if setup:
            setup(trial)
        try:
            setattr(_section(trial, section_path), name, v)
            obj = builder(trial, world)
        except (ValidationError, ValueError, KeyError):  # invalid, or the part is off
            continue
        if obj is not None:
            found = v, obj
            if _state(obj) != base:
                break
    return found


@pytest.fixture(scope="module")
def world():
    with SimWorld({}, rng=np.random.default_rng(0)) as w:
        yield w


@pytest.mark.parametrize(("section_path", "builder", "setup"), PAIRS,
                         ids=[f"{p}-{i}" for i, (p, _, _) in enumerate(PAIRS)])
def test_a_config_field_feeds_the_library_field_of_its_own_name(section_path, builder, setup,
                                                                world):
    cfg = ExperimentConfig()
    if setup:
        setup(cfg)
    base = _state(builder(cfg, world))
    assert base, f"{section_path}: nothing to compare"
    sec = _section(cfg, section_path)
    renamed, unfed, traced = [], [], 0
    for name, field in type(sec).model_fields.items():
        if isinstance(field.annotation, type) and issubclass(field.annotation, BaseModel):
            continue  # a subsection: a pair of its own
        got = _perturbed(section_path, name, builder, setup, world, base)
        if got is None:
            continue
        value, obj = got
        new = _state(obj)
        changed = {k for k in base if new.get(k) != base[k]}
        allowed = {name, _unit_peer(name)} | TIES.get((section_path, name), set())
        for k in changed:
            leaf = k.rsplit(".", 1)[-1]
            if leaf not in allowed:
                renamed.append(f"{section_path}.{name} feeds {k}")
            elif leaf != name and leaf == _unit_peer(name):
                assert new[k] == pytest.approx(math.radians(value)), (name, k)
        shared = [k for k in base if k.rsplit(".", 1)[-1] == name
                  and section_path.endswith(k.rpartition(".")[0])]
        if shared and not changed & set(shared):
            unfed.append(f"{section_path}.{name} does not reach {shared}")
        traced += bool(changed)
    assert traced >= 1, f"{section_path}: no field reaches the built object"
    assert not renamed, "renamed between config and library:\n" + "\n".join(renamed)
    assert not unfed, "\n".join(unfed)


def test_mirrors_rename_only_angle_units():
    """A declared rename is a unit conversion (``_deg`` config, ``_rad`` library) with
    its default conversion given; nothing else may be renamed."""
    for m in MIRRORS:
        for cfg_name, lib_name in m.rename.items():
            assert lib_name == _unit_peer(cfg_name) != cfg_name, (m.section, cfg_name, lib_name)
            assert cfg_name in m.to_config, (m.section, cfg_name)


def test_every_mirrored_section_is_traced():
    traced = {p for p, _, _ in PAIRS}
    assert {m.section for m in MIRRORS} <= traced
