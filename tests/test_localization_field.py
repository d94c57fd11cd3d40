"""The likelihood-field sensor model pinned on a hand-computed case, and the compiled
kernel against its NumPy twin."""

from __future__ import annotations

import math

import numpy as np
import pytest
from apfnav.localization import LikelihoodField
from apfnav.localization import field as field_mod
from apfnav.localization.synthetic import cast_scan, kinect_angles, l_room


def _pz3(d_m: float, sigma: float = 0.2, z_hit: float = 0.5, z_rand: float = 0.5,
         range_max_m: float = 4.0) -> float:
    return (z_hit * math.exp(-d_m ** 2 / (2 * sigma ** 2)) + z_rand / range_max_m) ** 3


def _wall_field(horizontal: bool) -> LikelihoodField:
    """4 m x 4 m at 5 cm, one wall two cells thick whose near face is at 3.0 m (x = 3.0
    for a vertical wall, y = 3.0 for a horizontal one)."""
    occ = np.zeros((80, 80), dtype=bool)
    if horizontal:
        occ[80 - 62:80 - 60, :] = True      # rows of y in [3.0, 3.1)
    else:
        occ[:, 60:62] = True                 # columns of x in [3.0, 3.1)
    return LikelihoodField(occ, 0.05, (0.0, 0.0), range_max_m=4.0)


@pytest.mark.parametrize("native", [True, False])
@pytest.mark.parametrize("horizontal", [False, True])
def test_sensor_model_known_answer_at_a_wall(native, horizontal):
    if native and field_mod._native is None:
        pytest.skip("compiled kernel not built")
    f = _wall_field(horizontal)
    # base 0.2 m behind the sensor, sensor facing the wall; beams straight ahead end at
    # the centres of the free cells k = 0, 1, 2, 5, 39 from the wall face (d = 0.025 +
    # 0.05 k, the last beyond the 2 m cap), inside the wall (d = 0.025) and past the
    # map's edge (the cap)
    base = (np.array([[0.8, 2.0, 0.0]]) if not horizontal
            else np.array([[2.0, 0.8, math.pi / 2]]))
    k = np.array([0, 1, 2, 5, 39])
    r = np.r_[2.0 - 0.025 - 0.05 * k, 2.075, 3.5]
    a = np.zeros_like(r)
    p = f.weights(base, r, a, sensor_in_base=(0.2, 0.0, 0.0), use_native=native)
    d = np.r_[0.025 + 0.05 * k[:-1], 2.0, 0.025, 2.0]
    expect = 1.0 + sum(_pz3(v) for v in d)
    assert p[0] == pytest.approx(expect, rel=1e-6)
    # by hand: 2 x 0.23961 (d = 0.025) + 0.20648 + 0.15424 + 0.03255 + 2 x 0.125^3
    assert expect == pytest.approx(1.87639, abs=1e-5)


def test_native_kernel_equals_the_numpy_twin():
    if field_mod._native is None:
        pytest.skip("compiled kernel not built")
    occ, res, org = l_room()
    f = LikelihoodField(occ, res, org, sigma_hit=0.1)
    rng = np.random.default_rng(4)
    P = np.column_stack([rng.uniform(-1, 9, 3000), rng.uniform(-1, 7, 3000),
                         rng.uniform(-np.pi, np.pi, 3000)])
    P[0] = np.nan                            # a NaN reads the off-map border in both
    scan = cast_scan(f, np.array([1.5, 1.5, 0.3]), kinect_angles(60))
    ok = np.isfinite(scan.ranges_m)
    args = (P, scan.ranges_m[ok], scan.angles_rad[ok], (0.1, -0.02, 0.05))
    a = f.weights(*args, use_native=True)
    b = f.weights(*args, use_native=False)
    np.testing.assert_allclose(a, b, rtol=1e-12)
    assert a[0] == pytest.approx(1.0 + ok.sum() * f.pz3_off_map, rel=1e-6)
    assert len(np.unique(np.round(a, 6))) > 1000       # the poses really differ
