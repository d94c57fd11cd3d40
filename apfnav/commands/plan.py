"""``apfnav plan``: plan on a map file and print (or plot) the result.

Exit 0 path found, 1 no path, 2 bad input (unreadable map, start/goal outside
the map or inside an obstacle).
"""

from __future__ import annotations

import argparse
import json
import sys

from apfnav.errors import InputError
from apfnav.nav.registry import PLANNERS, make_planner


def _cell(text: str) -> tuple[int, int]:
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return int(parts[0]), int(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y integer cells, got {text!r}") from None


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "plan", help="plan a path on a map file (MovingAI .map, ROS map.yaml, .npy)",
        description="Plan on a map file. Cells: x = column, y = row, (0, 0) top-left "
                    "(MovingAI). Exit 0 found, 1 no path, 2 bad input.")
    p.add_argument("--map", required=True, help="map file: .map, .yaml (+ PGM/PNG) or .npy")
    p.add_argument("--start", required=True, type=_cell, metavar="X,Y", help="start cell")
    p.add_argument("--goal", required=True, type=_cell, metavar="X,Y", help="goal cell")
    p.add_argument("--planner", choices=tuple(PLANNERS), default="midpoint",
                   help="planner by name (apfnav.nav.registry.PLANNERS)")
    p.add_argument("--robot-radius", type=float, default=0.0, metavar="CELLS",
                   help="robot radius for obstacle inflation (cells, default 0)")
    p.add_argument("--max-cells", type=int, default=None, metavar="N",
                   help="largest map accepted, in cells (default 1e8 = 10000 x 10000)")
    p.add_argument("--max-memory-mb", type=float, default=None, metavar="MB",
                   help="memory budget of the plan; larger queries are refused up front "
                   "with the estimate (default 2048)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="draw map, potential, clusters, path")
    p.set_defaults(func=main)
    return p


def main(args: argparse.Namespace) -> int:
    from apfnav.nav.maps import DEFAULT_MAX_CELLS, load_map
    from apfnav.nav.planner import DEFAULT_PLAN_MEMORY_BYTES, check_cell, check_plan_size

    max_cells = DEFAULT_MAX_CELLS if args.max_cells is None else args.max_cells
    if max_cells < 1:
        raise InputError(f"--max-cells must be >= 1, got {max_cells}")
    budget = (DEFAULT_PLAN_MEMORY_BYTES if args.max_memory_mb is None
              else int(args.max_memory_mb * (1 << 20)))
    if not budget > 0:
        raise InputError(f"--max-memory-mb must be > 0, got {args.max_memory_mb}")
    if not (args.robot_radius >= 0):
        raise InputError(f"--robot-radius must be >= 0, got {args.robot_radius}")
    grid = load_map(args.map, max_cells=max_cells)
    check_plan_size(grid.shape, args.planner, memory_budget_bytes=budget)
    for what, cell in (("start", args.start), ("goal", args.goal)):
        try:
            c, r = check_cell(grid.shape, cell, f"--{what}")
        except ValueError as exc:
            raise InputError(f"{args.map}: {exc}") from None
        if grid.occupied[r, c]:
            raise InputError(f"{args.map}: --{what} {c},{r} is inside an obstacle")
    planner = make_planner(args.planner)
    result = planner.plan(grid, args.start, args.goal, robot_radius_cells=args.robot_radius)
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        if result.found:
            print(f"{result.planner}: path found, {len(result.waypoints)} waypoints, "
                  f"length {result.length:.2f} cells, min clearance "
                  f"{result.min_clearance:.2f} cells, {result.time_s * 1e3:.1f} ms, "
                  f"{result.n_midpoints} midpoints")
            print(" ".join(f"{int(x)},{int(y)}" for x, y in result.waypoints))
        else:
            print(f"{result.planner}: no path ({result.reason}), {result.time_s * 1e3:.1f} ms")
    if args.plot:
        plot_plan(args.plot, grid, result, args.start, args.goal,
                  robot_radius_cells=args.robot_radius)
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0 if result.found else 1


def plot_plan(path: str, grid, result, start, goal, *, robot_radius_cells: float = 0.0) -> None:
    """Three panels: map + path + midpoints in order; potential U of (start, goal);
    the clusters {U >= t*} of the first threshold search."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from scipy import ndimage

    from apfnav.nav.midpoint import MidpointPlanner
    from apfnav.nav.potential import inflate, potential
    from apfnav.nav.threshold import midpoint_search

    field = inflate(grid, robot_radius_cells)
    mp = MidpointPlanner()
    g = mp.g_scale * float(np.hypot(start[0] - goal[0], start[1] - goal[1])) or 1.0
    u = potential(field, start, goal, g=g, gamma=mp.gamma, d_min=mp.d_min)
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2))
    ax = axes[0]
    ax.imshow(grid.occupied, cmap="gray_r", interpolation="nearest")
    if field.radius_cells > 0:
        ax.imshow(np.ma.masked_where(~(field.blocked & ~grid.occupied), field.blocked),
                  cmap="Reds", alpha=0.3, interpolation="nearest")
    if result.found:
        w = result.waypoints
        ax.plot(w[:, 0], w[:, 1], "-", color="tab:blue", lw=2, label=f"{result.planner} path")
    for k, (mx, my) in enumerate(result.midpoints, start=1):
        ax.plot(mx, my, "o", color="tab:orange", ms=5)
        ax.annotate(str(k), (mx, my), color="tab:orange", fontsize=8,
                    xytext=(3, 3), textcoords="offset points")
    ax.plot(*start, "g^", ms=9, label="start")
    ax.plot(*goal, "r*", ms=11, label="goal")
    ax.set_title(f"{result.planner}: {'found' if result.found else 'no path'}, "
                 f"{len(result.midpoints)} midpoints")
    ax.legend(loc="lower right", fontsize=8)
    fin = np.isfinite(u)
    lo, hi = (np.percentile(u[fin], [2, 98]) if fin.any() else (0, 1))
    axes[1].imshow(np.where(fin, np.clip(u, lo, hi), np.nan), cmap="viridis",
                   interpolation="nearest")
    axes[1].set_title("potential U = g/D(x,a) + g/D(x,b) - gamma/D(x,c)")
    res = midpoint_search(field, start, goal, g=g, gamma=mp.gamma, d_min=mp.d_min) \
        if start != goal and not field.blocked[start[1], start[0]] \
        and not field.blocked[goal[1], goal[0]] else None
    ax = axes[2]
    ax.imshow(grid.occupied, cmap="gray_r", interpolation="nearest")
    if res is not None and res.found and res.midpoint is not None:
        lab, _ = ndimage.label(u > res.threshold, structure=np.ones((3, 3)))
        ax.imshow(np.ma.masked_where(lab == 0, lab % 20), cmap="tab20", alpha=0.7,
                  interpolation="nearest")
        ax.plot(*res.midpoint, "o", color="tab:orange", ms=7, label="first midpoint")
        ax.set_title(f"clusters of U > t* = {res.threshold:.4g} (they merge at t*)")
        ax.legend(loc="lower right", fontsize=8)
    else:
        ax.set_title("clusters: no threshold search")
    for a in axes:
        a.set_xlabel("x (col)")
        a.set_ylabel("y (row)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
