"""``results.png``: the main figures of a sweep per scenario and variant.

Five panels (success rate, collision rate, time to goal, path length, minimum
clearance); in each, one cluster of bars per scenario, one bar per variant,
with the 95 % interval of :func:`apfnav.sweep_results.aggregate` as error bars.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

PANELS = (("success_rate", "success_ci", "success rate"),
          ("collision_rate", "collision_ci", "collision rate"),
          ("mean_time_to_goal_s", "time_to_goal_s_ci", "time to goal (s)"),
          ("mean_path_length_m", "path_length_m_ci", "path length (m)"),
          ("mean_min_clearance_m", "min_clearance_m_ci", "min clearance (m)"))


def plot_results(groups: Sequence[dict[str, Any]], path: str | Path) -> None:
    """Draw :func:`apfnav.sweep_results.aggregate` groups (by scenario, variant) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = list(dict.fromkeys(g["scenario"] for g in groups))
    variants = list(dict.fromkeys(g["variant"] for g in groups))
    lookup = {(g["scenario"], g["variant"]): g for g in groups}
    width = 0.8 / max(1, len(variants))
    fig, axes = plt.subplots(len(PANELS), 1, figsize=(max(6.0, 1.2 * len(scenarios)
                                                          * max(1, len(variants)) * 0.5 + 3),
                                                      2.2 * len(PANELS)), squeeze=False)
    for ax, (key, ci_key, label) in zip(axes[:, 0], PANELS, strict=True):
        if all(math.isnan(g[key]) for g in groups):
            ax.text(0.5, 0.5, "no run has this figure" if key != "mean_time_to_goal_s"
                    else "no run reached the goal", transform=ax.transAxes, ha="center",
                    va="center", color="0.4")
        for j, v in enumerate(variants):
            xs, ys, lo, hi = [], [], [], []
            for i, s in enumerate(scenarios):
                g = lookup.get((s, v))
                if g is None or math.isnan(g[key]):
                    continue
                m, (a, b) = g[key], g[ci_key]
                xs.append(i + (j - (len(variants) - 1) / 2) * width)
                ys.append(m)
                lo.append(0.0 if math.isnan(a) else m - a)
                hi.append(0.0 if math.isnan(b) else b - m)
            ax.bar(xs, ys, width * 0.9, yerr=[lo, hi], capsize=2, label=v)
        ax.set_ylabel(label)
        ax.set_xticks(range(len(scenarios)))
        ax.set_xticklabels(scenarios if ax is axes[-1, 0] else [""] * len(scenarios),
                           rotation=20, ha="right")
        if key.endswith("_rate"):
            ax.set_ylim(0, 1.05)
        ax.grid(axis="y", alpha=0.3)
    axes[0, 0].legend(ncol=min(5, len(variants)), fontsize="small", loc="lower right")
    fig.suptitle("sweep results: mean and 95 % interval over seeds")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
