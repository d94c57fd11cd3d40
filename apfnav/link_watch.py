"""Watching the drive base: link loss, reconnect window, and the session clock.

A session must not keep commanding wheels it cannot hear from. Each control
tick the loop asks :class:`BaseGuard` to tick the base; the guard feeds
:class:`LinkWatch` the wall time and whether *fresh* feedback arrived (the
device clock moved) and the base's own link state, and acts on its answer:

* ``ok`` -- fresh feedback within ``link_timeout_s`` and the link up: go on;
* ``stopping`` -- the first tick the link is judged down: the wheels are
  commanded to stop (a STOP frame on a serial base), the pipeline pauses;
* ``reconnecting`` -- still down, for at most ``reconnect_s`` after that: the
  wheels stay commanded to zero while the serial base reopens the port;
* ``lost`` -- down for longer than ``link_timeout_s + reconnect_s`` since the
  last fresh feedback: the session ends with ``end_reason: link_lost``.

Fresh feedback (and the link up again) during ``reconnecting`` returns to ``ok``.

**Lockstep** (``lockstep=True``): the device's clock advances only when the host steps
it, so a device that has not answered has not moved, and a slow answer (a loaded
machine) is no danger. The link timeout is then counted in exchanges, not wall time:
the link is down when one exchange brings no fresh feedback (the serial base gave up
after retransmitting for its wall-clock budget, ``driver.serial.lockstep_reply_timeout_s``)
or when the base reports its link down (the port failed). ``link_timeout_s`` is not
applied, so an exchange longer than it does not pause the pipeline and the run still
reproduces the direct one. The reconnect window stays wall-clock (docs/protocol.md
section 8).

:class:`SessionClock` gives session time from the device clock, starting at the
session's start whatever the device's uptime: ``t = device_time - t0`` with
``t0 = first device time - one control period`` (the first feedback answers the
first period, so a simulated base starting at 0 reads exactly as before).
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from apfnav.robot.drive import BaseUnreachable, DriveBase, WheelFeedback


class LinkState(str, enum.Enum):
    """What :meth:`LinkWatch.update` answers."""

    OK = "ok"
    STOPPING = "stopping"
    RECONNECTING = "reconnecting"
    LOST = "lost"


class LinkWatch:
    """Decide, each tick, whether the drive base is still there.

    Parameters
    ----------
    link_timeout_s:
        No fresh feedback for this long (s, wall clock), or the base reports its
        link down, means the link is down.
    reconnect_s:
        After the link went down, keep the wheels stopped and wait this long (s) for
        it to come back before giving up.
    lockstep:
        Count the timeout in exchanges: down after one tick without fresh feedback
        (``link_timeout_s`` unused); see the module docstring.

    Attributes
    ----------
    outages: times the link went down; recoveries: times it came back.
    missed_exchanges: lockstep ticks that brought no fresh feedback.
    down_s: total wall time spent down (s), the current outage included.
    last_outage_s: length of the current or last outage (s).
    """

    def __init__(self, link_timeout_s: float, reconnect_s: float, *,
                 lockstep: bool = False) -> None:
        for name, v in (("link_timeout_s", link_timeout_s), ("reconnect_s", reconnect_s)):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v!r}")
        if link_timeout_s <= 0:
            raise ValueError(f"link_timeout_s must be > 0, got {link_timeout_s!r}")
        self.link_timeout_s = float(link_timeout_s)
        self.reconnect_s = float(reconnect_s)
        self.lockstep = bool(lockstep)
        self.missed_exchanges = 0
        self.state = LinkState.OK
        self.outages = 0
        self.recoveries = 0
        self._last_fresh_s: float | None = None
        self._down_since_s: float | None = None
        self._down_total_s = 0.0
        self._last_now_s = 0.0
        self.last_outage_s = 0.0

    @property
    def down_s(self) -> float:
        cur = 0.0 if self._down_since_s is None else self._last_now_s - self._down_since_s
        return self._down_total_s + cur

    @property
    def silent_s(self) -> float:
        """Wall time since the last fresh feedback (s)."""
        return 0.0 if self._last_fresh_s is None else self._last_now_s - self._last_fresh_s

    def update(self, now_s: float, *, fresh: bool, link_up: bool = True) -> LinkState:
        """Account one tick at wall time ``now_s`` (s) and return the link's state.

        ``fresh``: feedback newer than the last tick's arrived. ``link_up``: the
        base's own verdict (:attr:`apfnav.robot.drive.DriveBase.link_up`). The first
        call starts the clock, so a base that never answers is lost after
        ``link_timeout_s + reconnect_s``.
        """
        self._last_now_s = now_s
        if self._last_fresh_s is None:
            self._last_fresh_s = now_s
        if fresh and link_up:
            self._last_fresh_s = now_s
        if self.lockstep:
            self.missed_exchanges += not fresh
            down = not (fresh and link_up)
        else:
            down = not link_up or now_s - self._last_fresh_s > self.link_timeout_s
        if not down:
            if self._down_since_s is not None:
                self.last_outage_s = now_s - self._down_since_s
                self._down_total_s += self.last_outage_s
                self._down_since_s = None
                self.recoveries += 1
            self.state = LinkState.OK
            return self.state
        if self._down_since_s is None:
            self._down_since_s = now_s
            self.outages += 1
            self.state = LinkState.STOPPING
            return self.state
        self.last_outage_s = now_s - self._down_since_s
        self.state = (LinkState.LOST if self.last_outage_s > self.reconnect_s
                      else LinkState.RECONNECTING)
        return self.state

    def summary(self) -> dict[str, float | int | str | bool]:
        """``{state, outages, recoveries, down_s, lockstep, missed_exchanges}`` for
        ``summary.json``."""
        return {"state": self.state.value, "outages": self.outages,
                "recoveries": self.recoveries, "down_s": self.down_s,
                "lockstep": self.lockstep, "missed_exchanges": self.missed_exchanges}


class SessionClock:
    """Session time (s) from device feedback, zero at the session's start.

    Parameters
    ----------
    period_s:
        The control period (s): the time of the first feedback (or the device's own
        time, if it is less: a device that started with the session, like the simulated
        base), and the step used while no feedback has arrived yet.
    """

    def __init__(self, period_s: float) -> None:
        self.period_s = float(period_s)
        self._t0_us: int | None = None
        self._last_us: int | None = None
        self.t_s = 0.0

    def update(self, fb: WheelFeedback | None) -> tuple[float, bool]:
        """``(session time in s, fresh)`` after a tick that returned ``fb``.

        ``fresh`` is True when ``fb`` carries a device time other than the last one.
        Without any feedback yet the clock advances by one period per call; with stale
        feedback it stands still (the link watch decides what that means).
        """
        if fb is None:
            if self._t0_us is None:
                self.t_s += self.period_s
            return self.t_s, False
        us = int(fb.device_time_us)
        if self._t0_us is None:
            # the device's time at the session's start: one period before its first
            # feedback, or its own zero when it started with the session (simulated)
            self._t0_us = max(us - round(self.period_s * 1e6), 0) - round(self.t_s * 1e6)
        fresh = us != self._last_us
        self._last_us = us
        self.t_s = (us - self._t0_us) * 1e-6
        return self.t_s, fresh


@dataclass(frozen=True)
class GuardedTick:
    """One tick through :class:`BaseGuard`: the feedback, session time (s), link state."""

    feedback: WheelFeedback | None
    t_s: float
    state: LinkState


class BaseGuard:
    """Tick a drive base and stop its wheels as soon as the link is judged down.

    Parameters
    ----------
    base: the drive base (simulated or serial).
    watch: the :class:`LinkWatch` deciding the link's state.
    clock: the :class:`SessionClock` (default: one at ``base.control_period_s``).
    wall: wall clock (s), ``time.monotonic``.
    pace: called with ``base.control_period_s`` after a tick whose base raised
        :class:`apfnav.robot.drive.BaseUnreachable` (``time.sleep``): a base that fails
        at once (a simulator whose physics server is gone) is retried at the control
        rate through the reconnect window instead of in a busy loop.

    Attributes
    ----------
    stops: STOP commands sent because the link went down.
    last_error: the message of the last :class:`apfnav.robot.drive.BaseUnreachable`
        raised by the base (treated as the link down), or None.
    """

    def __init__(self, base: DriveBase, watch: LinkWatch, clock: SessionClock | None = None,
                 wall: Callable[[], float] = time.monotonic,
                 pace: Callable[[float], None] = time.sleep) -> None:
        self.base = base
        self.watch = watch
        self.clock = clock or SessionClock(base.control_period_s)
        self.wall = wall
        self.pace = pace
        self.stops = 0
        self.last_error: str | None = None

    def tick(self, v_m_s: float, omega_rad_s: float) -> GuardedTick:
        """Command the twist (zero unless the link is ok), tick, and judge the link."""
        if self.watch.state is not LinkState.OK:
            v_m_s = omega_rad_s = 0.0
        unreachable = False
        try:
            self.base.set_twist(v_m_s, omega_rad_s)
            fb = self.base.tick()
            link_up = self.base.link_up
        except BaseUnreachable as exc:  # e.g. a simulated base that can no longer step
            fb, link_up, unreachable = None, False, True
            self.last_error = str(exc)
        t_s, fresh = self.clock.update(fb) if fb is not None else (self.clock.t_s, False)
        state = self.watch.update(self.wall(), fresh=fresh, link_up=link_up)
        if state is LinkState.STOPPING:
            self.stops += 1
            try:
                self.base.stop()
            except BaseUnreachable:
                pass
        if unreachable:  # after the stop: retry at the control rate, not in a busy loop
            self.pace(self.base.control_period_s)
        return GuardedTick(fb, t_s, state)

    def describe_loss(self, port: str) -> str:
        """The message for ``end_reason: link_lost``, naming the port."""
        w = self.watch
        why = f"; {self.last_error}" if self.last_error else ""
        timeout = ("one unanswered lockstep exchange" if w.lockstep
                   else f"link timeout {w.link_timeout_s:g} s")
        return (f"link to the drive base on {port} lost: no feedback for {w.silent_s:.2f} s "
                f"({timeout} + reconnect window {w.reconnect_s:g} s){why}")
