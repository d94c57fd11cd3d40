"""Foxglove messages and the MCAP writer, without a session: known answers."""

from __future__ import annotations

import math
import os
import signal

import numpy as np
import pytest
from apfnav.nav.costmap import Costmap
from apfnav.nav.grid import GridMap

from apfnav.recording import messages as fm
from apfnav.recording import reader
from apfnav.recording.session import costmap_values, map_to_odom, map_values
from apfnav.recording.writer import McapRecording, signals_deferred


@pytest.mark.parametrize("yaw", [0.0, 0.3, -2.0, math.pi - 1e-9, 1.5 * math.pi])
def test_yaw_quaternion_round_trip(yaw):
    q = fm.yaw_quaternion(yaw)
    assert q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w == pytest.approx(1.0)
    assert fm.quaternion_yaw(q) == pytest.approx(math.atan2(math.sin(yaw), math.cos(yaw)))


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def _quat_matrix(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@pytest.mark.parametrize("R", [np.eye(3), _rot(2, 0.7), _rot(0, math.pi), _rot(1, math.pi),
                               _rot(2, math.pi), _rot(0, 0.4) @ _rot(1, -2.5) @ _rot(2, 3.0),
                               # the Kinect's optical frame in its body frame
                               np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])])
def test_matrix_quaternion_gives_back_the_matrix(R):
    assert np.allclose(_quat_matrix(fm.matrix_quaternion(R)), R, atol=1e-12)


def test_grid_rows_flip_to_the_origin_corner_and_back():
    # 2 rows x 3 cols; row 0 is the top row (y high): a cell at (col 2, row 0)
    occ = np.array([[0, 0, 1], [1, 0, 0]], bool)
    g = GridMap(occ, 0.5, (1.0, 2.0))
    msg = fm.grid_message(map_values(g), 0.5, g.origin_m, "map", 1.25)
    assert msg.column_count == 3 and msg.cell_stride == 5 and msg.row_stride == 15
    assert (msg.cell_size.x, msg.cell_size.y) == (0.5, 0.5)
    assert (msg.pose.position.x, msg.pose.position.y) == (1.0, 2.0)
    assert (msg.timestamp.seconds, msg.timestamp.nanos) == (1, 250_000_000)
    data = np.frombuffer(msg.data, np.uint8).reshape(2, 3, 5)
    # data row 0 is the bottom row (at the origin): the grid's row 1
    assert data[0, :, 0].tolist() == [100, 0, 0] and data[1, :, 0].tolist() == [0, 0, 100]
    assert data[0, 0, 1:].tolist() == fm._PALETTE[100].tolist()
    # the centre of the data cell (i, j) is origin + (j + 0.5, i + 0.5) * cell: cell
    # (col 0, row 1) of the GridMap is at x = 1.25, y = 2.25 in both conventions
    assert np.allclose(g.cell_to_world(np.array([0, 1])), [1.0 + 0.25, 2.0 + 0.25])
    assert np.array_equal(fm.grid_values(msg) == 100, occ)


def test_costmap_values_mark_occupied_inflated_free_unknown():
    c = Costmap((40, 60), 0.05, (0.0, 0.0))
    sensor = np.array([0.5 * 0.05, 20.5 * 0.05])
    hit = np.array([[40.5 * 0.05, 20.5 * 0.05]])  # a ray along row 19 (y up, row down)
    c.update(hit, sensor)
    inflated = np.zeros((40, 60), bool)
    inflated[10, 5] = True
    v = costmap_values(c, inflated)
    assert np.array_equal(v == 100, c.occupied) and c.occupied.sum() == 1
    assert v[10, 5] == 50
    assert np.array_equal(v == 0, c.observed & ~c.occupied)
    assert ((v == 255) == ~(c.observed | inflated | c.occupied)).all()


def test_map_to_odom_composes_with_odometry_to_the_localized_pose():
    odom, localized = (1.0, 2.0, 0.5), (1.3, 1.8, 0.9)
    x, y, th = map_to_odom(localized, odom)
    c, s = math.cos(th), math.sin(th)
    # T_map_odom * T_odom_base = T_map_base
    assert (x + c * odom[0] - s * odom[1], y + s * odom[0] + c * odom[1]) == \
        pytest.approx(localized[:2])
    assert th + odom[2] == pytest.approx(localized[2])
    assert map_to_odom(odom, odom) == pytest.approx((0.0, 0.0, 0.0))


def test_decimate_keeps_ends_and_count():
    pts = np.arange(30.0).reshape(10, 3)
    assert fm.decimate(pts, 20) is pts
    d = fm.decimate(pts, 4)
    assert len(d) == 4 and d[0, 0] == 0.0 and d[-1, 0] == 27.0
    assert len(fm.decimate(pts, 0)) == 0


def test_constant_velocity_futures():
    f, = fm.constant_velocity_futures([(7, 1.0, 2.0, 0.5, -1.0)], 0.5, 2.0)
    assert f.track_id == 7 and f.times_s.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert np.allclose(f.mean_xy_m[-1], [2.0, 0.0]) and np.allclose(f.mean_xy_m[0], [1.0, 2.0])
    assert f.model == "constant velocity" and f.cov_m2 is None and len(f.cells_p) == 0


def test_predictions_scene_draws_futures_and_the_collision_point():
    futures = fm.constant_velocity_futures([(4, 0.0, 0.0, 1.0, 0.0)], 0.5, 1.0)
    col = {"time_s": 2.5, "point_m": [3.0, -1.0], "track_id": 4, "probability": 0.75}
    msg = fm.predictions_scene(futures, col, "odom", 1.0)
    by_id = {e.id: e for e in msg.entities}
    assert set(by_id) == {"prediction/4", "collision"}
    line = by_id["prediction/4"].lines[0]
    assert [(p.x, p.y) for p in line.points] == [(0.0, 0.0), (0.5, 0.0), (1.0, 0.0)]
    assert by_id["prediction/4"].texts[0].text == "#4 constant velocity +1.0 s"
    c = by_id["collision"]
    assert (c.spheres[0].pose.position.x, c.spheres[0].pose.position.y) == (3.0, -1.0)
    assert c.texts[0].text == "collision #4 in 2.5 s, p=0.75"
    assert msg.deletions[0].type == msg.deletions[0].Type.ALL
    assert fm.predictions_scene([], None, "odom", 1.0).entities == []


def test_point_cloud_round_trip():
    pts = np.array([[0.5, -1.0, 0.25], [3.0, 2.0, 1.5]])
    msg = fm.point_cloud(pts, "odom", 0.5)
    assert msg.point_stride == 12 and [f.name for f in msg.fields] == ["x", "y", "z"]
    assert np.array_equal(fm.point_cloud_xyz(msg), pts.astype(np.float32))


def test_recording_reads_back_schemas_counts_times_and_json(tmp_path):
    path = tmp_path / "r.mcap"
    with McapRecording(path, metadata={"apfnav": {"seed": 3}}) as rec:
        for k in range(5):
            t = k / 30
            rec.write_proto("/pose/odom", fm.pose_in_frame((k, 0.0, 0.1 * k), "odom", t), t)
            rec.write_json("/cmd", {"v_m_s": 0.1 * k, "nan": float("nan")}, t)
        with pytest.raises(ValueError, match="has type"):
            rec.write_json("/pose/odom", {}, 1.0)
    ch = reader.channels(path)
    assert ch["/pose/odom"].schema_name == "foxglove.PoseInFrame"
    assert ch["/pose/odom"].message_encoding == "protobuf"
    assert (ch["/cmd"].message_encoding, ch["/cmd"].schema_encoding) == ("json", "jsonschema")
    assert reader.message_counts(path) == {"/pose/odom": 5, "/cmd": 5}
    got = reader.read_topics(path)
    assert [round(t * 30) for t, _ in got["/pose/odom"]] == list(range(5))
    assert got["/pose/odom"][3][1].pose.position.x == 3.0
    assert got["/cmd"][2][1] == {"v_m_s": 0.2, "nan": None}
    with pytest.raises(ValueError, match="closed"):
        rec.write_json("/cmd", {}, 2.0)


def test_an_unclosed_recording_has_no_summary(tmp_path):
    rec = McapRecording(tmp_path / "open.mcap")
    rec.write_json("/cmd", {"v": 1}, 0.0)
    rec._fh.flush()
    with pytest.raises(ValueError, match="not closed"):
        reader.channels(tmp_path / "open.mcap")
    rec.close()
    assert reader.message_counts(tmp_path / "open.mcap") == {"/cmd": 1}


def test_sigint_inside_a_deferred_block_arrives_after_it():
    done = []
    with pytest.raises(KeyboardInterrupt):
        with signals_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            done.append("block finished")
    assert done == ["block finished"]
    # nested blocks defer once, and the handlers are restored
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with signals_deferred(), signals_deferred():
        pass
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
