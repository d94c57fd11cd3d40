"""The prediction switch (markov | cv | none), the CV peer's collision probability and
the conflict window ``window_s`` (issues 13 and 15)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.tracking.collision import predict_collision
from apfnav.tracking.cv import ConstantVelocityPredictor, disc_probability
from apfnav.tracking.markov import MarkovPredictor
from apfnav.tracking.predictors import (
    PREDICTORS,
    NullPredictor,
    Predictor,
    make_predictor,
)
from apfnav.tracking.synthetic import crossing_scenario, noisy_detection
from apfnav.tracking.tracker import MultiTargetTracker, Track

BOUNDS = (-5.0, -5.0, 5.0, 5.0)
SENSOR = np.array([0.0, -4.5])


def track(x, y, vx, vy, var_p=1e-4, var_v=1e-3, pid=1, radius=0.25):
    return Track(id=pid, x=np.array([x, vx, y, vy], float),
                 P=np.diag([var_p, var_v, var_p, var_v]), confirmed=True, radius_m=radius)


def test_registry_builds_each_model_and_names_them_on_a_typo():
    assert sorted(PREDICTORS) == ["cv", "markov", "none"]
    for name, cls in (("markov", MarkovPredictor), ("cv", ConstantVelocityPredictor),
                      ("none", NullPredictor)):
        p = make_predictor(name, bounds_m=BOUNDS)
        assert isinstance(p, cls) and isinstance(p, Predictor) and p.name == name
        assert p.counts().shape == (40, 40, 9)
        f = p.flow_grid()
        assert f.traffic.shape == (40, 40) and f.cell_m == 0.25 and f.origin_m == (-5.0, -5.0)
    with pytest.raises(ValueError, match="cv, markov, none"):
        make_predictor("markof", bounds_m=BOUNDS)


def test_flow_grid_counts_the_traffic_the_chain_learned():
    p = make_predictor("markov", bounds_m=BOUNDS)
    tr = track(-2.0, 0.1, 0.5, 0.0)
    tr.history = [(0.05 * k, -2.0 + 0.025 * k, 0.1) for k in range(81)]  # 4 s at 0.5 m/s
    p.learn([tr])
    f = p.flow_grid()
    assert f.traffic.sum() == pytest.approx(16.0)  # 4 s / 0.25 s steps
    row = np.nonzero(f.traffic.sum(axis=1))[0]
    assert len(row) == 1 and f.cell_centres()[row[0], 0, 1] == pytest.approx(0.125)
    for name in ("cv", "none"):
        q = make_predictor(name, bounds_m=BOUNDS)
        q.learn([tr])
        assert not q.flow_grid().traffic.any() and not q.counts().any()


def test_disc_probability_matches_monte_carlo_and_limits():
    rng = np.random.default_rng(0)
    for _ in range(5):
        A = rng.normal(0, 0.2, (2, 2))
        S = A @ A.T + 1e-4 * np.eye(2)
        mu, c, r = rng.normal(0, 0.3, 2), rng.normal(0, 0.3, 2), rng.uniform(0.2, 0.6)
        X = rng.multivariate_normal(mu, S, 200_000)
        mc = float((np.hypot(*(X - c).T) <= r).mean())
        got = disc_probability(mu[None], S[None], c[None], r)[0]
        assert got == pytest.approx(mc, abs=4 * math.sqrt(mc * (1 - mc) / 200_000) + 2e-3)
    tiny = np.diag([1e-10, 1e-10])[None]
    assert disc_probability(np.zeros((1, 2)), tiny, np.array([[0.3, 0.0]]), 0.4)[0] == 1.0
    assert disc_probability(np.zeros((1, 2)), tiny, np.array([[0.5, 0.0]]), 0.4)[0] == 0.0


def test_cv_collision_and_window_of_a_straight_mover_are_the_analytic_ones():
    """Mover at 0.6 m/s along x towards a standing robot: the CV peer predicts the
    collision when the probability reaches the threshold and the window of the conflict
    disc at t = (d -+ R) / v."""
    tr = track(-1.5, 0.0, 0.6, 0.0)
    cv = ConstantVelocityPredictor(BOUNDS, window_quantile=0.5)
    c = cv.predict_collision(np.array([0.0, 1.0]), np.zeros((2, 2)), 0.2, [tr],
                             threshold=0.3, horizon_s=4.0, clearance_m=0.1)
    assert c is not None and c.model == "cv" and c.track_id == 1
    # nearly certain state: the centre enters the 0.45 m disc at (1.5 - 0.45) / 0.6 = 1.75 s
    assert c.time_s == pytest.approx(1.75, abs=0.25)
    d, R = 1.5 + c.point_m[0], 0.2 + 0.25 + 0.1
    assert c.window_s == pytest.approx(((d - R) / 0.6, (d + R) / 0.6), abs=0.02)
    wide = ConstantVelocityPredictor(BOUNDS, window_quantile=0.1).predict_collision(
        np.array([0.0, 1.0]), np.zeros((2, 2)), 0.2, [tr], horizon_s=4.0, clearance_m=0.1)
    assert wide.window_s[0] <= c.window_s[0] and wide.window_s[1] >= c.window_s[1]
    # a mover passing 1.5 m to the side collides with nobody, in any model
    for name in PREDICTORS:
        p = make_predictor(name, bounds_m=BOUNDS)
        assert p.predict_collision(np.array([0.0, 1.0]), np.zeros((2, 2)), 0.2,
                                   [track(-1.5, 1.5, 0.6, 0.0)], horizon_s=4.0) is None
    assert NullPredictor(BOUNDS).predict_collision(np.array([0.0, 1.0]), np.zeros((2, 2)), 0.2,
                                                   [tr], horizon_s=4.0) is None


def test_markov_window_on_tracked_crossing_movers_matches_the_truth():
    """The intrusion scenario (tracking/synthetic.py): at 2 s before entry, a robot standing
    at the crossing point gets ``window_s``; with q = 0.5 both ends are the true times at
    which the mover's centre is within R of the predicted point, to the chain's resolution
    (one cell of travel, cell_m / v, plus one step)."""
    rng = np.random.default_rng(8)
    checked = 0
    for _ in range(6):
        sc = crossing_scenario(rng, speed_m_s=(0.5, 0.9), angle_rad=0.3, start_x_m=1.0)
        m = sc.mover
        trk = MultiTargetTracker()
        pred = MarkovPredictor(BOUNDS, 0.25, 0.25, window_quantile=0.5)
        for t in sc.times_s:
            trk.update([noisy_detection(m.position(t), SENSOR, rng)], t)
            pred.learn(trk.confirmed_tracks)
            if t >= sc.entry_s - 2.0:
                break
        robot = np.repeat(sc.crossing_xy_m[None], 2, axis=0)
        c = pred.predict_collision(np.array([0.0, 1.0]), robot, 0.2, trk.confirmed_tracks,
                                   threshold=0.3, horizon_s=4.0, clearance_m=0.1)
        assert c is not None and c.model == "markov"
        R = 0.2 + trk.confirmed_tracks[0].radius_m + 0.1
        ts = np.arange(0.0, 8.0, 0.005)
        inside = np.hypot(*(m.position(t + ts) - c.point_m).T) <= R
        true_in, true_out = ts[np.argmax(inside)], ts[len(ts) - 1 - np.argmax(inside[::-1])]
        speed = m.speed_m_s
        tol = 0.25 / speed + 0.25
        assert c.window_s[0] == pytest.approx(true_in, abs=tol)
        assert c.window_s[1] == pytest.approx(true_out, abs=tol)
        assert c.window_s[0] <= c.time_s + 1e-9 <= c.window_s[1]
        checked += 1
    assert checked == 6


def test_function_and_method_agree_and_window_args_are_checked():
    tr = track(-1.5, 0.0, 0.6, 0.0)
    pred = MarkovPredictor(BOUNDS)
    a = pred.predict_collision(np.array([0.0, 1.0]), np.zeros((2, 2)), 0.2, [tr], horizon_s=4.0)
    b = predict_collision(np.array([0.0, 1.0]), np.zeros((2, 2)), 0.2, [tr], pred,
                          horizon_s=4.0)
    assert a.time_s == b.time_s and a.window_s == b.window_s and a.window_s is not None
    with pytest.raises(ValueError, match="window_quantile"):
        MarkovPredictor(BOUNDS, window_quantile=0.7)
    with pytest.raises(ValueError, match="clearance_m"):
        pred.predict_collision(np.array([0.0]), np.zeros((1, 2)), 0.2, [tr], clearance_m=-1)
    # a standing person never leaves within the horizon: t_out is inf
    c = pred.predict_collision(np.array([0.0]), np.zeros((1, 2)), 0.2,
                               [track(0.3, 0.0, 0.0, 0.0)], horizon_s=2.0)
    assert c.time_s == 0.0 and c.window_s[0] == 0.0 and math.isinf(c.window_s[1])


def test_config_switch_builds_each_model_and_rejects_bad_values():
    from pathlib import Path

    from apfnav.tracking.tracker import TrackerParams

    from apfnav.config import load_config
    from apfnav.errors import InputError

    cfg_file = sorted((Path(__file__).resolve().parents[1] / "configs").glob("*.yaml"))[0]
    for name, cls in (("markov", MarkovPredictor), ("cv", ConstantVelocityPredictor),
                      ("none", NullPredictor)):
        cfg = load_config(cfg_file, [f"tracking.prediction.model={name}"])
        p = make_predictor(cfg.tracking.prediction.model, **cfg.predictor_kwargs())
        assert isinstance(p, cls)
    assert isinstance(MarkovPredictor(**load_config(cfg_file).predictor_kwargs()),
                      MarkovPredictor)  # the default stays the Markov chain
    tp = load_config(cfg_file, ["tracking.tracker.min_displacement_m=0.4"]).tracker_params()
    assert isinstance(tp, TrackerParams) and tp.min_displacement_m == 0.4
    with pytest.raises(InputError, match="model"):
        load_config(cfg_file, ["tracking.prediction.model=markof"])
    with pytest.raises(InputError, match="coast_process_noise_m_s2"):
        load_config(cfg_file, ["tracking.tracker.coast_process_noise_m_s2=0.1"])
