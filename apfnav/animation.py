"""The optional animated GIF of a drive session, drawn from its ``log.jsonl``.

Plotting only; no algorithms. One figure is built once and its static part
(map, axes, legend) rendered once with Agg; per frame only the moving artists
are updated (``set_data``, ``set_offsets``, ``set_segments``, patch centres)
and blitted onto that background, the frame is reduced to a 256-colour
palette (Pillow's fast octree) and the frames are written as one GIF by
Pillow, as :class:`matplotlib.animation.PillowWriter` does. (PillowWriter
itself redraws the whole figure per frame through ``savefig``: about 90 ms a
frame measured here, against about 10 ms a frame for this whole function.)

Sampling rule (sim time): with period ``p = speedup / fps`` and ``t0`` the first
logged time, frame ``k`` shows the first log line with
``t >= t0 + k * p - 1e-6 s`` (each line at most once; lines in between are
skipped), for ``k = 0, 1, ...`` while ``t0 + k * p <= t_end + 1e-6 s``; the last
line is appended as a final frame when it was not sampled, so the GIF always
ends on the session's final state. If that could give more than
``max_frames`` frames, the period is lengthened to ``p = (t_end - t0) / (max_frames - 1)`` so
the whole session still fits (the GIF then plays faster than ``speedup``).
Example: 10 s of log at 30 Hz with ``fps=5`` gives frames at 0, 0.2, ..., 10 s,
i.e. 51 frames.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from PIL import Image

from apfnav.nav.grid import GridMap

#: tolerance on sim-time comparisons when sampling (s)
_T_EPS_S = 1e-6
#: a track's velocity arrow shows where it would be after this long (s)
VELOCITY_ARROW_S = 1.0
_REQUIRED_KEYS = ("t", "pose_odom")


def read_log(log_path: Path) -> list[dict]:
    """Read a session ``log.jsonl`` into a list of per-tick dicts.

    Blank lines are skipped. Raises ``ValueError`` naming the file when it cannot
    be read, is empty, a line is not a JSON object (naming the line number),
    a line lacks ``t`` or ``pose_odom``, or ``t`` decreases.
    """
    log_path = Path(log_path)
    try:
        text = log_path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{log_path}: cannot read session log: {e}") from e
    records: list[dict] = []
    last_t = -math.inf
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as e:
            raise ValueError(f"{log_path}:{lineno}: invalid JSON in session log: {e.msg} "
                             f"(column {e.colno})") from e
        if not isinstance(rec, dict):
            raise ValueError(f"{log_path}:{lineno}: expected a JSON object, got "
                             f"{type(rec).__name__}")
        for key in _REQUIRED_KEYS:
            if rec.get(key) is None:
                raise ValueError(f"{log_path}:{lineno}: missing key {key!r} in session log")
        t = float(rec["t"])
        if not math.isfinite(t) or t < last_t:
            raise ValueError(f"{log_path}:{lineno}: t = {rec['t']!r} is not finite or "
                             f"decreases (previous {last_t})")
        last_t = t
        records.append(rec)
    if not records:
        raise ValueError(f"{log_path}: session log is empty")
    return records


def sample_indices(times_s: np.ndarray, *, fps: int = 10, speedup: float = 1.0,
                   max_frames: int = 300) -> tuple[np.ndarray, float]:
    """Indices of the log lines shown as frames, and the sampling period used (s).

    Parameters
    ----------
    times_s: (N,) non-decreasing log times (s).
    fps: GIF frames per second of playback.
    speedup: sim seconds per playback second.
    max_frames: upper bound on the frame count (>= 2).

    Returns
    -------
    (indices, period_s): (K,) int indices into ``times_s``, strictly increasing,
    and the sim-time period between frame targets. The rule is in the module
    docstring.
    """
    if fps <= 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    if not (math.isfinite(speedup) and speedup > 0):
        raise ValueError(f"speedup must be > 0, got {speedup!r}")
    if max_frames < 2:
        raise ValueError(f"max_frames must be >= 2, got {max_frames!r}")
    t = np.asarray(times_s, dtype=float)
    t0, t_end = float(t[0]), float(t[-1])
    span = t_end - t0
    period = speedup / fps
    if math.floor((span + _T_EPS_S) / period) + 1 > max_frames - 1:
        # leave room for the appended final line; whole session in max_frames
        period = max(period, span / (max_frames - 1))
    n_targets = math.floor((span + _T_EPS_S) / period) + 1
    targets = t0 + period * np.arange(n_targets) - _T_EPS_S
    idx = np.searchsorted(t, targets, side="left")
    idx = np.unique(idx[idx < len(t)])
    if idx[-1] != len(t) - 1:
        idx = np.append(idx, len(t) - 1)
    return idx[:max_frames], period


def _pose_array(records: list[dict], key: str) -> np.ndarray:
    """(N, 3) poses [x, y, theta]; NaN rows where the pose is null."""
    out = np.full((len(records), 3), np.nan)
    for i, r in enumerate(records):
        p = r.get(key)
        if p is not None:
            out[i] = p[:3]
    return out


def _extent(grid: GridMap) -> tuple[float, float, float, float]:
    w, h = grid.size_m
    x0, y0 = grid.origin_m
    return (x0, x0 + w, y0, y0 + h)


#: tab10 without the blue, green, red and grey used for robot, odometry,
#: predicted collision and movers
_TRACK_COLOURS = ("tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


def _track_colour(track_id: int) -> str:
    return _TRACK_COLOURS[int(track_id) % len(_TRACK_COLOURS)]


class _Frame:
    """The figure and its moving artists."""

    def __init__(self, grid: GridMap, goals_xy, robot_radius_m: float,
                 n_mover_patches: int, has_truth: bool, figsize_in, dpi: int) -> None:
        self.fig = Figure(figsize=figsize_in, dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.ax = self.fig.add_subplot(1, 1, 1)
        ext = _extent(grid)
        occ = grid.occupied
        ax.imshow(np.ma.masked_where(~occ, occ), cmap="Greys", vmin=0, vmax=1, extent=ext,
                  origin="upper", interpolation="nearest", alpha=0.9)
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
        ax.set_xlabel("x (m)", fontsize=7)
        ax.set_ylabel("y (m)", fontsize=7)
        self.r = float(robot_radius_m)
        goals = np.asarray(list(goals_xy), dtype=float).reshape(-1, 2)
        self.goals = goals
        self.goal_pending, = ax.plot([], [], "*", color="gold", mec="black", ms=11, zorder=3)
        self.goal_done, = ax.plot([], [], "*", color="gold", mec="black", ms=11, alpha=0.3,
                                  zorder=3)
        self.movers = [Circle((0.0, 0.0), 0.1, fc="0.55", ec="0.3", alpha=0.7, zorder=4,
                              visible=False) for _ in range(n_mover_patches)]
        for c in self.movers:
            ax.add_patch(c)
        path_label = "driven (truth)" if has_truth else "driven (odometry)"
        self.path, = ax.plot([], [], "-", color="black", lw=1.3, zorder=5)
        self.odom_disc = Circle((0.0, 0.0), self.r, fc="none", ec="tab:green", ls="--",
                                lw=1.0, alpha=0.8, zorder=7, visible=False)
        ax.add_patch(self.odom_disc)
        self.odom_head, = ax.plot([], [], "-", color="tab:green", lw=1.0, alpha=0.8, zorder=7)
        self.robot = Circle((0.0, 0.0), self.r, fc="tab:blue", ec="navy", alpha=0.85,
                            zorder=6, visible=False)
        ax.add_patch(self.robot)
        self.head, = ax.plot([], [], "-", color="white", lw=1.6, zorder=7)
        self.waypoint, = ax.plot([], [], "D", color="tab:blue", mfc="none", ms=6, mew=1.3,
                                 zorder=6)
        self.tracks = ax.scatter(np.empty(0), np.empty(0), marker="x", s=40, linewidths=1.6,
                                 zorder=8)
        self.vel = LineCollection([], linewidths=1.3, zorder=8)
        ax.add_collection(self.vel)
        self.pred, = ax.plot([], [], "x", color="red", ms=10, mew=2.4, zorder=9)
        self.title = ax.set_title("", fontsize=8)
        handles = [
            Line2D([], [], color="black", lw=1.3, label=path_label),
            Line2D([], [], marker="o", ls="none", color="tab:blue", ms=7, label="robot"),
            Line2D([], [], marker="o", ls="none", mfc="none", mec="tab:green", ms=7,
                   label="odometry"),
            Line2D([], [], marker="o", ls="none", color="0.55", ms=7, label="movers (truth)"),
            Line2D([], [], marker="x", ls="none", color=_track_colour(0), ms=6, mew=1.5,
                   label=f"tracks, v x {VELOCITY_ARROW_S:g} s"),
            Line2D([], [], marker="D", ls="none", mfc="none", color="tab:blue", ms=5,
                   label="waypoint"),
            Line2D([], [], marker="x", ls="none", color="red", ms=8, mew=2.2,
                   label="predicted collision"),
            Line2D([], [], marker="*", ls="none", color="gold", mec="black", ms=9,
                   label="goal"),
        ]
        self.fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=6,
                        borderaxespad=0.2,
                        frameon=False, handlelength=1.5, columnspacing=1.0)
        self.fig.subplots_adjust(left=0.07, right=0.99, top=0.94, bottom=0.15)
        self.moving = [*self.movers, self.path, self.odom_disc, self.odom_head, self.robot,
                       self.head, self.waypoint, self.goal_done, self.goal_pending,
                       self.tracks, self.vel, self.pred, self.title]
        self.moving.sort(key=lambda a: a.get_zorder())  # blit in drawing order
        for a in self.moving:
            a.set_animated(True)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

    def pixel_of(self, xy_m) -> tuple[int, int]:
        """(column, row) of the image pixel showing world point ``xy_m`` (m)."""
        x, y = self.ax.transData.transform(np.asarray(xy_m, dtype=float)[:2])
        return int(math.floor(x)), int(math.floor(self.canvas.get_width_height()[1] - y))

    def render(self) -> Image.Image:
        """The current state blitted onto the static background, as a palette image."""
        self.canvas.restore_region(self.background)
        renderer = self.canvas.get_renderer()
        for a in self.moving:
            if a.get_visible():
                a.draw(renderer)
        rgba = np.asarray(self.canvas.buffer_rgba())
        rgb = Image.fromarray(np.ascontiguousarray(rgba[..., :3]), mode="RGB")
        return rgb.quantize(256, method=Image.Quantize.FASTOCTREE)

    @staticmethod
    def _heading(line: Line2D, pose: np.ndarray, length_m: float) -> None:
        x, y, th = pose
        line.set_data([x, x + length_m * math.cos(th)], [y, y + length_m * math.sin(th)])

    def update(self, rec: dict, path_xy: np.ndarray, robot_pose: np.ndarray,
               odom_pose: np.ndarray | None, t_decimals: int) -> None:
        self.path.set_data(path_xy[:, 0], path_xy[:, 1])
        ok = bool(np.all(np.isfinite(robot_pose)))
        self.robot.set_visible(ok)
        if ok:
            self.robot.center = (robot_pose[0], robot_pose[1])
            self._heading(self.head, robot_pose, self.r)
        else:
            self.head.set_data([], [])
        ok = odom_pose is not None and bool(np.all(np.isfinite(odom_pose)))
        self.odom_disc.set_visible(ok)
        if ok:
            self.odom_disc.center = (odom_pose[0], odom_pose[1])
            self._heading(self.odom_head, odom_pose, self.r)
        else:
            self.odom_head.set_data([], [])

        movers = rec.get("movers_true") or []
        for k, c in enumerate(self.movers):
            if k < len(movers):
                _mid, mx, my, mr = movers[k][:4]
                c.center = (mx, my)
                c.set_radius(mr)
                c.set_visible(True)
            else:
                c.set_visible(False)

        tracks = np.asarray(rec.get("tracks") or [], dtype=float).reshape(-1, 5)
        self.tracks.set_offsets(tracks[:, 1:3])
        colours = [_track_colour(i) for i in tracks[:, 0]]
        self.tracks.set_color(colours)
        end = tracks[:, 1:3] + VELOCITY_ARROW_S * tracks[:, 3:5]
        self.vel.set_segments(np.stack([tracks[:, 1:3], end], axis=1))
        self.vel.set_color(colours)

        wp = rec.get("waypoint")
        self.waypoint.set_data(([wp[0]], [wp[1]]) if wp is not None else ([], []))

        gi = int(rec.get("goal_index") or 0)
        self.goal_done.set_data(self.goals[:gi, 0], self.goals[:gi, 1])
        self.goal_pending.set_data(self.goals[gi:, 0], self.goals[gi:, 1])

        t = float(rec["t"])
        title = f"t = {t:.{t_decimals}f} s"
        if rec.get("speed_scale") is not None:
            title += f", speed scale {float(rec['speed_scale']):.2f}"
        if rec.get("collisions") is not None:
            title += f", collisions {int(rec['collisions'])}"
        pc = rec.get("predicted_collision")
        if pc is not None and pc.get("point_m") is not None:
            px, py = pc["point_m"][:2]
            self.pred.set_data([px], [py])
            title += f", predicted collision in {float(pc['time_s']):.1f} s"
            if pc.get("track_id") is not None:
                title += f" (track {pc['track_id']}"
                if pc.get("probability") is not None:
                    title += f", p {float(pc['probability']):.2f}"
                title += ")"
        else:
            self.pred.set_data([], [])
        self.title.set_text(title)


def frame_pixel(static_grid: GridMap, xy_m, *, figsize_in: tuple[float, float] = (6.4, 4.8),
                dpi: int = 80) -> tuple[int, int]:
    """(column, row) of the GIF pixel that shows world point ``xy_m`` (m).

    Same layout as :func:`write_gif` with the same ``static_grid``, ``figsize_in``
    and ``dpi``; row 0 is the top of the image.
    """
    return _Frame(static_grid, (), 0.1, 0, True, figsize_in, dpi).pixel_of(xy_m)


def write_gif(log_path: Path, static_grid: GridMap, out_path: Path, *, fps: int = 10,
              speedup: float = 1.0, max_frames: int = 300, robot_radius_m: float = 0.18,
              goals_xy=(), figsize_in: tuple[float, float] = (6.4, 4.8),
              dpi: int = 80) -> int:
    """Write an animated GIF of a drive session from its ``log.jsonl``.

    Each frame: the static map, the driven path so far (true pose, black; the
    odometry pose when the log has no truth), the robot disc with a heading
    line at the true pose, the odometry pose as a faint dashed disc, the movers
    (ground truth) as grey discs of their radius, the confirmed tracks as
    coloured crosses with a velocity segment (where the track would be after
    ``VELOCITY_ARROW_S``), the predicted collision point as a red x (its
    time-from-now, track and probability in the title), the current waypoint,
    the goals (reached ones faded), and the title
    ``t = 12.3 s, speed scale 0.45, collisions 0``.

    Parameters
    ----------
    log_path: the session's ``log.jsonl`` (keys as written by ``apfnav.session``).
    static_grid: the static map, drawn with ``origin="upper"`` and extent
        ``(x0, x0 + w, y0, y0 + h)`` like ``apfnav.plots``.
    out_path: the GIF to write (parent directories are created).
    fps: playback frames per second (> 0).
    speedup: sim seconds per playback second (> 0); frames sample the log every
        ``speedup / fps`` s of sim time (rule in the module docstring).
    max_frames: cap on the frame count (>= 2); a longer log is sampled more
        sparsely so the whole session fits.
    robot_radius_m: drawn robot radius (m).
    goals_xy: sequence of goal (x, y) in m, in visiting order.
    figsize_in, dpi: figure size (inches) and resolution; the GIF is
        ``round(w * dpi) x round(h * dpi)`` pixels.

    Returns
    -------
    The number of frames rendered. Pillow merges consecutive frames that are
    pixel-identical, so the file's ``n_frames`` can only be lower if nothing at
    all (title included) changed between two frames.

    Raises
    ------
    ValueError: the log cannot be read, is empty, or has a bad line (the message
        names the file and line), or a parameter is out of range.
    """
    if not (math.isfinite(robot_radius_m) and robot_radius_m > 0):
        raise ValueError(f"robot_radius_m must be > 0, got {robot_radius_m!r}")
    if dpi <= 0:
        raise ValueError(f"dpi must be > 0, got {dpi!r}")
    records = read_log(Path(log_path))
    times = np.array([float(r["t"]) for r in records])
    indices, period_s = sample_indices(times, fps=fps, speedup=speedup, max_frames=max_frames)
    t_decimals = max(1, math.ceil(-math.log10(period_s) - 1e-9)) if period_s < 1 else 1

    truth = _pose_array(records, "pose_true")
    odom = _pose_array(records, "pose_odom")
    has_truth = bool(np.isfinite(truth[:, 0]).any())
    robot = truth if has_truth else odom
    n_movers = max((len(r.get("movers_true") or []) for r in records), default=0)

    frame = _Frame(static_grid, goals_xy, robot_radius_m, n_movers, has_truth,
                   figsize_in, dpi)
    images = []
    for i in indices:
        frame.update(records[i], robot[: i + 1, :2], robot[i],
                     odom[i] if has_truth else None, t_decimals)
        images.append(frame.render())
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(out_path, format="GIF", save_all=True, append_images=images[1:],
                   duration=int(1000 / fps), loop=0)
    return len(images)
