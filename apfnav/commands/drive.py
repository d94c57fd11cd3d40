
"""``apfnav drive``: a scripted drive of the simulated base, odometry against ground truth.

The robot drives a square (straight legs closed on odometry distance, 90 degree
turns closed on odometry heading) in a walled room, with wheel slip noise from
the seed. After each leg it prints the odometry pose, the true pose and their
difference, with the odometry's 1-sigma position and heading uncertainty.
Writes ``DIR/drive.json`` (every leg, final errors, timing) and ``DIR/drive.png``
(the two trajectories). With ``--camera`` the simulated Kinect runs at
30 Hz (640x480 unless ``--camera-size``) and the frame statistics are reported.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from apfnav.robot.odometry import wrap_angle

ROOM = {
    "walls": [{"start_m": a, "end_m": b, "height_m": 1.0} for a, b in
              (([-1.5, -1.5], [3.0, -1.5]), ([3.0, -1.5], [3.0, 3.0]),
               ([3.0, 3.0], [-1.5, 3.0]), ([-1.5, 3.0], [-1.5, -1.5]))],
    "boxes": [{"center_m": [0.5, 0.5], "size_m": [0.25, 0.25, 0.6], "yaw_rad": 0.3}],
    "robot_start": {"xy_m": [0.0, 0.0], "yaw_rad": 0.0},
}


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "drive", help="scripted square drive of the simulated base: odometry vs ground truth",
        description="Drive the simulated Kobuki-class base around a square and print its "
                    "wheel odometry against the simulator's ground truth. Writes "
                    "DIR/drive.json and DIR/drive.png. Exit 0 on completion, 2 on bad input.")
    p.add_argument("--out", type=Path, default=Path("out/drive"), metavar="DIR",
                   help="output directory (default out/drive)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--gui", action="store_true", help="show the PyBullet GUI")
    p.add_argument("--camera", action="store_true",
                   help="run the simulated Kinect (640x480 @ 30 Hz) during the drive")
    p.add_argument("--camera-size", default="640x480", metavar="WxH",
                   help="Kinect image size with --camera (default 640x480)")
    p.add_argument("--side-m", type=float, default=1.0, help="square side (m, default 1.0)")
    p.add_argument("--laps", type=int, default=1, help="laps of the square (default 1)")
    p.add_argument("--speed-m-s", type=float, default=0.3, help="forward speed (default 0.3)")
    p.add_argument("--slip", type=float, default=0.01,
                   help="wheel slip noise std, relative per feedback interval (default 0.01)")
    p.set_defaults(func=main)
    return p


def _check(args: argparse.Namespace) -> None:
    from apfnav.errors import InputError

    for name in ("side_m", "speed_m_s"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"--{name.replace('_', '-')} must be > 0, got {v!r}")
    if args.side_m > 1.3:
        raise InputError(f"--side-m must be <= 1.3 (the room), got {args.side_m!r}")
    if args.speed_m_s > 0.7:
        raise InputError(f"--speed-m-s must be <= 0.7 (Kobuki), got {args.speed_m_s!r}")
    if args.laps < 1:
        raise InputError(f"--laps must be >= 1, got {args.laps!r}")
    try:
        w, h = (int(v) for v in args.camera_size.lower().split("x"))
        if w <= 0 or h <= 0:
            raise ValueError
    except ValueError:
        raise InputError(f"--camera-size must be WxH in pixels, got {args.camera_size!r}") from None
    args.camera_wh = (w, h)


_wrap = wrap_angle


def main(args: argparse.Namespace) -> int:
    _check(args)
    import numpy as np

    from apfnav.robot.odometry import Odometry
    from apfnav.robot.sim_base import SimDriveBase
    from apfnav.robot.sim_kinect import SimKinect
    from apfnav.robot.sim_world import SimWorld

    args.out.mkdir(parents=True, exist_ok=True)
    wall0 = time.perf_counter()
    world = SimWorld(ROOM, rng=np.random.default_rng(args.seed), gui=args.gui)
    try:
        base = SimDriveBase(world, control_rate_hz=30, slip_noise_std=args.slip)
        kinect = SimKinect(world, *args.camera_wh) if args.camera else None
        odo = Odometry(base.wheel, x0=world.robot_pose())
        odo.update(base.latest_feedback())
        frames: list[float] = []
        odo_track, true_track = [], []

        def tick() -> None:
            fb = base.tick()
            odo.update(fb)
            pose = odo.pose
            odo_track.append((pose.x_m, pose.y_m))
            true_track.append(world.robot_pose()[:2])
            if kinect is not None:
                frame = kinect.read()
                if frame is not None:
                    frames.append(float(np.count_nonzero(frame.depth_m)) / frame.depth_m.size)
            if args.gui:
                time.sleep(base.control_period_s)

        omega = 0.8
        legs = []
        header = (f"{'leg':>3s} {'odo x':>7s} {'odo y':>7s} {'odo th':>7s} {'true x':>7s} "
                  f"{'true y':>7s} {'true th':>7s} {'pos err':>8s} {'th err':>7s} "
                  f"{'1s pos':>7s} {'1s th':>6s}")
        print(f"apfnav drive: {args.laps} lap(s) of a {args.side_m:.2f} m square at "
              f"{args.speed_m_s:.2f} m/s, seed {args.seed}, slip {args.slip}"
              + (f", Kinect [{kinect.renderer}]" if kinect else ""), flush=True)
        print(header)
        print(f"{'':>3s} {'(m)':>7s} {'(m)':>7s} {'(deg)':>7s} {'(m)':>7s} {'(m)':>7s} "
              f"{'(deg)':>7s} {'(m)':>8s} {'(deg)':>7s} {'(m)':>7s} {'(deg)':>6s}")
        n_legs = 4 * args.laps
        for leg in range(n_legs):
            # straight: close on odometry distance
            start = odo.pose
            base.set_twist(args.speed_m_s, 0.0)
            while math.hypot(odo.pose.x_m - start.x_m, odo.pose.y_m - start.y_m) < args.side_m:
                tick()
            # turn +90 deg: close on odometry heading (slow down near the end)
            target = _wrap(start.theta_rad + math.pi / 2)
            while True:
                err = _wrap(target - odo.pose.theta_rad)
                if err < math.radians(0.5):
                    break
                base.set_twist(0.0, max(0.15, min(omega, 2.0 * err)))
                tick()
            base.stop()
            for _ in range(15):               # come to rest
                tick()
            o = odo.pose
            tx, ty, tth = world.robot_pose()
            P = odo.covariance
            row = {
                "leg": leg + 1, "time_s": world.time_s,
                "odometry": [o.x_m, o.y_m, o.theta_rad],
                "truth": [tx, ty, tth],
                "position_error_m": math.hypot(o.x_m - tx, o.y_m - ty),
                "heading_error_rad": abs(_wrap(o.theta_rad - tth)),
                "sigma_position_m": math.sqrt(max(P[0, 0] + P[1, 1], 0.0)),
                "sigma_heading_rad": math.sqrt(max(P[2, 2], 0.0)),
                "collisions": world.collisions,
            }
            legs.append(row)
            print(f"{leg + 1:>3d} {o.x_m:7.3f} {o.y_m:7.3f} {math.degrees(o.theta_rad):7.1f} "
                  f"{tx:7.3f} {ty:7.3f} {math.degrees(tth):7.1f} "
                  f"{row['position_error_m']:8.4f} {math.degrees(row['heading_error_rad']):7.2f} "
                  f"{row['sigma_position_m']:7.3f} {math.degrees(row['sigma_heading_rad']):6.2f}",
                  flush=True)
        wall = time.perf_counter() - wall0
        summary = {
            "seed": args.seed, "side_m": args.side_m, "laps": args.laps,
            "speed_m_s": args.speed_m_s, "slip_noise_std": args.slip,
            "legs": legs,
            "final_position_error_m": legs[-1]["position_error_m"],
            "final_heading_error_rad": legs[-1]["heading_error_rad"],
            "distance_m": odo.distance_m,
            "collisions": world.collisions,
            "time_s": world.time_s, "wall_s": wall, "rtf": world.time_s / wall,
            "camera": None if kinect is None else {
                "renderer": kinect.renderer, "frames": len(frames), "size": list(args.camera_wh),
                "mean_valid_fraction": float(np.mean(frames)) if frames else 0.0},
        }
        (args.out / "drive.json").write_text(json.dumps(summary, indent=2) + "\n")
        _plot(args.out / "drive.png", odo_track, true_track, ROOM)
    finally:
        world.close()
    print(f"final: position error {summary['final_position_error_m']:.4f} m, heading error "
          f"{math.degrees(summary['final_heading_error_rad']):.2f} deg over "
          f"{summary['distance_m']:.2f} m; sim {summary['time_s']:.1f} s in {wall:.2f} s "
          f"(RTF {summary['rtf']:.1f})"
          + (f"; {len(frames)} Kinect frames" if kinect else ""))
    print(f"wrote {args.out / 'drive.json'} and {args.out / 'drive.png'}", file=sys.stderr)
    return 0


def _plot(path: Path, odo_track, true_track, room) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(5, 5))
    for w in room["walls"]:
        (x0, y0), (x1, y1) = w["start_m"], w["end_m"]
        ax.plot([x0, x1], [y0, y1], color="0.3", lw=3)
    for b in room["boxes"]:
        ax.add_patch(plt.Rectangle((b["center_m"][0] - b["size_m"][0] / 2,
                                    b["center_m"][1] - b["size_m"][1] / 2),
                                   b["size_m"][0], b["size_m"][1],
                                   angle=np.degrees(b["yaw_rad"]), rotation_point="center",
                                   color="0.6"))
    o, t = np.asarray(odo_track), np.asarray(true_track)
    if len(t):
        ax.plot(t[:, 0], t[:, 1], label="ground truth", color="k")
        ax.plot(o[:, 0], o[:, 1], "--", label="wheel odometry", color="tab:red")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right")
    ax.set_title("apfnav drive: odometry vs ground truth")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
