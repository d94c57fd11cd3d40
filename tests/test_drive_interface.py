"""Known answers for the drive-base helpers shared by every base."""

import math

import pytest

from robot.drive import WheelParams, check_control_rate


def test_twist_round_trip():
    w = WheelParams()
    left, right = w.twist_to_wheels(0.3, 1.2)
    v, omega = w.wheels_to_twist(left, right)
    assert v == pytest.approx(0.3)
    assert omega == pytest.approx(1.2)


def test_pure_rotation_wheels_opposite():
    w = WheelParams()
    left, right = w.twist_to_wheels(0.0, 1.0)
    assert left == pytest.approx(-right)
    assert right == pytest.approx(0.5 * 0.230 / 0.035)


def test_rad_per_tick():
    assert WheelParams().rad_per_tick == pytest.approx(2 * math.pi / 2578.33)


@pytest.mark.parametrize("rate, steps", [(240, 1), (60, 4), (30, 8), (50, None), (0, None),
                                          (-10, None)])
def test_control_rate_divides_physics(rate, steps):
    if steps is None:
        with pytest.raises(ValueError, match="control_rate_hz"):
            check_control_rate(rate)
    else:
        assert check_control_rate(rate) == steps


def test_bad_wheel_param_named():
    with pytest.raises(ValueError, match="radius_m"):
        WheelParams(radius_m=0.0)
