"""Kinect v1 noise model: axial noise, quantisation, lateral offsets, range, seeding."""

import numpy as np
import pytest
from apfnav.robot.kinect import KinectModel, sigma_z


def test_sigma_z_known_values():
    assert sigma_z(0.4) == pytest.approx(0.0012)
    assert sigma_z(2.0) == pytest.approx(0.0012 + 0.0019 * 1.6 ** 2)
    np.testing.assert_allclose(sigma_z(np.array([1.0, 3.0])),
                               0.0012 + 0.0019 * (np.array([1.0, 3.0]) - 0.4) ** 2)


@pytest.mark.parametrize("z", [1.0, 2.0, 3.0])
def test_flat_surface_median_and_std(z):
    m = KinectModel()
    out = m.apply(np.full((240, 320), z, np.float32), np.random.default_rng(1))
    assert out.dtype == np.float32
    # the median sits on a quantisation level: within half a step (<= 1 cm up to 2.5 m)
    assert abs(np.median(out) - z) <= max(0.01, 0.5 * 0.00307 * z * z)
    # quantisation (step q z^2) adds q^2 z^4 / 12 to the variance (Sheppard)
    expected = np.sqrt(sigma_z(z) ** 2 + (0.00307 * z * z) ** 2 / 12)
    assert out.std() == pytest.approx(expected, rel=0.1)
    assert out.std() == pytest.approx(sigma_z(z), rel=0.3)


def test_axial_noise_alone_is_gaussian_sigma_z():
    m = KinectModel(lateral_px=0, disparity_step_inv_m=0)
    out = m.apply(np.full((200, 200), 2.5, np.float32), np.random.default_rng(2))
    err = out - 2.5
    assert err.mean() == pytest.approx(0.0, abs=3 * sigma_z(2.5) / 200)
    assert err.std() == pytest.approx(sigma_z(2.5), rel=0.03)
    # Gaussian: about 4.55 % beyond 2 sigma
    assert np.mean(np.abs(err) > 2 * sigma_z(2.5)) == pytest.approx(0.0455, abs=0.005)


def test_disparity_quantisation_levels():
    m = KinectModel(lateral_px=0, axial_noise=False)
    z = np.linspace(1.0, 3.5, 5000, dtype=np.float32).reshape(50, 100)
    out = m.apply(z, np.random.default_rng(0))
    inv = 1.0 / (out.astype(np.float64) * 0.00307)
    np.testing.assert_allclose(inv, np.round(inv), atol=2e-3)      # on the 1/(k q) lattice
    levels = np.unique(out)
    steps = np.diff(levels)
    mids = 0.5 * (levels[1:] + levels[:-1])
    np.testing.assert_allclose(steps, 0.00307 * mids ** 2, rtol=0.01)
    assert np.abs(out - z).max() <= 0.5 * 0.00307 * 3.5 ** 2 * 1.01


def test_lateral_offsets_have_0p8_px_std():
    """On a depth ramp along u (or v) the reading minus the truth reveals the offset."""
    m = KinectModel(axial_noise=False, disparity_step_inv_m=0)
    h, w = 200, 300
    u = np.arange(w, dtype=np.float32)
    ramp_u = np.tile(1.0 + 0.001 * u, (h, 1))
    out = m.apply(ramp_u, np.random.default_rng(3))
    du = np.rint((out - ramp_u)[:, 5:-5] / 0.001)
    assert du.std() == pytest.approx(0.8, rel=0.03)
    assert du.mean() == pytest.approx(0.0, abs=0.02)
    ramp_v = np.tile((1.0 + 0.001 * np.arange(h, dtype=np.float32))[:, None], (1, w))
    out_v = m.apply(ramp_v, np.random.default_rng(4))
    dv = np.rint((out_v - ramp_v)[5:-5] / 0.001)
    assert dv.std() == pytest.approx(0.8, rel=0.03)


def test_range_and_no_surface_read_zero():
    m = KinectModel()
    z = np.array([[0.5, 0.79, 5.0, np.inf], [np.nan, 0.0, -1.0, 2.0]], np.float32)
    out = KinectModel(lateral_px=0).apply(z, np.random.default_rng(0))
    assert np.all(out[0] == 0) and np.all(out[1, :3] == 0) and out[1, 3] > 0
    assert np.all(m.apply(np.full((50, 50), 5.0, np.float32), np.random.default_rng(1)) == 0)


def test_same_seed_same_image_other_seed_differs():
    m = KinectModel()
    z = np.full((60, 80), 2.0, np.float32)
    a = m.apply(z, np.random.default_rng(5))
    b = m.apply(z, np.random.default_rng(5))
    c = m.apply(z, np.random.default_rng(6))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("kwargs, name", [({"range_min_m": 4.0, "range_max_m": 1.0}, "range_min_m"),
                                          ({"range_min_m": 0.0}, "range_min_m"),
                                          ({"range_max_m": -1.0}, "range_max_m"),
                                          ({"lateral_px": -0.1}, "lateral_px")])
def test_bad_parameters_named(kwargs, name):
    with pytest.raises(ValueError, match=name):
        KinectModel(**kwargs)


def test_non_2d_input_rejected():
    with pytest.raises(ValueError, match="depth_true_m"):
        KinectModel().apply(np.ones(10), np.random.default_rng(0))


def test_normal_quantiles_known_values():
    from apfnav.robot.kinect import _NORMAL_LUT, _norm_ppf

    np.testing.assert_allclose(_norm_ppf(np.array([0.5, 0.975, 0.001, 0.999999])),
                               [0.0, 1.959963985, -3.090232306, 4.753424309], atol=2e-8)
    assert _NORMAL_LUT.std() == pytest.approx(1.0, rel=1e-6)
    assert abs(float(_NORMAL_LUT.mean())) < 1e-6
