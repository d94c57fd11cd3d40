"""Map loaders (MovingAI .map/.scen, ROS map.yaml + PGM/PNG, .npy) and `apfnav plan`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from apfnav.nav.maps import load_map, load_scen, save_movingai

from apfnav.cli import main as cli_main

DATA = Path(__file__).parent / "data"


def test_movingai_map_terrain_and_shape(tmp_path):
    p = tmp_path / "t.map"
    p.write_text("type octile\nheight 3\nwidth 4\nmap\n.G@S\nOTW.\n....\n")
    g = load_map(p)
    assert g.shape == (3, 4)
    np.testing.assert_array_equal(g.occupied, [[0, 0, 1, 0], [1, 1, 1, 0], [0, 0, 0, 0]])


def test_movingai_roundtrip_and_bundled_fixture(tmp_path):
    occ = np.random.default_rng(0).random((7, 11)) < 0.3
    save_movingai(tmp_path / "r.map", occ)
    np.testing.assert_array_equal(load_map(tmp_path / "r.map").occupied, occ)
    u = load_map(DATA / "u_trap.map")
    assert u.shape == (40, 60) and u.occupied[20, 35] and not u.occupied[20, 28]


@pytest.mark.parametrize("text, match", [
    ("type octile\nheight 2\nwidth 3\nmap\n...\n..\n", r"t\.map:6: row has 2"),
    ("type octile\nheight 2\nwidth 3\nmap\n...\n.x.\n", r"t\.map:6: unknown terrain 'x'"),
    ("type octile\nheight 3\nwidth 3\nmap\n...\n", r"t\.map:5: expected 3 map rows"),
    ("type octile\nheight two\nwidth 3\nmap\n", r"t\.map: height/width"),
    ("type octile\nwidth 3\nmap\n", r"t\.map: header lacks 'height'"),
    ("type octile\nheight 1\n", r"t\.map: missing 'map'"),
])
def test_movingai_errors_name_file_and_line(tmp_path, text, match):
    p = tmp_path / "t.map"
    p.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_map(p)


def test_missing_and_unknown_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.map"):
        load_map(tmp_path / "nope.map")
    (tmp_path / "x.txt").write_text("")
    with pytest.raises(ValueError, match="unknown map format"):
        load_map(tmp_path / "x.txt")


def test_scen(tmp_path):
    p = tmp_path / "a.scen"
    p.write_text("version 1\n0\tu.map\t60\t40\t28\t20\t50\t20\t49.4558\n"
                 "3 u.map 60 40 1 2 3 4 2.8284\n")
    sc = load_scen(p)
    assert len(sc) == 2 and sc[0].start == (28, 20) and sc[0].goal == (50, 20)
    assert sc[0].optimal_length == pytest.approx(49.4558) and sc[1].bucket == 3
    p.write_text("version 1\n0\tu.map\t60\t40\t28\n")
    with pytest.raises(ValueError, match=r"a\.scen:2: expected 9 fields"):
        load_scen(p)


def _write_pgm(path: Path, img: np.ndarray) -> None:
    h, w = img.shape
    path.write_bytes(b"P5\n# comment\n%d %d\n255\n" % (w, h) + img.astype(np.uint8).tobytes())


def test_ros_yaml_pgm_thresholds_origin_negate(tmp_path):
    img = np.array([[254, 0, 205], [254, 254, 100]], dtype=np.uint8)  # free, occ, unknown
    _write_pgm(tmp_path / "m.pgm", img)
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm\nresolution: 0.05\norigin: [-1.0, 2.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    g = load_map(tmp_path / "m.yaml")
    assert g.resolution_m == 0.05 and g.origin_m == (-1.0, 2.0)
    # p = (255 - v)/255: 254 -> 0.004 free; 0 -> 1 occ; 205 -> 0.196 unknown; 100 -> 0.61
    np.testing.assert_array_equal(g.occupied, [[0, 1, 1], [0, 0, 1]])
    from apfnav.nav.maps import load_ros_yaml

    g2 = load_ros_yaml(tmp_path / "m.yaml", unknown_is_obstacle=False)
    np.testing.assert_array_equal(g2.occupied, [[0, 1, 0], [0, 0, 0]])
    (tmp_path / "n.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n"
                                     "negate: 1\n")
    np.testing.assert_array_equal(load_map(tmp_path / "n.yaml").occupied, [[1, 0, 1], [1, 1, 1]])


def test_ros_yaml_png_and_errors(tmp_path):
    from PIL import Image

    Image.fromarray(np.array([[255, 0]], dtype=np.uint8)).save(tmp_path / "m.png")
    (tmp_path / "m.yaml").write_text("image: m.png\nresolution: 1\norigin: [0, 0, 0]\n")
    np.testing.assert_array_equal(load_map(tmp_path / "m.yaml").occupied, [[0, 1]])
    (tmp_path / "bad.yaml").write_text("image: m.png\nresolution: -1\norigin: [0, 0, 0]\n")
    with pytest.raises(ValueError, match="bad.yaml: key 'resolution'"):
        load_map(tmp_path / "bad.yaml")
    (tmp_path / "noimg.yaml").write_text("image: zz.pgm\nresolution: 1\norigin: [0, 0, 0]\n")
    with pytest.raises(FileNotFoundError, match="noimg.yaml: key 'image'"):
        load_map(tmp_path / "noimg.yaml")
    (tmp_path / "syn.yaml").write_text("image: m.png\nresolution: [1\n")
    with pytest.raises(ValueError, match="syn.yaml:"):
        load_map(tmp_path / "syn.yaml")


def test_npy(tmp_path):
    a = np.array([[0, 1], [1, 0]])
    np.save(tmp_path / "g.npy", a)
    np.testing.assert_array_equal(load_map(tmp_path / "g.npy").occupied, a.astype(bool))
    np.save(tmp_path / "bad.npy", np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="bad.npy: expected a non-empty 2-D"):
        load_map(tmp_path / "bad.npy")
    np.save(tmp_path / "f.npy", np.array([[0.5, 0]]))
    with pytest.raises(ValueError, match="f.npy: expected a boolean"):
        load_map(tmp_path / "f.npy")


# --- apfnav plan ---------------------------------------------------------------------

def test_cli_plan_json_found(capsys):
    rc = cli_main(["plan", "--map", str(DATA / "u_trap.map"), "--start", "28,20",
                   "--goal", "50,20", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert set(out) == {"found", "waypoints", "length", "min_clearance", "time_ms", "planner"}
    assert out["found"] and out["planner"] == "midpoint"
    assert out["waypoints"][0] == [28, 20] and out["waypoints"][-1] == [50, 20]


def test_cli_plan_apf_fails_in_u_trap_and_plots(tmp_path, capsys):
    png = tmp_path / "p.png"
    rc = cli_main(["plan", "--map", str(DATA / "u_trap.map"), "--start", "28,20",
                   "--goal", "50,20", "--planner", "apf", "--json", "--plot", str(png)])
    out = json.loads(capsys.readouterr().out)
    assert rc == 1 and out["found"] is False and out["waypoints"] == []
    assert png.stat().st_size > 10_000


def test_cli_plan_no_path_is_exit_1(tmp_path, capsys):
    occ = np.zeros((10, 10), bool)
    occ[:, 5] = True
    np.save(tmp_path / "w.npy", occ)
    rc = cli_main(["plan", "--map", str(tmp_path / "w.npy"), "--start", "1,1",
                   "--goal", "8,8", "--planner", "astar"])
    assert rc == 1 and "no path" in capsys.readouterr().out


@pytest.mark.parametrize("args, msg", [
    (["--start", "35,20", "--goal", "50,20"], "--start 35,20 is inside an obstacle"),
    (["--start", "28,20", "--goal", "60,20"], "--goal (60, 20) is outside the 60x40 map"),
    (["--start", "28,20", "--goal", "50,20", "--robot-radius", "-1"], "--robot-radius"),
])
def test_cli_plan_bad_input_is_exit_2(capsys, args, msg):
    rc = cli_main(["plan", "--map", str(DATA / "u_trap.map"), *args])
    err = capsys.readouterr().err
    assert rc == 2 and msg in err and "Traceback" not in err


def test_cli_plan_unreadable_map_is_exit_2(tmp_path, capsys):
    rc = cli_main(["plan", "--map", str(tmp_path / "none.map"), "--start", "1,1",
                   "--goal", "2,2"])
    assert rc == 2 and "none.map" in capsys.readouterr().err


# --- bounded, validated inputs (issue 10) -----------------------------------------------

def test_loader_errors_are_map_errors_naming_the_file(tmp_path):
    from apfnav.nav.maps import MapError

    (tmp_path / "m0.pgm").write_bytes(b"P5 2 2 0\n\0\0\0\0")
    (tmp_path / "t.pgm").write_bytes(b"P2 3 2 255\n1 2 3 4\n")
    (tmp_path / "big.pgm").write_bytes(b"P5 2 2 100\n\0\0\0\xff")
    for name in ("m0", "t", "big"):
        (tmp_path / f"{name}.yaml").write_text(f"image: {name}.pgm\nresolution: 1\n"
                                               "origin: [0, 0, 0]\n")
    cases = [("m0.yaml", "m0.pgm: PGM maxval must be in [1, 65535], got 0"),
             ("t.yaml", "t.pgm: truncated PGM: 4 pixels, the header says 3x2"),
             ("big.yaml", "big.pgm: PGM pixel value 255 exceeds maxval 100")]
    for file, msg in cases:
        with pytest.raises(MapError) as info:
            load_map(tmp_path / file)
        assert msg in str(info.value)


def test_npy_header_checked_before_the_data_is_read(tmp_path):
    from apfnav.nav.maps import MapTooLarge

    # a header claiming 10^6 x 10^6 with no data behind it: refused from the header
    p = tmp_path / "huge.npy"
    with open(p, "wb") as f:
        np.lib.format.write_array_header_1_0(
            f, {"descr": "|b1", "fortran_order": False, "shape": (10**6, 10**6)})
    with pytest.raises(MapTooLarge, match=r"huge.npy: map of 1000000 x 1000000 = 1e\+12"):
        load_map(p)
    np.save(tmp_path / "obj.npy", np.array([[None]], dtype=object), allow_pickle=True)
    with pytest.raises(ValueError, match="obj.npy: expected a boolean"):
        load_map(tmp_path / "obj.npy")


def test_max_cells_limit_and_png_size_checked_from_header(tmp_path):
    from apfnav.nav.maps import MapTooLarge
    from PIL import Image

    Image.fromarray(np.zeros((30, 40), dtype=np.uint8)).save(tmp_path / "m.png")
    (tmp_path / "m.yaml").write_text("image: m.png\nresolution: 1\norigin: [0, 0, 0]\n")
    assert load_map(tmp_path / "m.yaml", max_cells=1200).shape == (30, 40)
    with pytest.raises(MapTooLarge, match="m.png: map of 40 x 30 = 1.2e\\+03 cells"):
        load_map(tmp_path / "m.yaml", max_cells=1199)
    save_movingai(tmp_path / "s.map", np.zeros((10, 10), bool))
    with pytest.raises(MapTooLarge, match="s.map"):
        load_map(tmp_path / "s.map", max_cells=50)
