"""The session GIF: sampling rule, frame count and size read back from the file,
the robot drawn where the log says it is, bad logs rejected with the line named."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from apfnav.nav.grid import GridMap
from PIL import Image

from apfnav.animation import frame_pixel, read_log, sample_indices, write_gif

RATE_HZ = 30
START = (1.0, 1.5)
SPEED_M_S = 0.6  # along +x


def _room() -> GridMap:
    """8 m x 6 m at 0.05 m, one-cell walls all round, origin (0, 0), and a box
    over x in [1, 2] m, y in [5, 5.5] m (rows 10..19: row 0 is the top, y = 6 m)."""
    occ = np.zeros((120, 160), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[10:20, 20:40] = True
    return GridMap(occ, resolution_m=0.05, origin_m=(0.0, 0.0))


def _robot_xy(t: float) -> tuple[float, float]:
    return START[0] + SPEED_M_S * t, START[1]


def _write_log(path: Path, duration_s: float = 10.0, truth: bool = True) -> None:
    """A robot driving along y = 1.5 m at 0.6 m/s, one mover walking up x = 4 m
    at 0.5 m/s with its track, a collision at (5, 1.5) m predicted from 3 s to 5 s."""
    lines = []
    for k in range(int(round(duration_s * RATE_HZ)) + 1):
        t = k / RATE_HZ
        x, y = _robot_xy(t)
        my = 0.5 + 0.5 * t
        pred = ({"time_s": (6.7 - t), "point_m": [5.0, 1.5], "track_id": 1,
                 "probability": 0.7} if 3.0 <= t <= 5.0 else None)
        lines.append(json.dumps({
            "t": t,
            "pose_true": [x, y, 0.0] if truth else None,
            "pose_odom": [x + 0.02 * t, y - 0.01 * t, 0.01 * t],
            "cmd": [SPEED_M_S, 0.0], "speed_scale": 1.0 if pred is None else 0.5,
            "waypoint": [7.0, 1.5], "goal_index": 0,
            "tracks": [[1, 4.0, my + 0.03, 0.0, 0.5]] if t >= 1.0 else [],
            "predicted_collision": pred, "collisions": 0,
            "movers_true": [[10, 4.0, my, 0.25]],
        }))
    path.write_text("\n".join(lines) + "\n")


def _rgb(im: Image.Image, frame: int, px: tuple[int, int]) -> np.ndarray:
    im.seek(frame)
    return np.asarray(im.convert("RGB"), dtype=int)[px[1], px[0]]


# ---------------------------------------------------------------- sampling
def test_sampling_30hz_log_at_5fps_takes_every_sixth_line():
    t = np.arange(301) / 30.0  # 10 s at 30 Hz
    idx, period = sample_indices(t, fps=5)
    assert period == pytest.approx(0.2)
    assert len(idx) == 51
    np.testing.assert_array_equal(idx, np.arange(0, 301, 6))


def test_sampling_appends_the_final_line_and_honours_speedup():
    t = np.arange(304) / 30.0  # ends at 10.1 s, between two frame times
    idx, _ = sample_indices(t, fps=5)
    assert len(idx) == 52 and idx[-2] == 300 and idx[-1] == 303
    idx, period = sample_indices(np.arange(301) / 30.0, fps=5, speedup=2.0)
    assert period == pytest.approx(0.4)
    np.testing.assert_array_equal(idx, np.arange(0, 301, 12))


def test_sampling_caps_frames_and_still_spans_the_session():
    t = np.arange(301) / 30.0
    idx, period = sample_indices(t, fps=30, max_frames=50)
    assert len(idx) == 50 and idx[0] == 0 and idx[-1] == 300
    assert period == pytest.approx(10.0 / 49)
    assert np.all(np.diff(idx) > 0)


def test_sampling_a_sparse_log_uses_each_line_once():
    t = np.arange(11) * 0.5  # 2 Hz log, GIF at 10 fps
    idx, _ = sample_indices(t, fps=10)
    np.testing.assert_array_equal(idx, np.arange(11))


@pytest.mark.parametrize("kw", [{"fps": 0}, {"speedup": 0.0}, {"speedup": math.nan},
                                {"max_frames": 1}])
def test_sampling_rejects_bad_parameters(kw):
    name = next(iter(kw))
    with pytest.raises(ValueError, match=name):
        sample_indices(np.arange(3.0), **kw)


# ---------------------------------------------------------------- the GIF
def test_gif_frames_size_and_robot_position(tmp_path):
    log = tmp_path / "log.jsonl"
    _write_log(log)
    grid = _room()
    out = tmp_path / "sub" / "session.gif"
    n = write_gif(log, grid, out, fps=5, goals_xy=[(7.0, 4.5)])
    assert n == 51
    im = Image.open(out)
    assert im.n_frames == 51
    assert im.size == (512, 384)  # 6.4 x 4.8 in at 80 dpi
    assert im.info["duration"] == 200  # ms per frame at 5 fps

    # a point on the disc off its centre line (the white heading line and the
    # black path run along y = 1.5 m)
    off = np.array([-0.08, 0.08])
    end_px = frame_pixel(grid, np.add(_robot_xy(10.0), off))
    start_px = frame_pixel(grid, np.add(START, off))
    first_end, last_end = _rgb(im, 0, end_px), _rgb(im, 50, end_px)
    assert np.abs(first_end - last_end).sum() > 150  # the robot moved there
    assert np.all(first_end > 240)  # free floor, nothing drawn yet: white
    # robot disc: tab:blue (31, 119, 180) at alpha 0.85 over white
    blue = 0.85 * np.array([31, 119, 180]) + 0.15 * 255
    np.testing.assert_allclose(last_end, blue, atol=20)
    np.testing.assert_allclose(_rgb(im, 0, start_px), blue, atol=20)
    # the map's placement: the left wall and the box near the top are drawn dark,
    # the box's mirror image about y = 3 m is free floor
    assert np.all(_rgb(im, 0, frame_pixel(grid, (0.025, 3.0))) < 100)
    assert np.all(_rgb(im, 0, frame_pixel(grid, (1.5, 5.25))) < 100)
    assert np.all(_rgb(im, 0, frame_pixel(grid, (1.5, 0.75))) > 240)
    # the mover (grey disc) at x = 4 m: at y = 0.5 m in frame 0, y = 5.5 m at the end
    grey = np.array(_rgb(im, 0, frame_pixel(grid, (4.0, 0.5))))
    assert np.all(grey < 200) and np.ptp(grey) < 20
    assert np.all(_rgb(im, 50, frame_pixel(grid, (4.0, 0.5))) > 240)


def test_gif_marks_the_predicted_collision_only_while_predicted(tmp_path):
    log = tmp_path / "log.jsonl"
    _write_log(log, duration_s=6.0)
    grid = _room()
    out = tmp_path / "s.gif"
    assert write_gif(log, grid, out, fps=1) == 7  # frames at 0, 1, ..., 6 s
    im = Image.open(out)
    px = frame_pixel(grid, (5.0, 1.52))  # on the red x, off the robot's path line
    before, during, after = _rgb(im, 2, px), _rgb(im, 3, px), _rgb(im, 6, px)  # t = 2, 3, 6 s
    assert np.all(before > 240) and np.all(after > 240)
    assert during[0] > 200 and during[1] < 80 and during[2] < 80


def test_gif_without_ground_truth_draws_the_odometry_robot(tmp_path):
    log = tmp_path / "log.jsonl"
    _write_log(log, duration_s=2.0, truth=False)
    grid = _room()
    out = tmp_path / "odom.gif"
    assert write_gif(log, grid, out, fps=2) == 5
    im = Image.open(out)
    x, y = _robot_xy(2.0)
    odom_end = (x + 0.04 - 0.08, y - 0.02 + 0.08)  # on the disc, off its centre line
    assert np.abs(_rgb(im, 4, frame_pixel(grid, odom_end))
                  - _rgb(im, 0, frame_pixel(grid, odom_end))).sum() > 150


# ---------------------------------------------------------------- bad logs
def test_bad_json_line_names_the_file_and_line(tmp_path):
    log = tmp_path / "log.jsonl"
    _write_log(log, duration_s=1.0)
    lines = log.read_text().splitlines()
    lines[2] = lines[2][:40]  # truncated third line
    log.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"log\.jsonl:3: invalid JSON"):
        write_gif(log, _room(), tmp_path / "x.gif")
    assert not (tmp_path / "x.gif").exists()


@pytest.mark.parametrize("content, message", [
    ("", "empty"),
    ("\n\n", "empty"),
    ('{"t": 0.0, "pose_odom": [0, 0, 0]}\n[1, 2]\n', r"log\.jsonl:2: expected a JSON object"),
    ('{"t": 0.0}\n', r"log\.jsonl:1: missing key 'pose_odom'"),
    ('{"t": 1.0, "pose_odom": [0, 0, 0]}\n{"t": 0.5, "pose_odom": [0, 0, 0]}\n',
     r"log\.jsonl:2: t = 0.5"),
])
def test_unusable_logs_raise_value_error_naming_the_file(tmp_path, content, message):
    log = tmp_path / "log.jsonl"
    log.write_text(content)
    with pytest.raises(ValueError, match=message) as err:
        read_log(log)
    assert str(log) in str(err.value)


def test_missing_log_raises_value_error_naming_it(tmp_path):
    missing = tmp_path / "nope" / "log.jsonl"
    with pytest.raises(ValueError, match="cannot read") as err:
        write_gif(missing, _room(), tmp_path / "x.gif")
    assert str(missing) in str(err.value)
