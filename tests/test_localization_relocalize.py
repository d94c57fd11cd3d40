"""The lost behaviour's state machine: turn at least the minimum, converged on enough
updates in a row, or time out; one event per episode."""

from __future__ import annotations

import math

import pytest

from apfnav.stages.relocalize import RelocalizeParams, Relocalizer


def _spin(rel: Relocalizer, t0: float, yaw0: float, omega: float, dt: float,
          converged_from_s: float, update_every: int = 4, steps: int = 10000):
    """Turn at ``omega`` from ``t0``; the filter runs every ``update_every`` ticks and is
    converged from ``converged_from_s`` on. Returns the resume time (or None)."""
    for k in range(1, steps):
        t = t0 + k * dt
        upd = k % update_every == 0
        if rel.step(t, yaw0 + omega * k * dt, upd, upd and t >= converged_from_s):
            return t
    return None


def test_resumes_after_a_full_turn_and_three_converged_updates():
    rel = Relocalizer(RelocalizeParams(omega_rad_s=0.5, min_turn_rad=2 * math.pi,
                                       converged_updates=3, timeout_s=60.0))
    assert rel.command().v_m_s == 0.0
    rel.start(40.0, 3.0, "likelihood")           # yaw near +pi: the turn wraps
    assert rel.lost and rel.command().omega_rad_s == 0.5
    # converged early (after 2 s), but a full turn takes 2 pi / 0.5 = 12.566 s: the
    # first tick past it, k = ceil(60 pi) = 377
    t = _spin(rel, 40.0, 3.0, 0.5, 1 / 30, converged_from_s=42.0)
    assert t == pytest.approx(40.0 + 377 / 30, abs=1e-9)
    assert not rel.lost
    (e,) = rel.events
    assert e["converged"] and e["reason"] == "likelihood"
    assert e["turn_rad"] == pytest.approx(0.5 * (t - 40.0), rel=1e-9)
    # converged only late: the updates at k = 600, 604, 608 (from t = 120 s) make three
    rel.start(100.0, 0.0, "beam_fit")
    t = _spin(rel, 100.0, 0.0, 0.5, 1 / 30, converged_from_s=119.99)
    assert t == pytest.approx(100.0 + 608 / 30, abs=1e-9)
    assert rel.summary()["localization_recoveries"] == 2


def test_times_out_and_a_disabled_behaviour_never_starts():
    rel = Relocalizer(RelocalizeParams(timeout_s=20.0))
    rel.start(0.0, 0.0, "likelihood")
    t = _spin(rel, 0.0, 0.0, 0.5, 1 / 30, converged_from_s=math.inf)
    assert t == pytest.approx(20.0, abs=1 / 30 + 1e-9)
    s = rel.summary()
    assert s["localization_recoveries"] == 1 and s["localization_recovered"] == 0
    assert s["localization_lost_s"] == pytest.approx(20.0, abs=0.04)
    off = Relocalizer(RelocalizeParams(enabled=False))
    off.start(0.0, 0.0, "likelihood")
    assert not off.lost and not off.step(1.0, 0.5, True, True)
