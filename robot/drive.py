"""The one drive-base interface shared by the simulated base and the serial base.

Navigation talks to a :class:`DriveBase` and never knows whether the wheels are
simulated in PyBullet or turned by a motor controller on a serial line. Odometry
is computed from the cumulative encoder ticks in :class:`WheelFeedback` by
:mod:`apfnav.robot.odometry`, whichever base produced them.

Time model
----------
``tick()`` advances the base by one control period and returns the newest
feedback:

* simulated base: steps the physics by ``240 / control_rate_hz`` steps of
  1/240 s (simulated time moves only when stepped -- lockstep);
* serial base, lockstep link: one command/feedback exchange, during which the
  virtual base advances the simulation by one control period;
* serial base, real-time link: sleeps until the next control period on the
  wall clock and returns the latest feedback received.
"""

from __future__ import annotations

import abc
import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from types import TracebackType

PHYSICS_RATE_HZ = 240
"""Fixed physics rate (Hz). Control rates must divide it."""


class StatusFlags(enum.IntFlag):
    """Device status bits, as carried in the feedback message (see docs/protocol.md)."""

    NONE = 0
    WATCHDOG_TRIPPED = 1 << 0
    """No wheel command within the watchdog timeout: the wheels were stopped."""
    MOTOR_FAULT = 1 << 1
    BUMPER = 1 << 2
    """A contact between the base and anything (simulated: any PyBullet contact)."""
    LINK_DOWN = 1 << 7
    """Host side only: no feedback within the link-loss timeout."""


class BaseUnreachable(ConnectionError):
    """``tick()`` could not reach or step the base (a simulator whose physics server is
    gone, a device that cannot be written). The session treats it like a link that is
    down: wheels commanded to stop, reconnect window, then ``link_lost``."""


@dataclass(frozen=True)
class WheelFeedback:
    """One wheel feedback sample.

    Attributes
    ----------
    device_time_us:
        Device clock in microseconds (simulated time for the simulated base).
    ticks_left, ticks_right:
        Cumulative encoder ticks per wheel (int32 on the wire, wraps like one).
    flags:
        :class:`StatusFlags`.
    gyro_z_rad_s:
        Yaw rate from the base's single-axis gyro (rad/s, counter-clockwise positive),
        ``None`` when the base has none. Serial protocol version 2 carries it in FEEDBACK.
    velocity_left_rad_s, velocity_right_rad_s:
        Wheel angular velocities the device measured from its encoders (rad/s, forward
        positive), ``None`` when the base reports none. Serial protocol version 3 carries
        them in FEEDBACK (int16 mrad/s, so resolved to 1 mrad/s). Not compared by ``==``:
        they are an estimate derived from the ticks and times, its resolution set by the
        transport, so a lockstep run over the link still equals the direct run.
    """

    device_time_us: int
    ticks_left: int
    ticks_right: int
    flags: StatusFlags = StatusFlags.NONE
    gyro_z_rad_s: float | None = None
    velocity_left_rad_s: float | None = field(default=None, compare=False)
    velocity_right_rad_s: float | None = field(default=None, compare=False)

    @property
    def device_time_s(self) -> float:
        return self.device_time_us * 1e-6


@dataclass(frozen=True)
class WheelParams:
    """Differential-drive geometry and encoders. Defaults: Kobuki (TurtleBot 2).

    Attributes
    ----------
    radius_m: wheel radius (m).
    separation_m: distance between the wheel contact points (m).
    ticks_per_rev: encoder ticks per wheel revolution.
    max_wheel_speed_rad_s: wheel angular speed limit (rad/s).
    max_wheel_accel_rad_s2: wheel angular acceleration limit (rad/s^2).
    """

    radius_m: float = 0.035
    separation_m: float = 0.230
    ticks_per_rev: float = 2578.33
    max_wheel_speed_rad_s: float = 20.0
    max_wheel_accel_rad_s2: float = 40.0

    def __post_init__(self) -> None:
        for name in ("radius_m", "separation_m", "ticks_per_rev", "max_wheel_speed_rad_s",
                     "max_wheel_accel_rad_s2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"wheel parameter {name} must be > 0, got {value!r}")

    @property
    def rad_per_tick(self) -> float:
        return 2.0 * math.pi / self.ticks_per_rev

    def twist_to_wheels(self, v_m_s: float, omega_rad_s: float) -> tuple[float, float]:
        """Unicycle (v, omega) to wheel angular velocities (left, right) in rad/s.

        ``w_l = (v - omega * L / 2) / r``, ``w_r = (v + omega * L / 2) / r``.
        """
        half = 0.5 * self.separation_m * omega_rad_s
        return (v_m_s - half) / self.radius_m, (v_m_s + half) / self.radius_m

    def wheels_to_twist(self, left_rad_s: float, right_rad_s: float) -> tuple[float, float]:
        """Wheel angular velocities (rad/s) to (v in m/s, omega in rad/s)."""
        v = 0.5 * self.radius_m * (left_rad_s + right_rad_s)
        omega = self.radius_m * (right_rad_s - left_rad_s) / self.separation_m
        return v, omega


def check_control_rate(rate_hz: float, name: str = "control_rate_hz") -> int:
    """Return the number of 240 Hz physics steps per control period.

    Raises ``ValueError`` naming ``name`` when the rate is not a positive
    divisor of :data:`PHYSICS_RATE_HZ`.
    """
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"{name} must be > 0, got {rate_hz!r}")
    steps = PHYSICS_RATE_HZ / rate_hz
    if abs(steps - round(steps)) > 1e-9:
        raise ValueError(
            f"{name}={rate_hz!r} does not divide the {PHYSICS_RATE_HZ} Hz physics rate "
            f"(use one of 10, 15, 20, 24, 30, 40, 48, 60, 80, 120, 240)"
        )
    return int(round(steps))


class DriveBase(abc.ABC):
    """A differential-drive motor base: simulated or on a serial line.

    Implementations: :class:`apfnav.robot.sim_base.SimDriveBase` and
    :class:`apfnav.bridge.serial_base.SerialDriveBase`. Use as a context manager: the
    wheels are stopped and the base closed on exit, also on an exception.
    """

    wheel: WheelParams
    control_rate_hz: float

    @abc.abstractmethod
    def set_wheel_velocities(self, left_rad_s: float, right_rad_s: float) -> None:
        """Command wheel angular velocities (rad/s); limits are applied by the base."""

    def set_twist(self, v_m_s: float, omega_rad_s: float) -> None:
        """Command a body twist: forward speed (m/s) and yaw rate (rad/s)."""
        self.set_wheel_velocities(*self.wheel.twist_to_wheels(v_m_s, omega_rad_s))

    @abc.abstractmethod
    def latest_feedback(self) -> WheelFeedback | None:
        """The newest feedback sample, or ``None`` before the first one."""

    @abc.abstractmethod
    def tick(self) -> WheelFeedback | None:
        """Advance one control period (see the module docstring) and return the newest feedback."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Command zero wheel velocity now."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the base (disconnect the simulator or close the port). Idempotent."""

    @property
    def control_period_s(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def link_up(self) -> bool:
        """False while the base cannot be reached (a serial base whose link is down).
        A simulated base is always reachable."""
        return True

    def link_stats(self) -> dict | None:
        """Link counters for a session summary (JSON-ready), or ``None`` for a base
        without a link (the simulated base)."""
        return None

    def __enter__(self) -> DriveBase:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            self.stop()
        finally:
            self.close()


class RecordingDriveBase(DriveBase):
    """Pass-through to another base that records each command with a timestamp.

    ``log`` holds ``(clock(), "set" | "stop")`` per command, e.g. with
    ``clock=lambda: world.time_s`` to see in simulated time when a watchdog or a
    host stopped the wheels. Everything else is delegated to ``base``.
    """

    def __init__(self, base: DriveBase, clock: Callable[[], float]) -> None:
        self.base = base
        self.clock = clock
        self.wheel = base.wheel
        self.control_rate_hz = base.control_rate_hz
        self.log: list[tuple[float, str]] = []

    def set_wheel_velocities(self, left_rad_s: float, right_rad_s: float) -> None:
        self.log.append((self.clock(), "set"))
        self.base.set_wheel_velocities(left_rad_s, right_rad_s)

    def stop(self) -> None:
        self.log.append((self.clock(), "stop"))
        self.base.stop()

    def latest_feedback(self) -> WheelFeedback | None:
        return self.base.latest_feedback()

    def tick(self) -> WheelFeedback | None:
        return self.base.tick()

    @property
    def link_up(self) -> bool:
        return self.base.link_up

    def link_stats(self) -> dict | None:
        return self.base.link_stats()

    def close(self) -> None:
        self.base.close()
