"""``apfnav virtual-base CONFIG.yaml --link pty|tcp:PORT [--lockstep]``.

Serves the simulated base of CONFIG's world over the serial protocol
(docs/protocol.md): the simulator behaves like motor-base firmware on a serial
line. The first line of stdout is the device path (pty) or URL (tcp) to give to
the serial drive base; it serves until SIGINT, SIGTERM or SIGHUP (exit 0).
"""

from __future__ import annotations

import argparse
import sys


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "virtual-base",
        help="serve the simulated base over the serial protocol (hardware in the loop)",
        description="Serve the simulated drive base of CONFIG's world as a motor base on a "
        "pty or a TCP socket (127.0.0.1). Prints the device path or socket:// URL on the "
        "first line of stdout, then serves until interrupted (Ctrl-C: exit 0).",
    )
    p.add_argument("config", metavar="CONFIG.yaml", help="experiment config (world, session)")
    p.add_argument("--link", required=True, metavar="pty|tcp:PORT",
                   help="'pty' (a pseudo-terminal; the slave path is printed) or 'tcp:PORT' "
                   "(listen on 127.0.0.1:PORT; 0 picks a free port)")
    p.add_argument("--lockstep", action="store_true",
                   help="advance the simulation one control period per command/feedback "
                   "exchange (deterministic; default: real time)")
    p.add_argument("--symlink", metavar="PATH", default=None,
                   help="with --link pty: keep a stable symlink PATH to the pty slave "
                   "(printed instead of the /dev/pts path)")
    p.add_argument("--watchdog-timeout-s", type=float, default=None,
                   help="device command watchdog (s); default driver.serial.command_timeout_s")
    p.add_argument("--feedback-rate-hz", type=float, default=50.0,
                   help="real-time feedback rate (Hz, default 50)")
    p.add_argument("--gui", action="store_true", help="open the PyBullet GUI")
    p.set_defaults(func=main)
    return p


def build_sim(config_path: str, *, gui: bool = False):
    """The world and simulated base of a config: ``(world, base, watchdog_timeout_s)``.

    World from ``cfg.world_spec()``, seed ``session.seed``, control rate
    ``session.control_rate_hz``, watchdog ``driver.serial.command_timeout_s``.
    """
    from apfnav.config import load_config
    from apfnav.robot.sim_base import make_sim

    cfg = load_config(config_path)
    if cfg.robot.urdf:
        from apfnav.commands.run import check_urdf
        check_urdf(cfg.resolve_path(cfg.robot.urdf))
    world, base = make_sim(spec=cfg.world_spec(), seed=cfg.session.seed,
                           control_rate_hz=cfg.session.control_rate_hz, gui=gui)
    return world, base, cfg.driver.serial.command_timeout_s


def main(args: argparse.Namespace) -> int:
    from apfnav.bridge.virtual_base import VirtualBase, open_link

    link = open_link(args.link, symlink_path=args.symlink)  # bad spec: LinkSpecError -> exit 2
    try:
        world, base, watchdog_s = build_sim(args.config, gui=args.gui)
    except BaseException:
        link.close()
        raise
    if args.watchdog_timeout_s is not None:
        watchdog_s = args.watchdog_timeout_s
    try:
        vb = VirtualBase(base, link, lockstep=args.lockstep, watchdog_timeout_s=watchdog_s,
                         feedback_rate_hz=args.feedback_rate_hz)
    except BaseException:
        link.close()
        world.close()
        raise
    # SIGTERM / SIGHUP arrive as KeyboardInterrupt (apfnav.cli wraps every command in
    # apfnav.signals.interrupt_on_signals): the same clean exit as Ctrl-C
    try:
        print(vb.url, flush=True)
        mode = "lockstep" if args.lockstep else "real time"
        print(f"apfnav virtual-base: serving {args.config} at {base.control_rate_hz:g} Hz "
              f"({mode}, watchdog {watchdog_s:g} s) on {vb.url}; Ctrl-C stops",
              file=sys.stderr, flush=True)
        try:
            vb.serve_forever()
        except KeyboardInterrupt:
            pass
    finally:
        vb.close()
        world.close()
    s = vb.stats
    print(f"apfnav virtual-base: stopped after {s.ticks} ticks, {s.frames_good} good frames, "
          f"{s.crc_errors} CRC errors, {s.refusals} refusals, {s.watchdog_trips} watchdog trips",
          file=sys.stderr, flush=True)
    return 0
