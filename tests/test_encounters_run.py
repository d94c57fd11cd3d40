"""Encounter library and the prediction switch, end to end (reduced settings).

Every encounter config builds and runs a short session; the patrol encounter
runs with each prediction model: none predicts nothing, only markov learns the
route. (That the learned route changes what the robot does is not asserted: at
these settings neither model predicts a collision on this encounter yet -- see
the issue 13 note.)
"""

from __future__ import annotations

from pathlib import Path

import pytest

from apfnav.config import load_config
from apfnav.session import Session

ROOT = Path(__file__).resolve().parents[1]
ENCOUNTERS = sorted((ROOT / "configs" / "encounters").glob("*.yaml"))
TINY = ["robot.kinect.width=80", "robot.kinect.height=60", "output.plot=false"]


@pytest.mark.slow
@pytest.mark.parametrize("path", ENCOUNTERS, ids=lambda p: p.stem)
def test_every_encounter_runs(path):
    cfg = load_config(path, [*TINY, "session.timeout_s=2"])
    s = Session(cfg, None, progress=False).run().summary
    assert s["end_reason"] in ("timeout", "goal_reached", "collision")
    assert s["time_s"] >= 2.0 and s["ticks"] > 0
    assert s["ground_truth"] is True


@pytest.mark.slow
def test_prediction_models_differ_on_the_patrol_encounter():
    path = ROOT / "configs" / "encounters" / "patrol_learned.yaml"
    out = {}
    for model in ("markov", "cv", "none"):
        cfg = load_config(path, ["robot.kinect.width=160", "robot.kinect.height=120",
                                 "output.plot=false",
                                 f"tracking.prediction.model={model}"])
        out[model] = Session(cfg, None, progress=False).run().summary
    # none predicts nothing; only the Markov model learns the patrol route
    assert out["none"]["predicted_collisions"] == 0
    assert out["none"]["tracking"]["markov_transitions_learned"] == 0
    assert out["cv"]["tracking"]["markov_transitions_learned"] == 0
    assert out["markov"]["tracking"]["markov_transitions_learned"] > 0
    assert out["markov"]["tracking"]["markov_cells_visited"] > 0
