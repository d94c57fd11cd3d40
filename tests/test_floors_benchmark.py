"""benchmarks/floors.py's split of a run's heading change into look turns, the turns
back after them, and the rest, on synthetic logs with known answers."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from testkit import load_benchmark


def _floors():
    return load_benchmark("floors")


def _write(path: Path, ticks: list[tuple[float, float, float, float, str]]) -> Path:
    """ticks: (t, x, y, yaw, cmd_source) -> a log.jsonl with those true poses."""
    with path.open("w", encoding="utf-8") as f:
        for t, x, y, yaw, src in ticks:
            f.write(json.dumps({"t": t, "pose_true": [x, y, yaw], "cmd": [0.0, 0.0],
                                "cmd_source": src}) + "\n")
    return path


def test_look_turns_the_turn_back_and_the_driving_are_told_apart(tmp_path: Path) -> None:
    fl = _floors()
    dt, w = 1 / 30, math.radians(3.0)
    ticks, t, yaw, x = [], 0.0, 0.0, 0.0
    for _ in range(30):  # a look: +90 degrees in place
        ticks.append((t, x, 0.0, yaw, "look"))
        t, yaw = t + dt, yaw + w
    for _ in range(30):  # the controller turns back -90 degrees while driving 0.3 m
        ticks.append((t, x, 0.0, yaw, "controller"))
        t, yaw, x = t + dt, yaw - w, x + 0.01
    for _ in range(15):  # then a corner: -45 degrees more, also against the look's
        ticks.append((t, x, 0.0, yaw, "controller"))  # turn, but beyond its size
        t, yaw, x = t + dt, yaw - w, x + 0.01
    ticks.append((t, x, 0.0, yaw, "controller"))
    s = fl.turn_split(_write(tmp_path / "log.jsonl", ticks))
    assert s["total_rad"] == pytest.approx(math.radians(90 + 90 + 45))
    assert s["look_rad"] == pytest.approx(math.radians(90))
    assert s["return_rad"] == pytest.approx(math.radians(90))
    assert s["length_m"] == pytest.approx(0.45)


def test_the_turn_back_is_only_looked_for_within_return_s(tmp_path: Path) -> None:
    fl = _floors()
    dt, w = 1 / 30, math.radians(3.0)
    ticks, t, yaw = [], 0.0, 0.0
    for _ in range(30):
        ticks.append((t, 0.0, 0.0, yaw, "look"))
        t, yaw = t + dt, yaw + w
    for _ in range(int((fl.RETURN_S + 1.0) / dt)):  # the robot waits, then turns:
        ticks.append((t, 0.0, 0.0, yaw, "controller"))  # that is no turn back
        t += dt
    for _ in range(30):
        ticks.append((t, 0.0, 0.0, yaw, "controller"))
        t, yaw = t + dt, yaw - w
    ticks.append((t, 0.0, 0.0, yaw, "controller"))
    s = fl.turn_split(_write(tmp_path / "log.jsonl", ticks))
    assert s["look_rad"] == pytest.approx(math.radians(90))
    assert s["return_rad"] == 0.0
    assert fl.turn_split(tmp_path / "missing.jsonl") is None
