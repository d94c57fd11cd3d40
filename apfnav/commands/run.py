"""``apfnav run CONFIG.yaml``: one drive session."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from apfnav.errors import InputError

MAX_URDF_BYTES = 16 << 20


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="run one drive session from a YAML config",
        description=(
            "Run one drive session: the simulated (or serial) base drives from the "
            "config's start to its goal(s), planning with bidirectional-APF midpoints "
            "and avoiding predicted collisions with tracked movers. Writes "
            "DIR/summary.json, DIR/log.jsonl (one line per control tick) and "
            "DIR/session.png."
        ),
        epilog="Exit codes: 0 goal reached without collision; 1 the session ran but "
        "failed (timeout, collision, no path, link lost, interrupted: SIGINT, SIGTERM or "
        "SIGHUP stop the wheels and write the outputs); 2 bad input (config, map, URDF, "
        "port): one message naming the file, line and key; nothing is simulated; "
        "3 internal error (a bug): traceback and a request for a bug report.",
    )
    p.add_argument("config", type=Path, help="experiment YAML (e.g. configs/demo.yaml)")
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (default: the config's output.dir, else "
                   "runs/<config name>)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY.PATH=VALUE",
                   help="override a config field, e.g. --set session.seed=3 "
                   "(repeatable; VALUE is parsed as YAML)")
    p.add_argument("--gui", action="store_true", help="open the PyBullet GUI")
    p.add_argument("--mcap", action="store_true",
                   help="also write DIR/session.mcap (Foxglove / Lichtblick; the same as "
                   "--set output.mcap=true; needs apfnav[viz])")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def check_urdf(path: str | Path) -> None:
    """Refuse a robot URDF that PyBullet could not load or the drive base could not use.

    Checks (before PyBullet sees it): readable, at most 16 MiB, well-formed XML (the
    parser's line and column in the message), a ``<robot>`` root and the wheel joints
    of :data:`apfnav.robot.sim_world.WHEEL_JOINTS`.

    Raises
    ------
    InputError
        Naming the file and what is wrong with it.
    """
    import xml.etree.ElementTree as ET

    p = Path(path)
    try:
        if p.stat().st_size > MAX_URDF_BYTES:
            raise InputError(f"{p}: URDF larger than {MAX_URDF_BYTES >> 20} MiB")
        text = p.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{p}: no such URDF file (robot.urdf)") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read URDF: {exc.strerror or exc}") from None
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        line, col = exc.position
        raise InputError(f"{p}:{line}: not a valid URDF (XML error at column {col}: "
                         f"{str(exc).split(':')[0]})") from None
    if root.tag != "robot":
        raise InputError(f"{p}: not a URDF: the root element is <{root.tag}>, not <robot>")
    from apfnav.robot.sim_world import WHEEL_JOINTS  # imports PyBullet: after the parse

    joints = {j.get("name") for j in root.iter("joint")}
    missing = [n for n in WHEEL_JOINTS if n not in joints]
    if missing:
        raise InputError(f"{p}: URDF has no joint {', '.join(missing)} (the drive base needs "
                         f"{', '.join(WHEEL_JOINTS)})")


def main(args: argparse.Namespace) -> int:
    from apfnav.config_yaml import load_yaml_with_lines

    # The YAML's bounds (alias expansion, nesting, size) first, with the light YAML reader
    # alone: an alias bomb is refused before the schema and its numeric imports load
    # (about 15 MB instead of 115 MB). load_config reads the file again (a few ms).
    load_yaml_with_lines(args.config)
    from apfnav.config import load_config

    overrides = [*args.overrides, *(["output.mcap=true"] if getattr(args, "mcap", False) else [])]
    cfg = load_config(args.config, overrides)  # before PyBullet is even imported
    if cfg.output.mcap:
        from apfnav.recording import require_viz
        require_viz()
    if cfg.robot.urdf:
        check_urdf(cfg.resolve_path(cfg.robot.urdf))
    from apfnav.session import Session
    out = args.out or (Path(cfg.output.dir) if cfg.output.dir else
                       Path("runs") / args.config.stem)
    outcome = Session(cfg, out, gui=args.gui, progress=not args.quiet).run()
    s = outcome.summary
    print(
        f"{args.config.name}: {s['end_reason']}; reached_goal={s['reached_goal']} "
        f"collisions={s['collisions']} time_s={s['time_s']:.2f} "
        f"path_length_m={s['path_length_m']:.2f} replans={s['replans']} "
        f"predicted_collisions={s['predicted_collisions']} rtf={s['rtf']:.2f}\n"
        f"outputs: {out}/summary.json, {out}/log.jsonl"
        + (f", {out}/session.png" if cfg.output.plot else "")
        + (f", {out}/session.mcap" if (out / "session.mcap").exists() else ""),
        file=sys.stdout,
    )
    if s.get("end_reason") == "link_lost":
        print(f"apfnav run: {s.get('link_lost', 'the drive base stopped answering')}",
              file=sys.stderr)
    return 0 if outcome.success else 1
