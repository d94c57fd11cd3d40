"""``apfnav drive``: the scripted square drive end to end."""

import json

from apfnav.cli import main


def test_drive_square_writes_json_and_plot(tmp_path, capsys):
    out = tmp_path / "drive"
    assert main(["drive", "--out", str(out), "--seed", "2"]) == 0
    summary = json.loads((out / "drive.json").read_text())
    assert (out / "drive.png").stat().st_size > 1000
    assert len(summary["legs"]) == 4 and summary["collisions"] == 0
    assert summary["seed"] == 2
    # a 1 m square: back near the start, odometry within a few cm of the truth
    last = summary["legs"][-1]
    assert abs(last["truth"][0]) < 0.1 and abs(last["truth"][1]) < 0.1
    assert summary["final_position_error_m"] < 0.05
    assert summary["distance_m"] > 4.0
    printed = capsys.readouterr().out
    assert "pos err" in printed and "final:" in printed


def test_drive_same_seed_same_result(tmp_path):
    runs = []
    for name in ("a", "b"):
        assert main(["drive", "--out", str(tmp_path / name), "--seed", "5", "--side-m", "0.5"]) == 0
        runs.append(json.loads((tmp_path / name / "drive.json").read_text())["legs"])
    assert runs[0] == [dict(leg) for leg in runs[1]]


def test_drive_bad_input_exit_2(tmp_path, capsys):
    assert main(["drive", "--out", str(tmp_path), "--side-m", "-1"]) == 2
    assert "--side-m" in capsys.readouterr().err


def test_drive_with_camera_reports_frames(tmp_path):
    out = tmp_path / "cam"
    assert main(["drive", "--out", str(out), "--camera", "--camera-size", "80x60"]) == 0
    summary = json.loads((out / "drive.json").read_text())
    cam = summary["camera"]
    assert cam["renderer"] == "prism" and cam["size"] == [80, 60]
    # one frame per 1/30 s of simulated time, t = 0 included
    assert cam["frames"] == int(round(summary["time_s"] * 30))
    assert 0.3 < cam["mean_valid_fraction"] <= 1.0          # walls and floor in range
