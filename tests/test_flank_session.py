"""Flank looks, end to end, on one known encounter: a fast walker crosses from the
blind flank (configs/encounters/cross_diagonal_flank.yaml, seed 0, Kinect 160x120).

The walker stands 2.8 m from the start, 48 degrees right of the heading, outside
the 57 degree view, then walks north-east across the route on a collision course:
at a constant bearing of about 90 degrees it never enters the view. Without the
flank looks the robot drives into it; with them the robot sees it (the first look
at the start finds it standing, later ones walking) and gives way. The rates over
seeds are measured by benchmarks/encounters.py (docs/benchmarks.md).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from apfnav.config import load_config
from apfnav.session import Session

ROOT = Path(__file__).resolve().parents[1]
FLANK = ROOT / "configs" / "encounters" / "cross_diagonal_flank.yaml"
SMALL = ["robot.kinect.width=160", "robot.kinect.height=120", "output.plot=false",
         "session.seed=0"]


@pytest.mark.slow
def test_without_flank_looks_the_flank_walker_hits_the_robot():
    cfg = load_config(FLANK, [*SMALL, "anticipation.flank.enabled=false",
                              "session.stop_on_collision=true"])
    s = Session(cfg, None, progress=False).run().summary
    assert s["collisions"] >= 1


@pytest.mark.slow
def test_with_flank_looks_the_robot_lets_the_flank_walker_pass():
    cfg = load_config(FLANK, [*SMALL, "anticipation.flank.enabled=true"])
    s = Session(cfg, None, progress=False).run().summary
    assert s["success"], (s["end_reason"], s["collisions"])
    assert s["collisions"] == 0
    # a look went well past the view's edge, to a flank
    assert s["looks"]["looks"] >= 2
