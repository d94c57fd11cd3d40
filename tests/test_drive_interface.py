"""Known answers for the drive-base helpers shared by every base."""

import math

import pytest
from apfnav.robot.drive import WheelParams, check_control_rate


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


def test_recording_base_logs_commands_and_delegates():
    from apfnav.robot.drive import DriveBase, RecordingDriveBase, WheelFeedback

    class Wheels(DriveBase):
        """A base whose wheel angles integrate the command over one 0.1 s tick."""

        wheel = WheelParams()
        control_rate_hz = 10.0

        def __init__(self):
            self.cmd = (0.0, 0.0)
            self.t_us = 0
            self.ticks = [0.0, 0.0]

        def set_wheel_velocities(self, left_rad_s, right_rad_s):
            self.cmd = (left_rad_s, right_rad_s)

        def stop(self):
            self.cmd = (0.0, 0.0)

        def latest_feedback(self):
            return WheelFeedback(self.t_us, int(self.ticks[0]), int(self.ticks[1]))

        def tick(self):
            self.t_us += 100_000
            for i in (0, 1):
                self.ticks[i] += self.cmd[i] * 0.1 / self.wheel.rad_per_tick
            return self.latest_feedback()

        def close(self):
            pass

    inner = Wheels()
    t = [0.0]
    rec = RecordingDriveBase(inner, lambda: t[0])
    rec.set_wheel_velocities(2 * math.pi, 2 * math.pi)  # one revolution per second
    fb = rec.tick()
    t[0] = 0.1
    rec.stop()
    assert rec.log == [(0.0, "set"), (0.1, "stop")]
    assert fb.ticks_left == int(2578.33 / 10)  # a tenth of a revolution
    assert rec.tick().ticks_left == fb.ticks_left  # stopped
