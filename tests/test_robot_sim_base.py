"""The simulated drive base: odometry against ground truth, limits, feedback, determinism."""

import math

import numpy as np
import pybullet as p
import pytest
from apfnav.robot.drive import StatusFlags, WheelParams
from apfnav.robot.odometry import Odometry, wrap_angle
from apfnav.robot.sim_base import SimDriveBase, make_sim
from apfnav.robot.sim_world import SimWorld


def test_straight_1m_odometry_within_1_percent():
    world, base = make_sim(seed=0)
    with world, base:
        odo = Odometry(base.wheel, x0=world.robot_pose())
        odo.update(base.latest_feedback())
        x0, y0, _ = world.robot_pose()
        base.set_twist(0.3, 0.0)
        while odo.distance_m < 1.0:
            odo.update(base.tick())
        base.stop()
        for _ in range(30):
            odo.update(base.tick())
        tx, ty, _ = world.robot_pose()
        true_dist = math.hypot(tx - x0, ty - y0)
        assert true_dist == pytest.approx(1.0, abs=0.1)
        assert odo.distance_m == pytest.approx(true_dist, rel=0.01)
        assert math.hypot(odo.pose.x_m - tx, odo.pose.y_m - ty) < 0.01 * true_dist


def test_spin_360_heading_error_within_2_degrees():
    world, base = make_sim(seed=0)
    with world, base:
        odo = Odometry(base.wheel, x0=world.robot_pose())
        odo.update(base.latest_feedback())
        turned, last = 0.0, odo.pose.theta_rad
        base.set_twist(0.0, 1.0)
        while turned < 2 * math.pi:
            odo.update(base.tick())
            turned += wrap_angle(odo.pose.theta_rad - last)
            last = odo.pose.theta_rad
        base.stop()
        for _ in range(30):
            odo.update(base.tick())
        true_yaw = world.robot_pose()[2]
        assert abs(math.degrees(wrap_angle(odo.pose.theta_rad - true_yaw))) < 2.0
        # it really turned about once (the stop adds a few degrees)
        assert abs(math.degrees(wrap_angle(true_yaw))) < 15.0
        x, y, _ = world.robot_pose()
        assert math.hypot(x, y) < 0.02                     # on the spot


def test_acceleration_and_speed_limits():
    wheel = WheelParams(max_wheel_speed_rad_s=10.0, max_wheel_accel_rad_s2=30.0)
    with SimWorld({}, rng=np.random.default_rng(0)) as world:
        base = SimDriveBase(world, wheel=wheel)
        base.set_wheel_velocities(100.0, 100.0)
        assert base.commanded_wheel_velocities == (10.0, 10.0)
        base.tick()                                        # 8 steps of 1/240 s
        vel = [s[1] for s in p.getJointStates(world.robot_id, list(world.wheel_joints),
                                              physicsClientId=world.client)]
        ramp = 8 * 30.0 / 240                              # 1.0 rad/s after one tick
        assert max(vel) <= ramp + 1e-6
        assert min(vel) >= ramp - 3 * 30.0 / 240              # the motor lags <= 3 steps
        for _ in range(30):
            base.tick()
        vel = [s[1] for s in p.getJointStates(world.robot_id, list(world.wheel_joints),
                                              physicsClientId=world.client)]
        assert vel == pytest.approx([10.0, 10.0], rel=0.02)
        v, _, om = world.robot_velocity()
        assert v == pytest.approx(10.0 * wheel.radius_m, rel=0.02)


def test_feedback_at_50hz_with_sim_time_stamps():
    world, base = make_sim(seed=0, control_rate_hz=30)
    with world, base:
        base.feedback_log = []
        base.set_twist(0.2, 0.0)
        for _ in range(30):                               # 1 s
            base.tick()
        stamps = np.array([f.device_time_us for f in base.feedback_log])
        assert len(stamps) == 50
        # sample k at the first physics step at or after k / 50 s
        k = np.arange(1, 51)
        expected = np.ceil(k / 50 * 240 - 1e-9) / 240 * 1e6
        np.testing.assert_allclose(stamps, np.round(expected), atol=1)
        ticks = np.array([f.ticks_left for f in base.feedback_log])
        assert ticks.dtype.kind == "i" and np.all(np.diff(ticks) >= 0) and ticks[-1] > 0
        # ticks are the true wheel angle in 2578.33 ticks per revolution
        angle = p.getJointState(world.robot_id, world.wheel_joints[0],
                                physicsClientId=world.client)[0]
        assert base.feedback_log[-1].ticks_left == round(angle * 2578.33 / (2 * math.pi))


def _trajectory(seed: int, slip: float = 0.05):
    world, base = make_sim(seed=seed, slip_noise_std=slip)
    with world, base:
        base.feedback_log = []
        poses = []
        for i in range(60):
            base.set_twist(0.25, 0.6 * math.sin(i / 10))
            base.tick()
            poses.append(world.robot_pose())
        return [(f.device_time_us, f.ticks_left, f.ticks_right) for f in base.feedback_log], poses


def test_same_seed_bit_identical_other_seed_differs():
    ticks_a, poses_a = _trajectory(3)
    ticks_b, poses_b = _trajectory(3)
    ticks_c, poses_c = _trajectory(4)
    assert ticks_a == ticks_b and poses_a == poses_b       # to the bit
    assert ticks_a != ticks_c                              # the slip noise differs
    assert poses_a == poses_c                              # slip is on the encoder side only


def _arc_error(seed: int, slip: float) -> tuple[float, float]:
    world, base = make_sim(seed=seed, slip_noise_std=slip)
    with world, base:
        odo = Odometry(base.wheel)
        odo.update(base.latest_feedback())
        base.set_twist(0.3, 0.5)                           # R = 0.6 m arc for 5 s
        for _ in range(150):
            odo.update(base.tick())
        x, y, _ = world.robot_pose()
        return math.hypot(odo.pose.x_m - x, odo.pose.y_m - y), odo.distance_m


def test_slip_noise_makes_odometry_drift():
    clean, dist = _arc_error(1, 0.0)
    assert dist == pytest.approx(1.5, abs=0.05)
    assert clean < 0.01 * dist                             # tight arc, no slip: < 1 %
    slipping = np.mean([_arc_error(seed, 0.2)[0] for seed in (1, 2, 3)])
    assert slipping > 3 * clean


def test_watchdog_stops_the_wheels():
    with SimWorld({}, rng=np.random.default_rng(0)) as world:
        base = SimDriveBase(world, command_timeout_s=0.5)
        base.set_twist(0.3, 0.0)
        for _ in range(12):                                # 0.4 s
            fb = base.tick()
        assert not fb.flags & StatusFlags.WATCHDOG_TRIPPED
        for _ in range(30):                                # 1.4 s: tripped and stopped
            fb = base.tick()
        assert fb.flags & StatusFlags.WATCHDOG_TRIPPED
        assert abs(world.robot_velocity()[0]) < 1e-3
        base.set_twist(0.1, 0.0)
        assert not base.tick().flags & StatusFlags.WATCHDOG_TRIPPED


def test_context_manager_stops_and_closes():
    world, base = make_sim()
    with world:
        with base:
            base.set_twist(0.3, 0.0)
            base.tick()
        assert base.commanded_wheel_velocities == (0.0, 0.0)
        with pytest.raises(ValueError, match="closed"):
            base.tick()


@pytest.mark.parametrize("kwargs, name", [({"control_rate_hz": 50}, "control_rate_hz"),
                                          ({"control_rate_hz": 0}, "control_rate_hz"),
                                          ({"feedback_rate_hz": -5}, "feedback_rate_hz"),
                                          ({"slip_noise_std": -0.1}, "slip_noise_std")])
def test_bad_parameters_named(kwargs, name):
    with SimWorld({}, rng=np.random.default_rng(0)) as world:
        with pytest.raises(ValueError, match=name):
            SimDriveBase(world, **kwargs)


def test_non_finite_command_rejected():
    world, base = make_sim()
    with world, base, pytest.raises(ValueError, match="left_rad_s"):
        base.set_wheel_velocities(float("nan"), 0.0)
