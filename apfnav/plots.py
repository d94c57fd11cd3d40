"""The session picture: map, final costmap, planned and driven paths, midpoints,
obstacle tracks and predicted intrusion points. Plotting only; no algorithms."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from apfnav.nav.grid import GridMap  # noqa: E402


@dataclass
class SessionTrace:
    """Everything the session picture draws (world metres)."""

    static_grid: GridMap
    costmap_grid: GridMap | None = None
    start_xy: tuple[float, float] = (0.0, 0.0)
    goals_xy: list[tuple[float, float]] = field(default_factory=list)
    true_path: list[tuple[float, float]] = field(default_factory=list)
    odom_path: list[tuple[float, float]] = field(default_factory=list)
    """The pose the robot used, or with a localizer its dead reckoning."""
    loc_path: list[tuple[float, float]] = field(default_factory=list)
    """With a localizer: the localized pose the robot used (map frame)."""
    relocalized: list[tuple[float, float]] = field(default_factory=list)
    """True positions where the robot resumed after being lost."""
    plans: list[np.ndarray] = field(default_factory=list)
    midpoints: list[tuple[float, float]] = field(default_factory=list)
    tracks: dict[int, list[tuple[float, float]]] = field(default_factory=dict)
    mover_truth: dict[int, list[tuple[float, float]]] = field(default_factory=dict)
    predicted: list[tuple[float, float]] = field(default_factory=list)
    collisions: list[tuple[float, float]] = field(default_factory=list)


def _extent(grid: GridMap) -> tuple[float, float, float, float]:
    w, h = grid.size_m
    x0, y0 = grid.origin_m
    return (x0, x0 + w, y0, y0 + h)


def plot_session(trace: SessionTrace, path: Path, title: str = "") -> None:
    """Write the session picture to ``path`` (PNG)."""
    fig, ax = plt.subplots(figsize=(9, 7), dpi=110)
    ext = _extent(trace.static_grid)
    if trace.costmap_grid is not None:
        ax.imshow(trace.costmap_grid.occupied, cmap="Oranges", alpha=0.55, extent=_extent(
            trace.costmap_grid), origin="upper", interpolation="nearest", vmin=0, vmax=1.5)
    ax.imshow(np.ma.masked_where(~trace.static_grid.occupied, trace.static_grid.occupied),
              cmap="Greys", vmin=0, vmax=1, extent=ext, origin="upper",
              interpolation="nearest", alpha=0.9)
    for i, plan in enumerate(trace.plans):
        if len(plan):
            ax.plot(plan[:, 0], plan[:, 1], "-", color="tab:blue",
                    alpha=0.15 if i < len(trace.plans) - 1 else 0.9, lw=1.0,
                    label="final plan" if i == len(trace.plans) - 1 else None)
    if trace.midpoints:
        m = np.asarray(trace.midpoints)
        ax.plot(m[:, 0], m[:, 1], "d", ms=4, color="tab:purple", alpha=0.6, label="midpoints")
    for tid, truth in trace.mover_truth.items():
        if truth:
            a = np.asarray(truth)
            ax.plot(a[:, 0], a[:, 1], ":", color="grey", lw=0.8,
                    label="movers (truth)" if tid == min(trace.mover_truth) else None)
    for k, (_tid, hist) in enumerate(sorted(trace.tracks.items())):
        if len(hist) > 1:
            a = np.asarray(hist)
            ax.plot(a[:, 0], a[:, 1], "-", lw=1.2, color=plt.cm.tab10((k + 3) % 10),
                    label="tracks" if k == 0 else None)
    if trace.odom_path:
        a = np.asarray(trace.odom_path)
        ax.plot(a[:, 0], a[:, 1], "--", color="tab:green", lw=1.0,
                label="odometry (dead reckoning)" if trace.loc_path else "odometry")
    if trace.true_path:
        a = np.asarray(trace.true_path)
        ax.plot(a[:, 0], a[:, 1], "-", color="black", lw=1.6, label="driven (truth)")
    if trace.loc_path:
        a = np.asarray(trace.loc_path)
        ax.plot(a[:, 0], a[:, 1], "-", color="tab:orange", lw=1.0, alpha=0.9,
                label="localized (amcl)")
        for xy, mark, name in ((trace.true_path, "o", "true"), (trace.odom_path, "s",
                                                                 "odometry"),
                               (trace.loc_path, "^", "localized")):
            if xy:       # the end poses, where the three estimates part
                ax.plot(*xy[-1], mark, ms=6, mfc="none", mew=1.3,
                        color={"true": "black", "odometry": "tab:green",
                               "localized": "tab:orange"}[name], label=f"end ({name})")
    if trace.relocalized:
        a = np.asarray(trace.relocalized)
        ax.plot(a[:, 0], a[:, 1], "P", color="tab:cyan", mec="black", ms=10,
                label="relocalized (resumed)")
    if trace.predicted:
        a = np.asarray(trace.predicted)
        ax.plot(a[:, 0], a[:, 1], "x", color="red", ms=6, mew=1.5,
                label="predicted intrusions")
    if trace.collisions:
        a = np.asarray(trace.collisions)
        ax.plot(a[:, 0], a[:, 1], "*", color="magenta", ms=14, label="collisions")
    ax.plot(*trace.start_xy, "o", color="tab:green", ms=9, label="start")
    for g in trace.goals_xy:
        ax.plot(*g, "*", color="gold", mec="black", ms=14)
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
