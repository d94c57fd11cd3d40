"""The planar lidar: model statistics, ray casting against walls, walkers and its own body."""

import math

import numpy as np
import pytest
from apfnav.robot.lidar import LidarModel, LidarScan, beam_angles, scan_to_world
from apfnav.robot.sim_lidar import SimLidar
from apfnav.robot.sim_world import SimWorld


def world(spec=None, seed=0):
    return SimWorld(spec or {}, rng=np.random.default_rng(seed))


def wall_at(x_face_m, half_len_m=3.0):
    """A wall whose near face is the line x = x_face_m (thickness 0.1 m)."""
    xc = x_face_m + 0.05
    return {"start_m": [xc, -half_len_m], "end_m": [xc, half_len_m], "thickness_m": 0.1}


# -------------------------------------------------------------------- model
def test_beam_angles_cover_a_full_turn_in_robot_frame():
    a = beam_angles(1.0)
    assert a.shape == (360,)
    assert a[0] == 0.0 and a[90] == pytest.approx(math.pi / 2)
    assert len(beam_angles(0.5)) == 720


def test_model_noise_matches_its_sigma_statistically():
    model = LidarModel()
    rng = np.random.default_rng(1)
    n = 20000
    for r in (0.5, 3.0, 8.0):
        out = model.apply(np.full(n, r), rng)
        assert np.isfinite(out).all()
        err = out - r
        sigma = float(model.sigma_m(r))
        # mean within 4 standard errors; std within 3 % (the std's own standard
        # error is sigma / sqrt(2 n) = 0.5 %)
        assert abs(err.mean()) < 4 * sigma / math.sqrt(n)
        assert err.std() == pytest.approx(sigma, rel=0.03)
        # readings are on the 0.25 mm grid of the A1 protocol
        q = out / model.quantum_m
        assert np.allclose(q, np.round(q), atol=1e-6)
    assert float(model.sigma_m(0.5)) == 0.005 and float(model.sigma_m(8.0)) == 0.04


def test_model_limits_give_no_return_as_inf():
    model = LidarModel(noise=False)
    out = model.apply(np.array([0.1, 0.15, 5.0, 12.0, 12.5, np.inf]), np.random.default_rng(0))
    assert out[1:4].tolist() == [0.15, 5.0, 12.0]
    assert np.isposinf(out[[0, 4, 5]]).all()
    drop = LidarModel(dropout_prob=0.25).apply(np.full(40000, 2.0), np.random.default_rng(0))
    assert np.mean(np.isinf(drop)) == pytest.approx(0.25, abs=0.01)


@pytest.mark.parametrize("kw", [{"range_min_m": 2.0, "range_max_m": 1.0},
                                {"sigma_frac": -0.1}, {"dropout_prob": 1.5}])
def test_model_bad_parameters(kw):
    with pytest.raises(ValueError):
        LidarModel(**kw)


def test_scan_to_world_known_points():
    angles = np.array([0.0, math.pi / 2, math.pi])
    ranges = np.array([1.0, 2.0, np.inf])
    pts = scan_to_world(angles, ranges, (1.0, 2.0, math.pi / 2), mount_xy_m=(0.1, 0.0))
    # robot at (1, 2) facing +y; sensor 0.1 m ahead at (1, 2.1)
    np.testing.assert_allclose(pts, [[1.0, 3.1], [-1.0, 2.1]], atol=1e-12)
    scan = LidarScan(0.0, angles, ranges, 0.15, 12.0, (0.1, 0.0))
    np.testing.assert_allclose(scan.points_world((1.0, 2.0, math.pi / 2)), pts)


# ---------------------------------------------------------------- simulator
def test_wall_at_two_metres_reads_two_metres():
    with world({"walls": [wall_at(2.0)]}) as w:
        w.step(24)
        lidar = SimLidar(w, rate_hz=10.0)
        x, _, yaw = w.robot_pose()
        true = lidar.true_ranges()
        a = lidar.model.angles_rad + yaw
        hit = np.cos(a) > math.cos(math.radians(50))       # rays that reach the wall face
        expected = (2.0 - x) / np.cos(a[hit])
        np.testing.assert_allclose(true[hit], expected, atol=1e-4)
        assert np.isinf(true[np.cos(a) < 0]).all()         # nothing behind the robot
        residuals = []
        for _ in range(20):
            scan = lidar.read()
            assert scan is not None
            residuals.append(scan.ranges_m[hit] - expected)
            w.step(24)                                     # next scan due 0.1 s later
        res = np.concatenate(residuals)
    assert abs(np.median(residuals[0])) < 0.01              # one scan: within 1 cm
    # the residuals are the model's noise: unit normalised spread (5 % ~ 3 standard errors)
    z = res / np.tile(lidar.model.sigma_m(expected), 20)
    assert z.std() == pytest.approx(1.0, rel=0.05)
    assert abs(z.mean()) < 4 / math.sqrt(len(z))


def test_nothing_beyond_twelve_metres_returns():
    with world({"walls": [wall_at(12.5), wall_at(-11.5)]}) as w:
        w.step(24)
        scan = SimLidar(w).read()
    ahead = np.cos(scan.angles_rad) > 0.99
    behind = np.cos(scan.angles_rad) < -0.99
    assert np.isinf(scan.ranges_m[ahead]).all()            # wall at 12.5 m: no return
    assert np.isfinite(scan.ranges_m[behind]).all()        # wall at 11.5 m: seen
    assert np.nanmax(np.where(np.isfinite(scan.ranges_m), scan.ranges_m, np.nan)) <= 12.0


def test_sees_boxes_cylinders_and_walkers_but_not_itself():
    spec = {"boxes": [{"center_m": [0.0, 2.25], "size_m": [0.5, 0.5, 0.75]}],
            "cylinders": [{"center_m": [-3.0, 0.0], "radius_m": 0.3, "height_m": 0.75}],
            "movers": [{"waypoints_m": [[0.0, -1.5], [0.0, -1.4]], "speed_m_s": 0.1,
                        "start_time_s": 100.0, "radius_m": 0.25}]}
    for height in (0.2, 0.28):              # 0.28 m: through the robot's plate and Kinect
        with world(spec) as w:
            w.step(24)
            lidar = SimLidar(w, height_m=height, model=LidarModel(noise=False))
            true = lidar.true_ranges()
            _, _, yaw = w.robot_pose()

            def k(deg, yaw=yaw):
                return int(round((math.radians(deg) - yaw) / math.radians(1.0))) % 360
            assert true[k(90)] == pytest.approx(2.0, abs=0.01)      # box face at y = 2
            assert true[k(180)] == pytest.approx(2.7, abs=0.01)     # cylinder
            assert true[k(270)] == pytest.approx(1.25, abs=0.01)    # walker body
            assert np.isinf(true[k(45)])                            # open floor: nothing
            assert np.all(np.isinf(true) | (true > 0.3))            # never its own body


def test_read_is_due_at_its_rate_like_the_kinect():
    with world() as w:
        lidar = SimLidar(w, rate_hz=10.0)
        stamps = []
        for _ in range(91):                                        # reads at 30 Hz for 3 s
            scan = lidar.read()
            if scan is not None:
                stamps.append(scan.time_s)
            w.step(8)
    assert len(stamps) == 31
    np.testing.assert_allclose(stamps, np.arange(31) / 10.0, atol=1e-9)
    with pytest.raises(ValueError, match="rate_hz"):
        SimLidar(w, rate_hz=0.0)
