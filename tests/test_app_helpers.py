"""Known answers for the session's helpers: trajectory sampling, clearance, logs."""

import json

import numpy as np
import pytest
from apfnav.nav.grid import GridMap
from apfnav.nav.planner import polyline_length
from apfnav.robot.movers import MoverState

from apfnav.metrics import ClearanceProbe, PhaseTimer
from apfnav.outputs import JsonlLog, to_jsonable
from apfnav.trajectory import remaining_path, sample_along


def test_sample_along_constant_speed_and_stops_at_end():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    times, xy = sample_along(path, speed_m_s=0.5, step_s=0.5, horizon_s=5.0)
    assert len(times) == 11
    np.testing.assert_allclose(xy[2], [0.5, 0.0])   # t = 1 s, 0.5 m along
    np.testing.assert_allclose(xy[6], [1.0, 0.5])   # t = 3 s, 1.5 m: round the corner
    np.testing.assert_allclose(xy[-1], [1.0, 1.0])  # stays at the end


def test_remaining_path_starts_at_robot():
    wp = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    p = remaining_path(np.array([1.0, 0.1]), wp, 1)
    np.testing.assert_allclose(p, [[1.0, 0.1], [2.0, 0.0], [2.0, 2.0]])
    assert polyline_length(p) == pytest.approx(np.hypot(1.0, 0.1) + 2.0)


def test_sample_along_rejects_bad_step():
    with pytest.raises(ValueError, match="step_s"):
        sample_along(np.zeros((2, 2)), 1.0, 0.0, 1.0)


def test_clearance_to_wall_known_answer():
    # 10 cm cells, 4 m x 4 m, a wall filling column 30 (x in [3.0, 3.1) m).
    occ = np.zeros((40, 40), dtype=bool)
    occ[:, 30] = True
    probe = ClearanceProbe(GridMap(occ, 0.1, (0.0, 0.0)), robot_radius_m=0.2)
    # Robot centre at x = 2.05 (cell 20 centre): wall edge at 3.0 -> 0.95 m - radius.
    assert probe.static_clearance_m(np.array([2.05, 2.0])) == pytest.approx(0.75, abs=1e-9)
    movers = [MoverState(id=0, x_m=2.05, y_m=3.0, vx_m_s=0.0, vy_m_s=0.0, radius_m=0.25)]
    assert probe.mover_clearance_m(np.array([2.05, 2.0]), movers) == pytest.approx(0.55)


def test_phase_timer_table_rows():
    timer = PhaseTimer()
    for _ in range(3):
        with timer.phase("plan"):
            pass
        timer.end_tick()
    table = timer.table()
    assert set(table) == set(PhaseTimer.PHASES) | {"tick"}
    assert len(timer.ticks["plan"]) == 3
    assert table["sense"]["max_ms"] == 0.0


def test_jsonl_log_is_valid_after_each_line(tmp_path):
    path = tmp_path / "log.jsonl"
    log = JsonlLog(path)
    log.write({"t": np.float64(0.5), "xy": np.array([1.0, 2.0]), "bad": float("nan")})
    # Not closed yet: the line must already be on disk.
    lines = path.read_text().splitlines()
    assert json.loads(lines[0]) == {"t": 0.5, "xy": [1.0, 2.0], "bad": None}
    log.close()


def test_to_jsonable_nested():
    assert to_jsonable({"a": (np.int64(3), np.bool_(True))}) == {"a": [3, True]}


def test_splice_keeps_the_path_to_the_goal():
    from apfnav.nav.avoidance import ReplanWindow, splice_path

    path = np.array([[0.0, 0.0], [10.0, 0.0]])
    win = ReplanWindow((0, 0, 1, 1), np.zeros((0, 2), int), (5.0, 0.0), (0.0, 1.0), 1.0, 1.0,
                       entry_m=(4.0, 0.0), exit_m=(6.0, 0.0), entry_index=0, exit_index=1)
    out = splice_path(path, win, np.array([[4.0, 0.0], [5.0, 1.0], [6.0, 0.0]]))
    np.testing.assert_allclose(out[0], [0.0, 0.0])
    np.testing.assert_allclose(out[-1], [10.0, 0.0])  # the goal survives the splice
    assert [5.0, 1.0] in out.tolist()
