"""Property tests: mass conservation, monotone first entry, the CV contact condition."""

from __future__ import annotations

import numpy as np
import pytest
from apfnav.tracking.collision import cv_time_to_collision
from apfnav.tracking.markov import MarkovPredictor
from apfnav.tracking.tracker import Track
from hypothesis import given, settings
from hypothesis import strategies as st

PRED = MarkovPredictor((-2, -2, 2, 2), 0.25, 0.25)
coord = st.floats(-1.87, 1.87)  # inside the outermost cell centres (no clamping)
vel = st.floats(-1.0, 1.0)


def _track(x, y, vx, vy, var):
    return Track(id=1, x=np.array([x, vx, y, vy]), P=np.diag([1e-3, var, 1e-3, var]),
                 confirmed=True)


@settings(max_examples=40, deadline=None)
@given(coord, coord, vel, vel, st.floats(0.0, 0.2), st.integers(0, 12))
def test_occupancy_is_a_distribution_and_its_mean_starts_at_the_track(x, y, vx, vy, var, n):
    tr = _track(x, y, vx, vy, var)
    p = PRED.predict(tr, n * PRED.step_s)
    assert p.shape == (n + 1, 16, 16)
    assert np.all(p >= 0) and np.allclose(p.sum(axis=(1, 2)), 1.0)
    win = PRED.predict_window(tr, 0.0)
    assert np.allclose(PRED.window_mean_xy(win)[0], [x, y], atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(coord, coord, vel, vel, st.integers(0, 15), st.integers(0, 15), st.integers(1, 6))
def test_first_entry_is_monotone_in_the_target_set(x, y, vx, vy, c0, r0, size):
    tr = _track(x, y, vx, vy, 0.01)
    A = np.zeros((16, 16), bool)
    A[r0:r0 + size, c0:c0 + size] = True
    B = A.copy()
    B[max(r0 - 2, 0):r0 + size + 2, max(c0 - 2, 0):c0 + size + 2] = True
    fa, _ = PRED.first_entry(tr, A, 10)
    fb, _ = PRED.first_entry(tr, B, 10)
    assert np.all(fa >= -1e-15) and fa.sum() <= 1 + 1e-9
    assert np.all(np.cumsum(fb) >= np.cumsum(fa) - 1e-9)  # B contains A: entered no later
    whole, t = PRED.first_entry(tr, np.ones((16, 16), bool), 10)
    assert whole[0] == pytest.approx(1.0, abs=1e-12) and t == pytest.approx(0.0, abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-3, 3), st.floats(-3, 3),
       st.floats(0.05, 2.0))
def test_cv_time_to_collision_is_the_first_contact(px, py, vx, vy, R):
    p, v = np.array([px, py]), np.array([vx, vy])
    t = cv_time_to_collision(p, v, R)
    if t == 0.0:
        assert np.hypot(px, py) <= R
    elif np.isfinite(t):
        assert abs(np.hypot(*(p + v * t)) - R) < 1e-6 * max(1.0, R)
        ts = np.linspace(0, t, 50)[:-1]
        assert np.all(np.hypot(*(p[:, None] + v[:, None] * ts)) >= R - 1e-9)
    else:
        ts = np.linspace(0, 100, 2001)
        assert np.all(np.hypot(*(p[:, None] + v[:, None] * ts)) > R - 1e-6)
