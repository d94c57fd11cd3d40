"""Lazy depth frames: rendering and noising only the pixels a consumer reads gives the
same values, bit for bit, as the full image (so sessions are unchanged by it)."""

import numpy as np
import pytest
from apfnav.robot.camera import CameraIntrinsics, DepthFrame, depth_to_points
from apfnav.robot.kinect import KinectModel
from apfnav.robot.render_prisms import render_depth, render_depth_at
from apfnav.robot.sim_kinect import SimKinect
from apfnav.robot.sim_world import SimWorld

BLOCKS = [(slice(None, None, 4), slice(None, None, 4)), (slice(0, 5), slice(None)),
          (slice(3, None, 7), slice(1, None, 3)), (slice(None), slice(None))]


def random_scene(rng: np.random.Generator):
    nb, nc = int(rng.integers(0, 10)), int(rng.integers(0, 5))
    boxes = np.column_stack([rng.uniform(-5, 5, (nb, 2)), rng.uniform(0.05, 1.5, (nb, 2)),
                             rng.uniform(-3, 3, nb), rng.uniform(0.05, 2.5, nb)])
    cyl = np.column_stack([rng.uniform(-5, 5, (nc, 2)), rng.uniform(0.1, 0.5, nc),
                           rng.uniform(0.05, 2.5, nc)])
    cam = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.1, 0.6))
    return cam, rng.uniform(-3, 3), boxes, cyl


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and np.array_equal(a.view(np.uint32), b.view(np.uint32))


@pytest.mark.parametrize("wh", [(640, 480), (160, 120), (97, 53)])
def test_render_at_pixels_equals_full_render(wh):
    rng = np.random.default_rng(wh[0])
    K = CameraIntrinsics.from_fov(*wh, 57.0, 43.0)
    hits = 0
    for _ in range(40):
        cam, yaw, boxes, cyl = random_scene(rng)
        far, floor = rng.uniform(3, 10), bool(rng.integers(0, 2))
        with np.errstate(invalid="ignore"):
            full = render_depth(K, cam, yaw, boxes, cyl, far_m=far, floor=floor)
        v = rng.integers(0, K.height, (37, 11))
        u = rng.integers(0, K.width, (37, 11))
        got = render_depth_at(K, cam, yaw, boxes, cyl, v, u, far_m=far, floor=floor)
        assert same_bits(got, full[v, u])
        hits += int(np.isfinite(full).any() and (full < far).any())
    assert hits > 20                       # the scenes are not all empty


@pytest.mark.parametrize("kw", [{}, {"lateral_px": 0.0}, {"axial_noise": False},
                                {"lateral_px": 2.0, "disparity_step_inv_m": 0.0}])
def test_noise_on_a_block_equals_the_block_of_the_noisy_image(kw):
    K = CameraIntrinsics.from_fov(640, 480, 57.0, 43.0)
    cam, yaw, boxes, cyl = random_scene(np.random.default_rng(3))
    true = render_depth(K, cam, yaw, np.vstack([boxes, [[2.0, 0.0, 0.1, 2.0, 0.0, 1.0]]]), cyl,
                        far_m=5.0)
    model = KinectModel(**kw)
    eager = model.apply(true, np.random.default_rng(1))
    codes = model.draw(true.shape, np.random.default_rng(1))
    assert same_bits(model.apply_codes(true, codes), eager)
    assert (eager > 0).mean() > 0.3
    for rows, cols in BLOCKS:
        assert same_bits(model.apply_codes_block(true, codes, rows, cols), eager[rows, cols])


def test_lazy_sim_kinect_frame_equals_eager_frame():
    spec = {"walls": [{"start_m": [2.0, -4], "end_m": [2.0, 4], "thickness_m": 0.1,
                       "height_m": 1.5}],
            "boxes": [{"center_m": [1.2, 0.3], "size_m": [0.3, 0.3, 0.5]}]}
    with SimWorld(spec, rng=np.random.default_rng(0)) as w:
        cam = SimKinect(w, 320, 240, rng=np.random.default_rng(7))
        frame = cam.read()
        # the eager reading: the same true image and the same generator state
        eager = cam.model.apply(cam.render_true_depth(), np.random.default_rng(7))
        T = np.eye(4)
        T[:3, 3] = (0.1, 0.2, 0.3)
        for stride in (1, 2, 4):
            s = slice(None, None, stride)
            assert same_bits(frame.block(s, s), eager[s, s])
            np.testing.assert_array_equal(frame.points(T, stride),
                                          depth_to_points(eager, frame.intrinsics, T, stride))
        assert same_bits(frame.depth_m, eager)
        # once computed, the full image serves the blocks
        assert same_bits(frame.block(slice(2, 9), slice(None)), eager[2:9])
        # the generator advanced as an eager frame's would
        ref = np.random.default_rng(7)
        cam.model.draw((240, 320), ref)
        assert cam.rng.integers(1 << 30) == ref.integers(1 << 30)


def test_depth_frame_needs_an_image():
    K = CameraIntrinsics.from_fov(8, 6, 57.0, 43.0)
    with pytest.raises(ValueError, match="depth_m or block_fn"):
        DepthFrame(0.0, intrinsics=K, camera_in_base=np.eye(4))
    frame = DepthFrame(0.0, np.ones((6, 8), np.float32), K, np.eye(4))
    assert frame.points(stride=2).shape == (12, 3)


@pytest.mark.parametrize("prefix", ["none", "odd_draw", "spawned", "mt19937"])
def test_draw_is_the_generators_uint32_stream(prefix):
    """The frame's codes are ``rng.integers(0, 2**32, n, uint32)`` whatever the fast path,
    and leave the generator where that call would."""
    def make():
        if prefix == "mt19937":
            return np.random.Generator(np.random.MT19937(4))
        rng = np.random.default_rng(4)
        if prefix == "odd_draw":
            rng.integers(5)                 # leaves half a 64-bit draw buffered
        return rng.spawn(1)[0] if prefix == "spawned" else rng
    a, b = make(), make()
    model = KinectModel()
    for shape in [(480, 640), (3, 5), (120, 160)]:
        want = a.integers(0, 1 << 32, size=shape[0] * shape[1], dtype=np.uint32)
        got = model.draw(shape, b)
        assert got.dtype == np.uint32 and np.array_equal(got, want)
    assert a.integers(1 << 40) == b.integers(1 << 40)
