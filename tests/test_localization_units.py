"""Known answers for the localization building blocks: scan from depth, likelihood
field, motion model, resampling, KLD bound, cluster estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.localization import LikelihoodField, depth_to_scan
from apfnav.localization.cluster import best_cluster
from apfnav.localization.motion import odometry_delta, sample_motion_diff, sample_motion_omni
from apfnav.localization.resample import kld_count, kld_limit, low_variance_resample
from apfnav.localization.scan import Scan, beams_on_movers
from apfnav.localization.synthetic import cast_scan, kinect_angles, l_room
from apfnav.robot.odometry import wrap_angle
from scipy import stats


def test_depth_to_scan_flat_wall_and_nearest_in_band():
    h, w, fx, cx, cy = 48, 64, 55.0, 31.5, 23.5
    depth = np.full((h, w), 2.0)
    depth[0:5, :] = 0.5            # outside the 10-row band: ignored
    depth[22, 10] = 1.2            # inside the band: the nearest valid wins
    depth[15:35, 40] = 0.0         # the whole band of column 40 has no reading
    depth[23, 50] = 0.3            # below range_min: ignored, the wall behind counts
    scan = depth_to_scan(depth, fx, cx, cy, scan_height=10, range_min_m=0.45,
                         range_max_m=4.0)
    u = np.arange(w) - cx
    expect = 2.0 * np.sqrt((u / fx) ** 2 + 1.0)
    expect[10] = 1.2 * math.sqrt((u[10] / fx) ** 2 + 1.0)
    expect[40] = np.inf
    np.testing.assert_allclose(scan.ranges_m, expect)
    np.testing.assert_allclose(scan.angles_rad, np.arctan2(-u, fx))
    assert scan.angles_rad[0] > 0 > scan.angles_rad[-1]      # left of the image first


def test_likelihood_field_perfect_scan_and_offsets():
    occ, res, org = l_room()
    f = LikelihoodField(occ, res, org, range_max_m=4.0)
    pose = np.array([1.5, 1.5, 0.3])
    scan = cast_scan(f, pose, kinect_angles(60))
    ok = np.isfinite(scan.ranges_m)
    # every beam ends in a wall's surface cell, whose centre is half a cell from the
    # boundary: d = 0.025 m, pz = z_hit exp(-d^2 / 2 sigma^2) + z_rand / range_max
    p = f.weights(pose[None], scan.ranges_m[ok], scan.angles_rad[ok])
    pz = 0.5 * math.exp(-0.025 ** 2 / (2 * 0.2 ** 2)) + 0.5 / 4.0
    assert p[0] == pytest.approx(1.0 + ok.sum() * pz ** 3, rel=1e-5)
    off = pose + np.array([[0.2, 0, 0], [0, 0.2, 0], [0, 0, 0.1], [-0.2, 0.1, -0.1]])
    assert np.all(f.weights(off, scan.ranges_m[ok], scan.angles_rad[ok]) < p[0])
    # off the map every beam scores the value at the cap
    far = f.weights(np.array([[-50.0, -50.0, 0.0]]), scan.ranges_m[ok], scan.angles_rad[ok])
    assert far[0] == pytest.approx(1.0 + ok.sum() * f.pz3_off_map, rel=1e-5)


def test_free_pose_sampling_is_uniform_over_free_cells():
    occ, res, org = l_room()
    f = LikelihoodField(occ, res, org)
    P = f.sample_free_poses(20000, np.random.default_rng(3))
    col, row = f.cells(P[:, :2])
    assert not occ[row, col].any()
    left = (P[:, 0] < 4.0).mean()
    free_left = (~occ[:, :80]).sum() / (~occ).sum()
    assert left == pytest.approx(free_left, abs=0.015)     # 4 sigma of a binomial share
    assert stats.kstest((P[:, 2] + np.pi) / (2 * np.pi), "uniform").pvalue > 1e-3


def test_motion_model_noise_free_is_exact_and_noise_matches_alphas():
    rng = np.random.default_rng(0)
    old, new = (1.0, 2.0, 0.5), (1.0 + math.cos(0.5), 2.0 + math.sin(0.5), 0.5)
    rot1, trans, rot2 = odometry_delta(old, new)
    assert (rot1, trans, rot2) == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)
    P = np.tile([0.0, 0.0, 0.0], (20000, 1))
    exact = sample_motion_diff(P[:3], old, new, (0, 0, 0, 0), rng)
    np.testing.assert_allclose(exact, [[1.0, 0.0, 0.0]] * 3, atol=1e-12)
    # straight 1 m: trans sd = sqrt(alpha3) = 0.2 m, heading sd = sqrt(2 alpha2) rad
    out = sample_motion_diff(P, old, new, (0.0, 0.01, 0.04, 0.0), rng)
    trans_hat = np.hypot(out[:, 0], out[:, 1])
    assert trans_hat.std() == pytest.approx(0.2, rel=0.03)
    assert out[:, 2].std() == pytest.approx(math.sqrt(2 * 0.01), rel=0.03)
    # driving backwards is not a half turn: rot noise uses min(|rot|, |pi - rot|)
    back = (1.0 - math.cos(0.5), 2.0 - math.sin(0.5), 0.5)
    out = sample_motion_diff(P, old, back, (1.0, 0.0, 0.0, 0.0), rng)
    assert out[:, 2].std() < 1e-9
    omni = sample_motion_omni(P, old, new, (0.0, 0.0, 0.0, 0.0, 0.09), rng)
    lateral = omni[:, 1]                   # heading 0 particles: strafe is along y
    assert lateral.std() == pytest.approx(0.3, rel=0.03)


def test_low_variance_resampling_counts_are_floor_or_ceil():
    rng = np.random.default_rng(1)
    for _ in range(20):
        w = rng.random(50) ** 3
        n = 500
        counts = np.bincount(low_variance_resample(w, n, rng), minlength=50)
        expect = n * w / w.sum()
        assert counts.sum() == n
        assert np.all(counts >= np.floor(expect) - 1e-9)
        assert np.all(counts <= np.ceil(expect) + 1e-9)


def test_kld_limit_is_the_wilson_hilferty_chi_square_quantile():
    z = stats.norm.ppf(0.99)
    for k in (5, 20, 100, 1000):
        n = kld_limit(k, 0.05, z, 1, 10 ** 9)
        assert n == pytest.approx(stats.chi2.ppf(0.99, k - 1) / (2 * 0.05), rel=0.01)
    assert kld_limit(1, 0.05, 0.99, 500, 2000) == 2000
    assert kld_limit(2, 0.05, 0.99, 500, 2000) == 500


def test_kld_count_stops_at_the_first_n_above_the_limit():
    m = 2000
    bins = np.zeros((m, 3), dtype=int)
    bins[:, 0] = np.arange(m) % 3                 # three bins, all hit in the first 3 draws
    limit = int(kld_limit(3, 0.01, 0.99, 5, m))
    assert kld_count(bins, 0.01, 0.99, 5, m) == limit + 1
    spread = np.column_stack([np.arange(m), np.zeros(m), np.zeros(m)]).astype(int)
    assert kld_count(spread, 0.05, 0.99, 5, m) == m   # every draw a new bin: keep all


def test_cluster_estimate_picks_the_heavier_cluster_and_wraps_heading():
    rng = np.random.default_rng(2)
    a = np.column_stack([rng.normal(1.0, 0.05, 300), rng.normal(1.0, 0.05, 300),
                         rng.normal(math.pi, 0.05, 300)])       # straddles +-pi
    a[:, 2] = wrap_angle(a[:, 2])
    b = np.column_stack([rng.normal(4.0, 0.05, 300), rng.normal(2.0, 0.05, 300),
                         rng.normal(0.0, 0.05, 300)])
    w = np.r_[np.full(300, 0.7 / 300), np.full(300, 0.3 / 300)]
    est = best_cluster(np.r_[a, b], w)
    assert est.clusters == 2 and est.weight == pytest.approx(0.7)
    assert est.mean[:2] == pytest.approx(a[:, :2].mean(axis=0), abs=1e-9)
    assert abs(wrap_angle(est.mean[2] - math.pi)) < 0.02
    assert math.sqrt(est.cov[2, 2]) == pytest.approx(0.05, rel=0.2)


def test_beams_on_movers_flags_exactly_the_beams_that_hit_them():
    occ, res, org = l_room()
    f = LikelihoodField(occ, res, org)
    pose = np.array([1.5, 1.5, 0.3])
    person = np.array([[1.5 + 0.9 * math.cos(0.3), 1.5 + 0.9 * math.sin(0.3), 0.25]])
    ang = kinect_angles(160)
    scan = cast_scan(f, pose, ang, extra_discs=person)
    clean = cast_scan(f, pose, ang)
    hit_person = scan.ranges_m < clean.ranges_m - 0.05
    mask = beams_on_movers(scan, pose, person[:, :2], 0.25 + 0.05)
    assert hit_person.sum() >= 10
    np.testing.assert_array_equal(mask, hit_person)


def test_scan_rejects_bad_shapes():
    with pytest.raises(ValueError, match="equal-length"):
        Scan(np.ones(3), np.ones(4), 0.4, 4.0)
    with pytest.raises(ValueError, match="range_min_m"):
        Scan(np.ones(3), np.ones(3), 5.0, 4.0)
