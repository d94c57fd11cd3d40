"""Known answers for the pieces the session uses to survive faults: the link watch,
the session clock, the goal verdict, the signal context and the fault injector."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
from apfnav.bridge.fault_proxy import FaultRates, apply_faults
from apfnav.robot.drive import WheelFeedback

from apfnav.link_watch import LinkState, LinkWatch, SessionClock
from apfnav.outcome import goal_reached, has_ground_truth, session_success
from apfnav.signals import SignalInterrupt, interrupt_on_signals


def run_watch(watch, events):
    """events: (now_s, fresh, link_up) -> the list of states."""
    return [watch.update(t, fresh=f, link_up=u) for t, f, u in events]


def test_link_watch_stops_then_loses_after_timeout_plus_window():
    w = LinkWatch(link_timeout_s=0.5, reconnect_s=1.0)
    # fresh feedback every 0.1 s until t = 1.0, then silence; ticks every 0.1 s
    times = np.round(np.arange(0.0, 3.01, 0.1), 10)
    states = run_watch(w, [(t, t <= 1.0, True) for t in times])
    by_t = dict(zip(times.tolist(), states, strict=True))
    assert all(by_t[t] is LinkState.OK for t in times if t <= 1.5)
    assert by_t[1.6] is LinkState.STOPPING          # first tick with silence > 0.5 s
    assert all(by_t[t] is LinkState.RECONNECTING for t in times if 1.6 < t <= 2.6)
    assert by_t[2.7] is LinkState.LOST              # down for more than 1.0 s
    assert w.outages == 1 and w.recoveries == 0


def test_link_watch_base_link_down_stops_at_once_and_recovers():
    w = LinkWatch(link_timeout_s=0.5, reconnect_s=1.0)
    states = run_watch(w, [(0.0, True, True), (0.1, True, False), (0.2, False, False),
                           (0.3, True, True), (0.4, True, True)])
    assert states == [LinkState.OK, LinkState.STOPPING, LinkState.RECONNECTING,
                      LinkState.OK, LinkState.OK]
    assert w.outages == 1 and w.recoveries == 1
    assert w.down_s == pytest.approx(0.2) and w.last_outage_s == pytest.approx(0.2)


def test_link_watch_never_answering_base_is_lost():
    w = LinkWatch(link_timeout_s=0.2, reconnect_s=0.3)
    states = run_watch(w, [(t, False, True) for t in (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.7)])
    assert states[:3] == [LinkState.OK] * 3
    assert states[3] is LinkState.STOPPING and states[-1] is LinkState.LOST


def test_lockstep_link_watch_counts_exchanges_not_wall_time():
    w = LinkWatch(link_timeout_s=0.1, reconnect_s=1.0, lockstep=True)
    # fresh exchanges 2 s apart (a loaded machine): far past the wall-clock timeout, ok
    states = run_watch(w, [(0.0, True, True), (2.0, True, True), (4.0, True, True),
                           # one unanswered exchange: down at once; then the window
                           (4.1, False, True), (4.6, False, True), (5.2, False, True)])
    assert states == [LinkState.OK] * 3 + [LinkState.STOPPING, LinkState.RECONNECTING,
                                           LinkState.LOST]
    assert w.missed_exchanges == 3 and w.summary()["lockstep"] is True
    w = LinkWatch(link_timeout_s=0.1, reconnect_s=1.0, lockstep=True)
    states = run_watch(w, [(0.0, True, True), (0.1, True, False), (0.2, True, True)])
    assert states == [LinkState.OK, LinkState.STOPPING, LinkState.OK]  # port failed, back


def test_link_watch_rejects_bad_parameters():
    with pytest.raises(ValueError, match="link_timeout_s"):
        LinkWatch(0.0, 1.0)
    with pytest.raises(ValueError, match="reconnect_s"):
        LinkWatch(1.0, float("nan"))


def fb(us):
    return WheelFeedback(us, 0, 0)


def test_session_clock_starts_at_session_start_whatever_the_uptime():
    clock = SessionClock(period_s=0.1)
    # a device up for 8 s: the first feedback reads one period into the session
    assert clock.update(fb(8_000_000)) == (pytest.approx(0.1), True)
    assert clock.update(fb(8_100_000)) == (pytest.approx(0.2), True)
    assert clock.update(fb(8_100_000)) == (pytest.approx(0.2), False)  # stale: stands still
    # a simulated base starting at 0 reads as its own clock
    sim = SessionClock(period_s=0.1)
    assert sim.update(fb(100_000))[0] == pytest.approx(0.1)
    assert sim.update(fb(200_000))[0] == pytest.approx(0.2)


def test_session_clock_without_feedback_advances_by_periods():
    clock = SessionClock(period_s=0.25)
    assert clock.update(None) == (0.25, False)
    assert clock.update(None) == (0.5, False)
    assert clock.update(fb(5_000_000))[0] == pytest.approx(0.75)


def test_goal_verdict_with_and_without_ground_truth():
    tol = 0.2
    assert goal_reached(True, 0.3, ground_truth=True, tolerance_m=tol)        # <= 2 tol
    assert not goal_reached(True, 0.5, ground_truth=True, tolerance_m=tol)    # truth says no
    assert goal_reached(True, 5.0, ground_truth=False, tolerance_m=tol)       # estimate only
    assert not goal_reached(False, 0.0, ground_truth=False, tolerance_m=tol)
    assert has_ground_truth("sim", False) and has_ground_truth("serial", True)
    assert not has_ground_truth("serial", False)
    assert session_success(True, None, False, "goal_reached")
    assert not session_success(True, 1, False, "goal_reached")
    assert not session_success(False, 0, False, "link_lost")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_raise_keyboard_interrupt_and_handlers_are_restored(sig):
    before = signal.getsignal(sig)
    with pytest.raises(KeyboardInterrupt) as info, interrupt_on_signals():
        os.kill(os.getpid(), sig)
        for _ in range(1000):  # the handler runs between bytecodes
            pass
    assert isinstance(info.value, SignalInterrupt) and info.value.signum == sig
    assert signal.getsignal(sig) is before


def test_apply_faults_rates_are_statistical():
    rng = np.random.default_rng(0)
    data = bytes(100_000)
    assert apply_faults(data, FaultRates(), rng) == data
    out = apply_faults(data, FaultRates(drop=0.1), rng)
    assert abs(len(out) - 90_000) < 5 * np.sqrt(100_000 * 0.1 * 0.9)
    out = apply_faults(data, FaultRates(duplicate=0.05), rng)
    assert abs(len(out) - 105_000) < 5 * np.sqrt(100_000 * 0.05 * 0.95)
    out = np.frombuffer(apply_faults(data, FaultRates(corrupt=0.01), rng), np.uint8)
    flipped = out != 0
    assert abs(int(flipped.sum()) - 1000) < 5 * np.sqrt(1000)
    # exactly one bit per corrupted byte
    assert set(np.unique(out[flipped])) <= {1, 2, 4, 8, 16, 32, 64, 128}
    with pytest.raises(ValueError, match="drop"):
        FaultRates(drop=1.5)


class _DyingBase:
    """A drive base whose stepping fails after ``ok_ticks`` ticks (BaseUnreachable)."""

    control_period_s = 0.1

    def __init__(self, ok_ticks):
        self.ok_ticks, self.n, self.stopped = ok_ticks, 0, 0
        self.link_up = True

    def set_twist(self, v, w):
        pass

    def tick(self):
        from apfnav.robot.drive import BaseUnreachable

        self.n += 1
        if self.n > self.ok_ticks:
            raise BaseUnreachable("physics server gone")
        return WheelFeedback(self.n * 100_000, 0, 0)

    def stop(self):
        self.stopped += 1


def test_guard_treats_a_base_that_cannot_step_as_link_down():
    from apfnav.link_watch import BaseGuard

    base = _DyingBase(ok_ticks=3)
    wall = iter(np.arange(0.0, 10.0, 0.1).tolist())
    paced = []
    guard = BaseGuard(base, LinkWatch(0.5, 0.5), wall=lambda: next(wall), pace=paced.append)
    states = [guard.tick(0.2, 0.0).state for _ in range(12)]
    assert paced == [base.control_period_s] * 9  # each failed tick waits one period
    assert states[:3] == [LinkState.OK] * 3
    assert states[3] is LinkState.STOPPING and base.stopped == 1
    assert states[-1] is LinkState.LOST
    assert "physics server gone" in guard.describe_loss("sim")
