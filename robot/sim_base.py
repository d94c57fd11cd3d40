"""The simulated Kobuki-class drive base: PyBullet wheels behind a DriveBase.

Implements :class:`apfnav.robot.drive.DriveBase`.

* Wheel velocity control: each physics step the wheel target velocity moves
  toward the command by at most ``max_wheel_accel_rad_s2 / 240`` (acceleration
  limit), clipped to ``max_wheel_speed_rad_s``, and PyBullet's
  ``VELOCITY_CONTROL`` drives the joint with at most ``max_wheel_torque_nm``.
* Encoders: integer ticks ``round(angle * ticks_per_rev / 2 pi)`` of the true
  wheel joint angle (plus the slip error below), wrapped like an int32.
* Feedback: sampled at ``feedback_rate_hz`` (Kobuki: 50 Hz) on the first physics
  step at or after each sample time; ``device_time_us`` is the simulated time of
  that step. ``BUMPER`` is set while the robot touches a non-floor body.
* Slip: with ``slip_noise_std > 0`` each feedback interval's wheel rotation is
  scaled by ``1 + N(0, slip_noise_std^2)`` on the encoder side, i.e. the wheel
  turns by a different amount than its contact point rolls -- the error odometry
  cannot see.
* Systematic odometry errors (``errors=``, :class:`OdometryErrors`; default none):
  the UMBmark error types of Borenstein & Feng (1996) -- unequal effective wheel
  diameters ``E_d = D_R / D_L``, an effective wheelbase ``E_b = b_actual /
  b_nominal`` and a common scale ``E_s`` -- and turn-dependent slip. The
  simulated wheels keep the nominal geometry; the encoders are scaled so that
  odometry (which assumes the nominal geometry) errs exactly as on a base with
  those effective dimensions: left/right wheel angle increments times
  ``(E_d + 1) / (2 E_s)`` and ``(1 / E_d + 1) / (2 E_s)``, their difference times
  ``E_b (1 + slip_turn_per_rad_s |omega|)``.
* Gyro (``gyro=``, :class:`apfnav.robot.gyro.GyroParams`; default none): each
  feedback sample carries ``gyro_z_rad_s``, the true yaw rate of the base with the
  gyro's bias, bias random walk and noise, drawn from a child generator
  (``rng.spawn(1)[0]``) so the slip noise stream is unchanged.
* Optional command watchdog (``command_timeout_s``): without a command for that
  long (simulated time) the wheels are stopped and ``WATCHDOG_TRIPPED`` is set.
* A dead physics client (``p.disconnect`` from elsewhere, a GUI window closed, a
  shared-memory server gone): :meth:`SimDriveBase.tick` raises
  :class:`apfnav.robot.drive.BaseUnreachable`, which a session treats like a serial
  link that went down (wheels stopped, reconnect window, ``end_reason: link_lost``).

Determinism: the same seed and the same command sequence give bit-identical
ticks (PyBullet DIRECT is deterministic; the only randomness is ``rng``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pybullet as p
from apfnav.robot.drive import (
    PHYSICS_RATE_HZ,
    BaseUnreachable,
    DriveBase,
    StatusFlags,
    WheelFeedback,
    WheelParams,
    check_control_rate,
)
from apfnav.robot.gyro import Gyro, GyroParams
from apfnav.robot.odometry_errors import OdometryErrors
from apfnav.robot.sim_world import SimWorld

_INT32_SPAN = 1 << 32
_INT32_HALF = 1 << 31


def _wrap_int32(v: int) -> int:
    return ((v + _INT32_HALF) % _INT32_SPAN) - _INT32_HALF


class SimDriveBase(DriveBase):
    """Differential-drive base simulated in a :class:`SimWorld`.

    Parameters
    ----------
    world: the world holding the robot.
    wheel: geometry, encoder resolution and limits (default Kobuki).
    control_rate_hz: rate of :meth:`tick` (a divisor of 240 Hz).
    feedback_rate_hz: encoder feedback rate (Hz), <= 240.
    slip_noise_std: relative encoder/slip error per feedback interval (>= 0).
    rng: generator for the slip noise (default: a child of the world's).
    max_wheel_torque_nm: motor torque limit per wheel (N m).
    command_timeout_s: watchdog timeout (s) or ``None`` for none.
    errors: systematic odometry errors (:class:`OdometryErrors`) or ``None``.
    gyro: yaw gyro parameters or ``None`` for no gyro (``gyro_z_rad_s`` stays ``None``).
    """

    def __init__(self, world: SimWorld, wheel: WheelParams | None = None,
                 control_rate_hz: float = 30, feedback_rate_hz: float = 50,
                 slip_noise_std: float = 0.0, rng: np.random.Generator | None = None,
                 max_wheel_torque_nm: float = 1.5,
                 command_timeout_s: float | None = None,
                 errors: OdometryErrors | None = None,
                 gyro: GyroParams | None = None) -> None:
        self.world = world
        self.wheel = wheel if wheel is not None else WheelParams()
        self._steps_per_tick = check_control_rate(control_rate_hz)
        self.control_rate_hz = float(control_rate_hz)
        if not (isinstance(feedback_rate_hz, (int, float)) and math.isfinite(feedback_rate_hz)
                and 0 < feedback_rate_hz <= PHYSICS_RATE_HZ):
            raise ValueError(f"feedback_rate_hz must be in (0, {PHYSICS_RATE_HZ}], "
                             f"got {feedback_rate_hz!r}")
        if not (math.isfinite(slip_noise_std) and slip_noise_std >= 0):
            raise ValueError(f"slip_noise_std must be >= 0, got {slip_noise_std!r}")
        if not (math.isfinite(max_wheel_torque_nm) and max_wheel_torque_nm > 0):
            raise ValueError(f"max_wheel_torque_nm must be > 0, got {max_wheel_torque_nm!r}")
        if command_timeout_s is not None and not (math.isfinite(command_timeout_s)
                                                  and command_timeout_s > 0):
            raise ValueError(f"command_timeout_s must be > 0 or None, got {command_timeout_s!r}")
        self.feedback_rate_hz = float(feedback_rate_hz)
        self.slip_noise_std = float(slip_noise_std)
        self.max_wheel_torque_nm = float(max_wheel_torque_nm)
        self.command_timeout_s = command_timeout_s
        self.rng = rng if rng is not None else world.spawn_rng()
        self.errors = errors
        # new random draws from a child generator: the slip-noise stream is unchanged
        self.gyro = (Gyro(gyro, feedback_rate_hz, self.rng.spawn(1)[0])
                     if gyro is not None else None)
        self._cmd = [0.0, 0.0]           # commanded wheel speeds (rad/s)
        self._target = [0.0, 0.0]        # acceleration-limited targets (rad/s)
        self._last_cmd_time_s = world.time_s
        self._watchdog = False
        self._closed = False
        self._joints = list(world.wheel_joints)
        self._angle0 = self._joint_angles()
        self._enc = [0.0, 0.0]           # encoder angle incl. slip error (rad)
        self._enc_last_angle = list(self._angle0)
        self._sample_index = 0
        self._t0_s = world.time_s
        self._next_sample_s = world.time_s
        self._latest: WheelFeedback | None = None
        self.feedback_log: list[WheelFeedback] | None = None
        """Set to a list to record every feedback sample (not only the newest)."""
        self._apply_motors()
        world.add_step_callback(self._pre_step, before=True)
        world.add_step_callback(self._post_step)
        self._post_step()                # sample at t0

    # -------------------------------------------------------------- commands
    def set_wheel_velocities(self, left_rad_s: float, right_rad_s: float) -> None:
        """Command wheel angular velocities (rad/s), clipped to ``max_wheel_speed_rad_s``."""
        for name, v in (("left_rad_s", left_rad_s), ("right_rad_s", right_rad_s)):
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v!r}")
        lim = self.wheel.max_wheel_speed_rad_s
        self._cmd = [min(max(float(left_rad_s), -lim), lim),
                     min(max(float(right_rad_s), -lim), lim)]
        self._last_cmd_time_s = self.world.time_s
        self._watchdog = False

    def stop(self) -> None:
        """Command zero wheel speed (decelerating at the acceleration limit)."""
        if not self._closed:
            self._cmd = [0.0, 0.0]
            self._last_cmd_time_s = self.world.time_s

    def latest_feedback(self) -> WheelFeedback | None:
        return self._latest

    def tick(self) -> WheelFeedback | None:
        """Step the world by one control period (240 / control_rate_hz physics steps).

        Raises
        ------
        BaseUnreachable
            The PyBullet client is no longer connected to its physics server. Any other
            ``pybullet.error`` (the client still connected: a bug) propagates unchanged.
        """
        if self._closed:
            raise ValueError("tick() on a closed SimDriveBase")
        try:
            self.world.step(self._steps_per_tick)
        except p.error as exc:
            client = self.world.client
            if client >= 0 and p.isConnected(physicsClientId=client):
                raise
            raise BaseUnreachable(f"PyBullet physics server of client {client} is gone "
                                  f"({exc})") from exc
        return self._latest

    @property
    def link_up(self) -> bool:
        """False once the world's PyBullet client has lost its physics server."""
        client = self.world.client
        return client >= 0 and bool(p.isConnected(physicsClientId=client))

    @property
    def commanded_wheel_velocities(self) -> tuple[float, float]:
        return self._cmd[0], self._cmd[1]

    def close(self) -> None:
        """Stop commanding the wheels (the world stays open; close it separately)."""
        self._cmd = [0.0, 0.0]
        self._closed = True

    # ------------------------------------------------------------- internals
    def _joint_angles(self) -> list[float]:
        states = p.getJointStates(self.world.robot_id, self._joints,
                                  physicsClientId=self.world.client)
        return [s[0] for s in states]

    def _apply_motors(self) -> None:
        p.setJointMotorControlArray(
            self.world.robot_id, self._joints, p.VELOCITY_CONTROL,
            targetVelocities=self._target, forces=[self.max_wheel_torque_nm] * 2,
            physicsClientId=self.world.client)

    def _pre_step(self) -> None:
        if (self.command_timeout_s is not None and not self._watchdog
                and self.world.time_s - self._last_cmd_time_s > self.command_timeout_s):
            self._cmd = [0.0, 0.0]
            self._watchdog = True
        dv = self.wheel.max_wheel_accel_rad_s2 / PHYSICS_RATE_HZ
        changed = False
        for i in (0, 1):
            err = self._cmd[i] - self._target[i]
            if err != 0.0:
                self._target[i] += min(max(err, -dv), dv)
                changed = True
        if changed:
            self._apply_motors()

    def _post_step(self) -> None:
        t = self.world.time_s
        if t + 1e-9 < self._next_sample_s:
            return
        angles = self._joint_angles()
        inc = [0.0, 0.0]
        for i in (0, 1):
            d = angles[i] - self._enc_last_angle[i]
            if self.slip_noise_std > 0.0:
                d *= 1.0 + self.slip_noise_std * float(self.rng.standard_normal())
            inc[i] = d
            self._enc_last_angle[i] = angles[i]
        if self.errors is not None:
            inc = list(self.errors.encoder_increments(inc[0], inc[1],
                                                      1.0 / self.feedback_rate_hz, self.wheel))
        self._enc[0] += inc[0]
        self._enc[1] += inc[1]
        gyro_z = None
        if self.gyro is not None:
            _, ang_vel = p.getBaseVelocity(self.world.robot_id,
                                           physicsClientId=self.world.client)
            gyro_z = self.gyro.measure(float(ang_vel[2]))
        k = self.wheel.ticks_per_rev / (2.0 * math.pi)
        flags = StatusFlags.NONE
        if self.world.in_contact():
            flags |= StatusFlags.BUMPER
        if self._watchdog:
            flags |= StatusFlags.WATCHDOG_TRIPPED
        fb = WheelFeedback(
            device_time_us=int(round(t * 1e6)),
            ticks_left=_wrap_int32(int(round(self._enc[0] * k))),
            ticks_right=_wrap_int32(int(round(self._enc[1] * k))),
            flags=flags, gyro_z_rad_s=gyro_z)
        self._latest = fb
        if self.feedback_log is not None:
            self.feedback_log.append(fb)
        self._sample_index += 1
        self._next_sample_s = self._t0_s + self._sample_index / self.feedback_rate_hz


def make_sim(spec: Mapping | None = None, *, seed: int = 0, control_rate_hz: float = 30,
             gui: bool = False, slip_noise_std: float = 0.0, egl: bool = False
             ) -> tuple[SimWorld, SimDriveBase]:
    """A world and its drive base from one seed (``numpy.random.default_rng(seed)``).

    ``egl=True`` loads the EGL renderer plugin into the world (for
    ``SimKinect(renderer="egl")``; the default ``prism`` renderer does not need it).
    """
    rng = np.random.default_rng(seed)
    world = SimWorld(spec, rng=rng, gui=gui, egl=egl)
    try:
        base = SimDriveBase(world, control_rate_hz=control_rate_hz,
                            slip_noise_std=slip_noise_std)
    except BaseException:
        world.close()
        raise
    return world, base
