"""Realistic odometry in the simulated base: UMBmark systematic errors, the yaw gyro's
statistics, gyro-fused heading. Known answers: Borenstein & Feng's UMBmark formulas
recover the configured E_d and E_b; the gyro's mean, noise and bias walk match."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.robot.gyro import GyroParams
from apfnav.robot.odometry import Odometry, wrap_angle
from apfnav.robot.sim_base import OdometryErrors, SimDriveBase
from apfnav.robot.sim_world import SimWorld

SIDE_M = 2.0


def square_error(errors: OdometryErrors | None, direction: str) -> np.ndarray:
    """UMBmark: drive a SIDE_M square by odometry (steering to the odometry's heading);
    return the return-position error ``true - odometry`` in the start frame (x along
    the first leg)."""
    world = SimWorld(None, rng=np.random.default_rng(0))
    base = SimDriveBase(world, errors=errors)
    with world, base:
        odo = Odometry(base.wheel, x0=world.robot_pose())
        odo.update(base.latest_feedback())
        x0 = np.array(world.robot_pose())
        s = 1.0 if direction == "ccw" else -1.0
        for leg in range(4):
            heading = x0[2] + s * leg * math.pi / 2
            start = (odo.pose.x_m, odo.pose.y_m)
            while (d := math.hypot(odo.pose.x_m - start[0], odo.pose.y_m - start[1])) < SIDE_M:
                base.set_twist(min(0.3, 0.05 + 0.5 * (SIDE_M - d)),
                               -3.0 * wrap_angle(odo.pose.theta_rad - heading))
                odo.update(base.tick())
            while (turned := s * wrap_angle(odo.pose.theta_rad - heading)) < math.pi / 2 - 1e-3:
                base.set_twist(0.0, s * min(0.8, 0.05 + 2.0 * (math.pi / 2 - turned)))
                odo.update(base.tick())
            base.stop()
            for _ in range(20):
                odo.update(base.tick())
        c, sn = math.cos(-x0[2]), math.sin(-x0[2])

        def local(x: float, y: float) -> np.ndarray:
            dx, dy = x - x0[0], y - x0[1]
            return np.array([c * dx - sn * dy, sn * dx + c * dy])

        tx, ty, _ = world.robot_pose()
        return local(tx, ty) - local(odo.pose.x_m, odo.pose.y_m)


def umbmark(cw: np.ndarray, ccw: np.ndarray, side_m: float, wheelbase_m: float
            ) -> tuple[float, float]:
    """``(E_d, E_b)`` from the cw / ccw error centroids (Borenstein & Feng 1996, eqs.
    for alpha, beta, R): ``alpha = (x_cw + x_ccw) / (-4L)``, ``beta = (x_cw - x_ccw) /
    (-4L)``, ``R = (L/2) / sin(beta/2)``, ``E_d = (R + b/2) / (R - b/2)``,
    ``E_b = 90 deg / (90 deg - alpha)``."""
    alpha = (cw[0] + ccw[0]) / (-4.0 * side_m)
    beta = (cw[0] - ccw[0]) / (-4.0 * side_m)
    e_b = 90.0 / (90.0 - math.degrees(alpha))
    if beta == 0.0:
        return 1.0, e_b
    R = (side_m / 2.0) / math.sin(beta / 2.0)
    return (R + wheelbase_m / 2.0) / (R - wheelbase_m / 2.0), e_b


@pytest.mark.slow
@pytest.mark.parametrize("e_d, e_b", [(1.0, 1.0), (1.005, 1.02), (1.003, 0.99)])
def test_umbmark_square_recovers_the_configured_errors(e_d, e_b):
    errors = None if (e_d, e_b) == (1.0, 1.0) else OdometryErrors(e_d, e_b)
    cw, ccw = square_error(errors, "cw"), square_error(errors, "ccw")
    got_d, got_b = umbmark(cw, ccw, SIDE_M, 0.230)
    # the simulated base itself (physics, 1 mm stops) contributes ~0.001 in E_b
    assert got_b == pytest.approx(e_b, abs=0.004)
    assert got_d == pytest.approx(e_d, abs=0.001)
    if errors is not None:              # the errors are large enough to matter
        assert max(np.hypot(*cw), np.hypot(*ccw)) > 0.1


def stationary_gyro(params: GyroParams, seconds: float) -> np.ndarray:
    world = SimWorld(None, rng=np.random.default_rng(1))
    base = SimDriveBase(world, gyro=params)
    base.feedback_log = []
    with world, base:
        for _ in range(int(seconds * base.control_rate_hz)):
            base.tick()
    return np.array([fb.gyro_z_rad_s for fb in base.feedback_log[10:]])


@pytest.mark.slow
def test_gyro_bias_and_noise_match_the_configuration():
    params = GyroParams(bias_rad_s=math.radians(0.5), noise_density_rad_s_rthz=math.radians(0.03),
                        bias_walk_rad_s_rts=0.0)
    z = stationary_gyro(params, 200.0)
    sigma = params.noise_density_rad_s_rthz * math.sqrt(50.0)     # 50 Hz feedback
    assert len(z) > 9000
    assert abs(z.mean() - params.bias_rad_s) < 4 * sigma / math.sqrt(len(z))
    assert z.std() == pytest.approx(sigma, rel=0.04)               # ~3.5 sigma of s.d.
    # the bias random walk: increments of s.d. K sqrt(dt) (noise off)
    walk = GyroParams(bias_rad_s=0.0, noise_density_rad_s_rthz=0.0,
                      bias_walk_rad_s_rts=math.radians(0.5))
    dz = np.diff(stationary_gyro(walk, 100.0))
    assert dz.std() == pytest.approx(walk.bias_walk_rad_s_rts * math.sqrt(1 / 50.0), rel=0.05)


def test_no_gyro_no_errors_keeps_the_feedback_unchanged():
    feeds = []
    for kw in ({}, {"errors": None, "gyro": None}):
        world = SimWorld(None, rng=np.random.default_rng(2))
        base = SimDriveBase(world, slip_noise_std=0.01, rng=np.random.default_rng(3), **kw)
        with world, base:
            base.set_twist(0.2, 0.5)
            feeds.append([base.tick() for _ in range(30)])
    assert feeds[0] == feeds[1]
    assert all(fb.gyro_z_rad_s is None for fb in feeds[0])
    # a gyro draws from a child generator: the slip-noise ticks stay the same
    world = SimWorld(None, rng=np.random.default_rng(2))
    base = SimDriveBase(world, slip_noise_std=0.01, rng=np.random.default_rng(3),
                        gyro=GyroParams())
    with world, base:
        base.set_twist(0.2, 0.5)
        with_gyro = [base.tick() for _ in range(30)]
    assert [(f.ticks_left, f.ticks_right) for f in with_gyro] == \
        [(f.ticks_left, f.ticks_right) for f in feeds[0]]
    assert all(f.gyro_z_rad_s is not None for f in with_gyro)


def test_gyro_fused_heading_ignores_a_wheelbase_error():
    world = SimWorld(None, rng=np.random.default_rng(4))
    base = SimDriveBase(world, errors=OdometryErrors(1.0, 1.03),
                        gyro=GyroParams(bias_rad_s=0.0))
    with world, base:
        wheels = Odometry(base.wheel, x0=world.robot_pose())
        fused = Odometry(base.wheel, x0=world.robot_pose(), heading="gyro")
        for odo in (wheels, fused):
            odo.update(base.latest_feedback())
        base.set_twist(0.0, 1.0)
        for _ in range(int(2 * math.pi / 1.0 * 30)):          # about one turn
            fb = base.tick()
            wheels.update(fb)
            fused.update(fb)
        yaw = world.robot_pose()[2]
        err_wheels = abs(wrap_angle(wheels.pose.theta_rad - yaw))
        err_fused = abs(wrap_angle(fused.pose.theta_rad - yaw))
    assert err_wheels > math.radians(8)           # ~3 % of a turn
    assert err_fused < math.radians(1)


def test_bad_error_parameters_are_refused():
    with pytest.raises(ValueError, match="wheelbase_ratio"):
        OdometryErrors(1.0, 3.0)
    with pytest.raises(ValueError, match="noise_density"):
        GyroParams(noise_density_rad_s_rthz=-1.0)
    with pytest.raises(ValueError, match="heading"):
        Odometry(heading="compass")
