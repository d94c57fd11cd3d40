"""Experiment config: bundled configs validate, bad configs fail with file, line and key."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from apfnav.config import ExperimentConfig, load_config
from apfnav.errors import InputError

CONFIGS = sorted((Path(__file__).resolve().parents[1] / "configs").glob("*.yaml"))
SPEC_KEYS = {"walls", "boxes", "cylinders", "occupancy", "movers", "robot_start"}


def write(tmp_path: Path, text: str, name: str = "exp.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_the_scenario_library_is_complete():
    names = {p.stem for p in CONFIGS}
    assert {"demo", "u_trap", "narrow_passage", "crossing", "patrol", "changing",
            "unknown_map", "serial_hil"} <= names


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_bundled_config_validates(path: Path):
    assert path.read_text().startswith("# "), "each config opens with a comment"
    cfg = load_config(path)
    spec = cfg.world_spec()
    assert set(spec) == SPEC_KEYS
    grid = cfg.static_grid()
    w, h = cfg.size_m
    assert grid.shape == (round(h / cfg.world.resolution_m), round(w / cfg.world.resolution_m))
    # start and goals are free in the rasterised ground truth
    for xy in [cfg.session.start.xy_m, *cfg.goals]:
        col, row = grid.world_to_cell(np.array(xy))
        assert not grid.occupied[row, col]
    json.dumps(cfg.to_dict())  # summary.json-able


def test_five_line_config_and_empty_config(tmp_path):
    five = write(tmp_path, "world:\n  size_m: [6, 4]\nsession:\n"
                 "  start: {xy_m: [1, 1], yaw_rad: 0}\n  goal_xy_m: [5, 3]\n")
    cfg = load_config(five)
    assert cfg.size_m == (6.0, 4.0) and cfg.goals == [(5.0, 3.0)]
    assert cfg.session.control_rate_hz == 30 and cfg.robot.radius_m == 0.18
    empty = load_config(write(tmp_path, "", "empty.yaml"))
    assert empty.size_m == (8.0, 6.0) and empty.goals == [(7.0, 5.0)]
    assert empty.model_dump() == ExperimentConfig().model_dump()


def test_docs_minimal_example_validates(tmp_path):
    doc = (Path(__file__).resolve().parents[1] / "docs" / "config.md").read_text()
    block = doc.split("```yaml\n", 1)[1].split("```", 1)[0]
    assert len(block.strip().splitlines()) == 5
    load_config(write(tmp_path, block))


BAD = [
    # (yaml, overrides, line or None for --set, key path, message fragment)
    ("nav:\n  max_sped_m_s: 0.3\n", [], 2, "nav.max_sped_m_s",
     "unknown key, did you mean max_speed_m_s?"),
    ("sesion:\n  seed: 1\n", [], 1, "sesion", "did you mean session?"),
    ("world:\n  boxes:\n    - {center_m: [2, 2], sise_m: [1, 1, 1]}\n", [], 3,
     "world.boxes.0.sise_m", "did you mean size_m?"),
    ("session:\n  seed: 0\n  timeout_s: soon\n", [], 3, "session.timeout_s",
     "valid number"),
    ("robot:\n  kinect:\n    rate_hz: -30\n", [], 3, "robot.kinect.rate_hz", "greater than 0"),
    ("robot:\n  kinect:\n    rate_hz: 7\n", [], 3, "robot.kinect.rate_hz", "does not divide"),
    ("session:\n  control_rate_hz: 7\n", [], 2, "session.control_rate_hz",
     "does not divide the 240 Hz"),
    ("nav:\n  max_speed_m_s: 0\n", [], 2, "nav.max_speed_m_s", "greater than 0"),
    ("world:\n  size_m: [8, 6]\nsession:\n  goal_xy_m: [9.5, 1]\n", [], 4,
     "session.goal_xy_m", "outside the world"),
    ("world:\n  boxes:\n    - {name: desk, center_m: [2, 2], size_m: [1, 1, 1]}\n"
     "session:\n  start:\n    xy_m: [2.1, 2.0]\n", [], 6, "session.start.xy_m",
     "box 'desk'"),
    ("world:\n  movers:\n    - waypoints_m: [[1, 1], [2, 2]]\n      mode: bounce\n", [], 4,
     "world.movers.0.mode", "'loop', 'pingpong' or 'once'"),
    ("world:\n  movers:\n    - waypoints_m: [[1, 1]]\n", [], 3, "world.movers.0.waypoints_m",
     "at least 2"),
    ("world:\n  boxes:\n    - {name: desk, center_m: [4, 3], size_m: [1, 1, 1]}\n  movers:\n"
     "    - {radius_m: 0.3, waypoints_m: [[2, 2.4], [6, 2.4]]}\n", [], 5,
     "world.movers.0.waypoints_m", "would pass through box 'desk'"),
    ("world:\n  changes:\n    - {at_s: 3, remove: dor}\n  walls:\n"
     "    - {name: door, start_m: [4, 0], end_m: [4, 1]}\n", [], 3,
     "world.changes.0.remove", "did you mean door?"),
    ("world:\n  changes:\n    - at_s: 3\n", [], 3, "world.changes.0", "exactly one of"),
    ("driver:\n  kind: serial\n", [], 1, "driver.serial.port", "required when"),
    ("robot:\n  kinect:\n    range_min_m: 4\n    range_max_m: 1\n", [], 2, "robot.kinect",
     "range_min_m (4.0) must be < range_max_m"),
    ("session:\n  start: {xy_m: [1]}\n", [], 2, "session.start.xy_m", "too few items"),
    ("nav: 3\n", [], 1, "nav", "Input should be a valid dictionary"),
    ("nav:\n  g: 1\n", ["nav.max_sped_m_s=0.4"], None, "nav.max_sped_m_s",
     "unknown key, did you mean max_speed_m_s?"),
    ("nav:\n  g: 1\n", ["session.control_rate_hz=50"], None, "session.control_rate_hz",
     "does not divide"),
    ("nav:\n  g: 1\n", ["nav.g=fast"], None, "nav.g", "valid number"),
    ("nav:\n  g: 1\n", ["nav.g"], None, "nav.g", "expected key.path=value"),
    ("nav:\n  g: 1\n", ["nav.g.x=1"], None, "nav.g.x", "is a value, not a section"),
]


@pytest.mark.parametrize("text,overrides,line,key,fragment", BAD,
                         ids=[f"{i}-{c[3]}" for i, c in enumerate(BAD)])
def test_bad_config_names_file_line_and_key(tmp_path, text, overrides, line, key, fragment):
    path = write(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_config(path, overrides)
    msg = str(info.value)
    assert isinstance(info.value, ValueError)
    assert fragment in msg, msg
    if line is None:
        assert f"--set {key}" in msg, msg
    else:
        assert f"{path}:{line}: {key}:" in msg, msg


def test_several_errors_one_message_in_file_order(tmp_path):
    path = write(tmp_path, "nav:\n  g: -1\n  gamma: x\nsession:\n  seed: -3\n")
    with pytest.raises(InputError) as info:
        load_config(path)
    lines = str(info.value).splitlines()
    assert [ln.split(": ")[0] for ln in lines] == [f"{path}:2", f"{path}:3", f"{path}:5"]
    assert [ln.split(": ")[1] for ln in lines] == ["nav.g", "nav.gamma", "session.seed"]


def test_yaml_syntax_error_duplicate_key_and_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"exp\.yaml:3: invalid YAML"):
        load_config(write(tmp_path, "nav:\n  g: 1\n  gamma: : 2\n"))
    with pytest.raises(InputError, match=r"exp\.yaml:3: nav\.g: duplicate key \(first on line 2"):
        load_config(write(tmp_path, "nav:\n  g: 1\n  g: 2\n"))
    with pytest.raises(InputError, match="no such config file"):
        load_config(tmp_path / "nope.yaml")
    with pytest.raises(InputError, match="must be a mapping"):
        load_config(write(tmp_path, "- 1\n- 2\n"))


def test_overrides_apply_before_validation(tmp_path):
    path = write(tmp_path, "world:\n  movers:\n    - waypoints_m: [[1, 1], [3, 1]]\n")
    cfg = load_config(path, ["nav.max_speed_m_s=0.3", "world.movers.0.speed_m_s=0.9",
                             "session.goal_xy_m=[6, 4]", "world.knowledge=unknown",
                             "avoidance.enabled=false"])
    assert cfg.nav.max_speed_m_s == 0.3
    assert cfg.world.movers[0].speed_m_s == 0.9
    assert cfg.goals == [(6.0, 4.0)]
    assert cfg.world.knowledge.mode == "unknown"
    assert cfg.avoidance.enabled is False
    with pytest.raises(InputError, match=r"--set world\.movers\.3\.speed_m_s: no item 3"):
        load_config(path, ["world.movers.3.speed_m_s=1"])


def test_cross_checks_speed_and_lead_time(tmp_path):
    with pytest.raises(InputError, match=r":2: nav\.max_speed_m_s: .*top speed 0\.7 m/s"):
        load_config(write(tmp_path, "nav:\n  max_speed_m_s: 0.6\n"))  # 0.6 x 1.4 > 0.7
    with pytest.raises(InputError, match=r":2: avoidance\.lead_time_s: .*horizon"):
        load_config(write(tmp_path, "avoidance:\n  lead_time_s: 9\n"))
    with pytest.raises(InputError, match=r":3: session\.start\.xy_m: .*perimeter wall"):
        load_config(write(tmp_path, "session:\n  start:\n    xy_m: [0.2, 3]\n"))


def test_dump_round_trips(tmp_path):
    cfg = load_config(CONFIGS[0])
    d = cfg.to_dict()
    d.pop("source")
    again = ExperimentConfig.model_validate(d)
    assert again.model_dump() == cfg.model_dump()


def test_world_spec_and_static_grid_known_answers(tmp_path):
    path = write(tmp_path, "world:\n  size_m: [4, 3]\n  enclose: false\n  resolution_m: 0.05\n"
                 "  boxes:\n    - {center_m: [2.0, 1.5], size_m: [1.0, 0.5, 0.7]}\n"
                 "  cylinders:\n    - {center_m: [0.6, 2.4], radius_m: 0.3}\n"
                 "session:\n  start: {xy_m: [0.5, 0.5]}\n  goal_xy_m: [3.5, 2.5]\n")
    cfg = load_config(path)
    spec = cfg.world_spec()
    assert spec["walls"] == [] and spec["occupancy"] is None
    assert spec["boxes"] == [{"center_m": [2.0, 1.5], "size_m": [1.0, 0.5, 0.7], "yaw_rad": 0.0}]
    assert spec["robot_start"] == {"xy_m": [0.5, 0.5], "yaw_rad": 0.0}
    g = cfg.static_grid()
    assert g.shape == (60, 80)
    # box: 1.0 x 0.5 m = 20 x 10 cells (centres strictly inside), placed by nav.grid convention
    box = g.occupied.copy()
    box[:, :30] = False
    assert box.sum() == 200
    rows, cols = np.nonzero(box)
    assert (cols.min(), cols.max()) == (30, 49)
    assert (rows.min(), rows.max()) == (25, 34)  # y in [1.25, 1.75] -> rows 60-35 .. 60-26
    # cylinder: area pi r^2 within 5 %
    cyl = g.occupied[:, :30].sum() * 0.05 ** 2
    assert cyl == pytest.approx(math.pi * 0.3 ** 2, rel=0.05)


def test_enclosure_is_four_walls_inside_the_world():
    cfg = ExperimentConfig()
    walls = cfg.world_spec()["walls"]
    assert len(walls) == 4
    g = cfg.static_grid()
    assert g.occupied[0, :].all() and g.occupied[-1, :].all()
    assert g.occupied[:, 0].all() and g.occupied[:, -1].all()
    assert not g.occupied[2:-2, 2:-2].any()  # 0.1 m walls = 2 cells at 0.05 m


def test_scheduled_change_closes_the_door():
    cfg = load_config(next(p for p in CONFIGS if p.stem == "changing"))
    (ch,) = cfg.scheduled_changes()
    assert ch["at_s"] == 4.0 and ch["action"] == "add" and ch["kind"] == "box"
    assert ch["spec"]["center_m"] == [4.0, 1.7]
    before, after = cfg.static_grid(), cfg.static_grid(t_s=5.0)
    door = before.world_to_cell(np.array([4.0, 1.7]))
    assert not before.occupied[door[1], door[0]]
    assert after.occupied[door[1], door[0]]
    assert cfg.static_grid(t_s=3.9).occupied.sum() == before.occupied.sum()


def test_remove_change_indexes_world_spec(tmp_path):
    path = write(tmp_path, "world:\n  walls:\n    - {start_m: [2, 0], end_m: [2, 2]}\n"
                 "    - {name: door, start_m: [4, 0], end_m: [4, 2]}\n"
                 "  changes:\n    - {at_s: 1, remove: door}\n")
    cfg = load_config(path)
    (ch,) = cfg.scheduled_changes()
    walls = cfg.world_spec()["walls"]
    assert ch["action"] == "remove" and walls[ch["index"]]["start_m"] == [4.0, 0.0]
    door = cfg.static_grid().world_to_cell(np.array([4.0, 1.0]))
    assert cfg.static_grid().occupied[door[1], door[0]]
    assert not cfg.static_grid(t_s=2.0).occupied[door[1], door[0]]


def test_knowledge_modes(tmp_path):
    text = ("world:\n  boxes:\n" + "".join(
        f"    - {{name: b{i}, center_m: [{1.5 + i}, 3.0], size_m: [0.4, 0.4, 0.5]}}\n"
        for i in range(5)) + "  knowledge: {mode: partial, fraction: 0.4}\n")
    cfg = load_config(write(tmp_path, text))
    full = cfg.static_grid().occupied.sum()
    perim = load_config(write(tmp_path, "world: {}\n", "e.yaml")).static_grid().occupied.sum()
    box_cells = (full - perim) // 5
    k1 = cfg.known_grid(np.random.default_rng(7)).occupied
    k2 = cfg.known_grid(np.random.default_rng(7)).occupied
    assert (k1 == k2).all()
    assert k1.sum() == perim + 2 * box_cells
    named = load_config(write(tmp_path, text), ["world.knowledge.objects=[b1, b3]"])
    kn = named.known_grid().occupied
    b1 = named.static_grid().world_to_cell(np.array([2.5, 3.0]))
    b2 = named.static_grid().world_to_cell(np.array([3.5, 3.0]))
    assert kn[b1[1], b1[0]] and not kn[b2[1], b2[0]]
    unknown = load_config(write(tmp_path, text), ["world.knowledge=unknown"])
    assert not unknown.known_grid().occupied.any()
    with pytest.raises(InputError, match=r"--set world\.knowledge\.objects: "
                       r"world\.knowledge\.objects\.0: .*did you mean b1"):
        load_config(write(tmp_path, text), ["world.knowledge.objects=[bb1]"])


def test_map_file_relative_to_config(tmp_path):
    pytest.importorskip("nav.maps")
    occ = np.zeros((40, 60), bool)
    occ[10:30, 30] = True
    (tmp_path / "maps").mkdir()
    np.save(tmp_path / "maps" / "room.npy", occ)
    cfg = load_config(write(tmp_path, "world:\n  resolution_m: 0.1\n  enclose: false\n"
                            "  map: {file: maps/room.npy}\n"
                            "session:\n  start: {xy_m: [1, 1]}\n  goal_xy_m: [5, 3]\n"))
    assert cfg.size_m == (6.0, 4.0)
    spec = cfg.world_spec()
    assert spec["occupancy"]["cells"].shape == (40, 60)
    assert spec["occupancy"]["resolution_m"] == 0.1
    g = cfg.static_grid()
    assert (g.occupied == occ).all()
    with pytest.raises(InputError, match=r":4: world\.map\.file: no such map file"):
        load_config(write(tmp_path, "world:\n  resolution_m: 0.1\n  map:\n    file: nope.npy\n",
                          "m.yaml"))
    with pytest.raises(InputError, match=r"session\.goal_xy_m: .*map file"):
        load_config(write(tmp_path, "world:\n  resolution_m: 0.1\n  enclose: false\n"
                          "  map: {file: maps/room.npy}\n"
                          "session:\n  start: {xy_m: [1, 1]}\n  goal_xy_m: [3.05, 2]\n",
                          "g.yaml"))


def test_params_for_nav_pieces():
    cfg = load_config(CONFIGS[0], ["nav.max_speed_m_s=0.3", "avoidance.speed_scale_min=0.5"])
    assert cfg.controller_params().max_speed_m_s == 0.3
    assert cfg.controller_params().robot_radius_m == cfg.robot.radius_m
    assert cfg.avoidance_params().speed_scale_min == 0.5
    cm = cfg.make_costmap()
    assert cm.shape == cfg.static_grid().shape
    assert (cm.occupied == cfg.known_grid().occupied).all()


def test_session_loop_shorthands():
    cfg = load_config(CONFIGS[0])
    assert cfg.session.goal_list() == cfg.goals
    assert ExperimentConfig().session.goal_list() == [(7.0, 5.0)]


@pytest.mark.parametrize("name", ["demo", "u_trap", "changing"])
def test_static_grid_matches_the_simulated_world(name):
    """The rasterised ground truth and the PyBullet world built from world_spec()
    hold the same obstacles (cell centres inside the simulator's exact prisms)."""
    from apfnav.robot.sim_world import SimWorld

    cfg = load_config(next(p for p in CONFIGS if p.stem == name), ["world.movers=[]"])
    grid = cfg.static_grid()
    cols, rows = np.meshgrid(np.arange(grid.cols), np.arange(grid.rows))
    xy = grid.cell_to_world(np.stack([cols, rows], axis=-1))
    with SimWorld(cfg.world_spec(), rng=cfg.rng()) as world:
        boxes, cyls = world.prisms()
    inside = np.zeros(grid.shape, bool)
    for cx, cy, hx, hy, yaw, _ in boxes:
        c, s = math.cos(yaw), math.sin(yaw)
        q = xy - [cx, cy]
        inside |= (np.abs(q[..., 0] * c + q[..., 1] * s) <= hx + 1e-9) & (
            np.abs(-q[..., 0] * s + q[..., 1] * c) <= hy + 1e-9)
    for cx, cy, r, _ in cyls:
        inside |= np.hypot(xy[..., 0] - cx, xy[..., 1] - cy) <= r + 1e-9
    assert (inside == grid.occupied).all()


def test_params_for_tracking_pieces():
    from apfnav.tracking.detect import DetectorParams
    from apfnav.tracking.markov import MarkovPredictor
    from apfnav.tracking.tracker import MultiTargetTracker, TrackerParams

    cfg = load_config(CONFIGS[0], ["tracking.tracker.delete_misses=7",
                                   "tracking.detector.height_max_m=1.5",
                                   "robot.kinect.width=320", "robot.kinect.height=240",
                                   "robot.kinect.stride=1"])
    tp = cfg.tracker_params()
    assert isinstance(tp, TrackerParams) and tp.delete_misses == 7
    MultiTargetTracker(tp)
    dp = cfg.detector_params()
    assert isinstance(dp, DetectorParams) and dp.height_max_m == 1.5
    assert dp.fx_px == pytest.approx(160 / math.tan(math.radians(57 / 2)))
    pred = MarkovPredictor(**cfg.predictor_kwargs())
    assert pred is not None
    # default stride: about 160 columns, and the detector's focal length follows it
    auto = load_config(CONFIGS[0], ["robot.kinect.width=640", "robot.kinect.height=480"])
    assert auto.robot.kinect.effective_stride == 4
    assert auto.detector_params().fx_px == pytest.approx(
        320 / math.tan(math.radians(57 / 2)) / 4)


def test_movers_faster_than_the_predictor_are_rejected(tmp_path):
    path = write(tmp_path, "world:\n  movers:\n    - waypoints_m: [[1, 3], [6, 3]]\n"
                 "      speed_m_s: 1.5\n")
    with pytest.raises(InputError, match=r":4: world\.movers\.0\.speed_m_s: .*max_speed_m_s"):
        load_config(path)
    cfg = load_config(path, ["tracking.prediction.max_speed_m_s=1.6",
                             "tracking.prediction.step_s=0.125"])
    assert cfg.world.movers[0].speed_m_s == 1.5
    with pytest.raises(InputError, match=r"tracking\.prediction: cell_m / step_s = 1 m/s"):
        load_config(path, ["tracking.prediction.max_speed_m_s=1.6"])
