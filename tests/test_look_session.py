"""Look before crossing, end to end, on one known encounter: a walker steps out of
a doorway onto the corridor (configs/encounters/doorway.yaml, seed 0, Kinect
160x120).

Without the look, the 57 degree camera never sees the walker: it comes out of the
door outside the view, stays at the constant bearing of a collision course, and
walks into the robot. With it on, the same encounter ends at the goal without
contact. Which look makes the difference is not asserted (the first, at the
start, also shifts the timing of the meeting); the rates over many seeds are
measured by benchmarks/encounters.py and reported in docs/benchmarks.md.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from apfnav.config import load_config
from apfnav.session import Session

ROOT = Path(__file__).resolve().parents[1]
DOORWAY = ROOT / "configs" / "encounters" / "doorway.yaml"
SMALL = ["robot.kinect.width=160", "robot.kinect.height=120", "output.plot=false",
         "session.seed=0"]


@pytest.mark.slow
def test_without_the_look_the_doorway_walker_hits_the_robot():
    cfg = load_config(DOORWAY, [*SMALL, "anticipation.look.enabled=false",
                                "session.stop_on_collision=true"])
    s = Session(cfg, None, progress=False).run().summary
    assert s["collisions"] >= 1
    assert s["looks"]["looks"] == 0


@pytest.mark.slow
def test_with_the_look_the_robot_gets_through_the_doorway_encounter():
    cfg = load_config(DOORWAY, SMALL)
    s = Session(cfg, None, progress=False).run().summary
    assert s["success"], (s["end_reason"], s["collisions"])
    assert s["collisions"] == 0
    events = s["looks"]["events"]
    assert s["looks"]["looks"] == len(events) >= 1
    assert all(e["arc_m"] >= 0.0 and len(e["point_m"]) == 2 for e in events)
