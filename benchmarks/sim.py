"""Real-time factor of the simulated robot, with and without the Kinect.

    python benchmarks/sim.py [--quick] [--json FILE]

The robot drives a circle (0.3 m/s, 0.25 rad/s) in a furnished 8 x 6 m room
(4 walls, 20 obstacles: 12 boxes, 6 cylinders, 2 movers) with 240 Hz physics
and a 30 Hz control loop. Real-time factor = simulated seconds / wall seconds.

Configurations, side by side in one run:

* physics only (no camera);
* Kinect 640x480 @ 30 Hz and 320x240 @ 15 Hz with the default renderer
  (``prism``: exact column ray casting), noise model included;
* the same 640x480 @ 30 Hz with PyBullet's EGL renderer (the peer), and the
  per-frame time of EGL and TinyRenderer.

JSON keys: ``rtf_physics``, ``rtf_kinect_640x480_30hz``,
``rtf_kinect_320x240_15hz``, ``kinect_frame_ms`` (default renderer, render +
noise, 640x480), ``renderer``, plus the peer figures and the split of the
frame time.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from apfnav.robot.sim_base import SimDriveBase  # noqa: E402
from apfnav.robot.sim_kinect import SimKinect  # noqa: E402
from apfnav.robot.sim_world import SimWorld  # noqa: E402

TARGETS = {"rtf_physics": 20.0, "rtf_kinect_640x480_30hz": 1.0, "rtf_kinect_320x240_15hz": 3.0}


def furnished_room(seed: int = 0) -> dict:
    """An 8 x 6 m room with 20 obstacles outside the robot's 1.2 m circle."""
    rng = np.random.default_rng(seed)
    walls = [{"start_m": a, "end_m": b, "height_m": 1.0} for a, b in
             (([-4, -3], [4, -3]), ([4, -3], [4, 3]), ([4, 3], [-4, 3]), ([-4, 3], [-4, -3]))]
    boxes, cylinders = [], []

    def free_spot() -> tuple[float, float]:
        while True:
            x, y = rng.uniform(-3.4, 3.4), rng.uniform(-2.4, 2.4)
            r = math.hypot(x, y - 1.2)          # circle centre (0, 1.2), radius 1.2
            if abs(r - 1.2) > 0.7:
                return float(x), float(y)

    for _ in range(12):
        x, y = free_spot()
        boxes.append({"center_m": [x, y], "size_m": [float(rng.uniform(0.3, 0.8)),
                                                     float(rng.uniform(0.3, 0.8)),
                                                     float(rng.uniform(0.4, 1.2))],
                      "yaw_rad": float(rng.uniform(-math.pi, math.pi))})
    for _ in range(6):
        x, y = free_spot()
        cylinders.append({"center_m": [x, y], "radius_m": float(rng.uniform(0.1, 0.3)),
                          "height_m": float(rng.uniform(0.5, 1.0))})
    movers = [{"waypoints_m": [[-3.5, -2.5], [3.5, -2.5]], "speed_m_s": 0.8, "mode": "pingpong"},
              {"waypoints_m": [[3.5, 2.6], [-3.5, 2.6]], "speed_m_s": 0.5, "mode": "loop",
               "radius_m": 0.2}]
    return {"walls": walls, "boxes": boxes, "cylinders": cylinders, "movers": movers,
            "robot_start": {"xy_m": [0.0, 0.0], "yaw_rad": 0.0}}


def run(sim_s: float, camera: tuple[int, int, int] | None, renderer: str = "auto",
        seed: int = 0) -> dict:
    """Drive for ``sim_s`` simulated seconds; return RTF and frame timing."""
    egl = renderer in ("egl", "raster")
    world = SimWorld(furnished_room(), rng=np.random.default_rng(seed), egl=egl)
    try:
        base = SimDriveBase(world, control_rate_hz=30)
        kinect = None
        if camera is not None:
            w, h, rate = camera
            kinect = SimKinect(world, w, h, rate_hz=rate, renderer=renderer)
        base.set_twist(0.3, 0.25)
        ticks = int(round(sim_s * base.control_rate_hz))
        frames, frame_wall = 0, 0.0
        t0 = time.perf_counter()
        for _ in range(ticks):
            base.tick()
            if kinect is not None and kinect.frame_due():
                f0 = time.perf_counter()
                frame = kinect.read()
                frame_wall += time.perf_counter() - f0
                frames += frame is not None
        wall = time.perf_counter() - t0
        out = {"rtf": world.time_s / wall, "sim_s": world.time_s, "wall_s": wall,
               "collisions": world.collisions}
        if kinect is not None:
            out.update(frames=frames, frame_ms=1e3 * frame_wall / max(frames, 1),
                       renderer=kinect.renderer)
        return out
    finally:
        world.close()


def frame_split(width: int, height: int, renderer: str, n: int) -> dict:
    """Mean wall time (ms) of the ideal render and of the noise model, per frame."""
    world = SimWorld(furnished_room(), rng=np.random.default_rng(0),
                     egl=renderer in ("egl", "raster"))
    try:
        SimDriveBase(world)
        kinect = SimKinect(world, width, height, renderer=renderer)
        kinect.render_true_depth()
        t0 = time.perf_counter()
        for _ in range(n):
            depth = kinect.render_true_depth()
        render = (time.perf_counter() - t0) / n
        t0 = time.perf_counter()
        for _ in range(n):
            kinect.model.apply(depth, kinect.rng)
        noise = (time.perf_counter() - t0) / n
        return {"render_ms": 1e3 * render, "noise_ms": 1e3 * noise, "renderer": kinect.renderer}
    finally:
        world.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs (well under a minute)")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    args = ap.parse_args(argv)
    sim_s = 4.0 if args.quick else 20.0
    peer_s = 1.0 if args.quick else 4.0
    n = 10 if args.quick else 40

    phys = run(sim_s * 2, None)
    full = run(sim_s, (640, 480, 30))
    small = run(sim_s, (320, 240, 15))
    egl = run(peer_s, (640, 480, 30), renderer="raster")
    split = frame_split(640, 480, "auto", n)
    split_egl = frame_split(640, 480, "raster", max(3, n // 5))
    split_tiny = frame_split(640, 480, "tiny", max(3, n // 5))

    results = {
        "rtf_physics": phys["rtf"],
        "rtf_kinect_640x480_30hz": full["rtf"],
        "rtf_kinect_320x240_15hz": small["rtf"],
        "kinect_frame_ms": full["frame_ms"],
        "renderer": full["renderer"],
        "kinect_render_ms_640x480": split["render_ms"],
        "kinect_noise_ms_640x480": split["noise_ms"],
        "peer_renderer": egl["renderer"],
        "peer_rtf_kinect_640x480_30hz": egl["rtf"],
        "peer_kinect_frame_ms": egl["frame_ms"],
        "peer_render_ms_640x480": split_egl["render_ms"],
        "tiny_render_ms_640x480": split_tiny["render_ms"],
        "speedup_frame_vs_peer": egl["frame_ms"] / full["frame_ms"],
        "speedup_rtf_vs_peer": full["rtf"] / egl["rtf"],
        "quick": bool(args.quick),
        "sim_s": sim_s,
        "machine": f"{platform.machine()} {platform.python_version()}",
    }
    rows = [
        ("physics only (240 Hz, 30 Hz control)", f"{phys['rtf']:.1f}", "-", ">= 20"),
        (f"Kinect 640x480 @ 30 Hz [{full['renderer']}]", f"{full['rtf']:.2f}",
         f"{full['frame_ms']:.1f}", ">= 1.0"),
        (f"Kinect 320x240 @ 15 Hz [{small['renderer']}]", f"{small['rtf']:.2f}",
         f"{small['frame_ms']:.1f}", ">= 3.0"),
        (f"peer: Kinect 640x480 @ 30 Hz [{egl['renderer']}]", f"{egl['rtf']:.2f}",
         f"{egl['frame_ms']:.1f}", "-"),
    ]
    print(f"{'configuration':48s} {'RTF':>7s} {'frame ms':>9s} {'target':>7s}")
    for name, rtf, fm, target in rows:
        print(f"{name:48s} {rtf:>7s} {fm:>9s} {target:>7s}")
    print(f"640x480 frame split [{split['renderer']}]: render {split['render_ms']:.1f} ms, "
          f"noise {split['noise_ms']:.1f} ms; {split_egl['renderer']} render "
          f"{split_egl['render_ms']:.1f} ms; tiny render {split_tiny['render_ms']:.1f} ms")
    print(f"speed-up vs {egl['renderer']}: frame x{results['speedup_frame_vs_peer']:.1f}, "
          f"RTF x{results['speedup_rtf_vs_peer']:.1f}")
    for key, target in TARGETS.items():
        status = "met" if results[key] >= target else "NOT met"
        print(f"  {key} = {results[key]:.2f} (target >= {target}): {status}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
