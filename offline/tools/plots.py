"""Every picture the project draws, in one colour scheme: a track top-down (`racer track show`), the
paths of software-in-the-loop runs (`racer sil`, `racer demo`), a field run's odometry and w
(`racer report --plots`), the printable marker sheets (`racer markers`), the training rewards
(`racer train`) and the performance profiles of a study (`racer sweep report --plots`).

matplotlib is imported in this module only. Pictures are drawn on Figure objects of their own (no
pyplot, no global backend or figure state) and written as files. Modules that must load without
matplotlib (the report's tables, the software in the loop) import this one when they draw.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from offline.tools.markers import (
    MARGIN_MM,
    PAD_RATIO,
    black_runs,
    marker_bits,
    pad_corners,
    scale_bar,
    side_of,
)
from offline.world.track import START_OFFSETS, Track
from onboard.errors import RacerError

# The colour scheme (matplotlib colour names): one meaning, one colour, in every picture.
LEFT_MARKER_COLOUR = "tab:blue"  # odd ids
RIGHT_MARKER_COLOUR = "tab:orange"  # even ids
FINISH_COLOUR = "tab:green"  # the finish marker (id 0), and finish rates
CENTRE_LINE_COLOUR = "0.6"
START_COLOUR = "tab:purple"  # the track's start poses
# One per run (or per configuration of a study) in a picture of several:
PATH_COLOURS = ("tab:red", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")
PATH_COLOUR = PATH_COLOURS[0]  # a driven path, and the w sent to the base
POLICY_COLOUR = "0.4"  # what the policy asked for, beside what was sent
REWARD_COLOUR = "midnightblue"  # training rewards per episode
END_COLOUR = "black"  # where a run ended: an x on a crash, a square on another stop
INK, PAPER, CUT_LINE_COLOUR, NOTE_COLOUR = "black", "white", "0.75", "0.4"  # marker sheets
GRID_ALPHA = 0.3
END_MARKS = {"crash": "x", "stop": "s"}


def _save(fig: Figure, out: Path, **savefig) -> Path:
    """Write ``fig`` to ``out``; a path that cannot be written is a one-line RacerError."""
    try:
        fig.savefig(out, **savefig)
    except OSError as exc:
        raise RacerError(f"cannot write {out}: {exc.strerror or exc}") from None
    return out


# --- tracks and driven paths ---------------------------------------------------------------------------
def draw_track(ax: Axes, track: Track, *, label_every: int | None = None) -> None:
    """The track top-down in track units: its markers (each with a tick along the way its face looks),
    ids labelled every ``label_every`` pairs, the finish, the centre line and the start poses."""
    ids, xy, yaw = track.marker_ids, track.marker_xy, track.marker_normal_yaw
    left, right, finish = ids % 2 == 1, (ids % 2 == 0) & (ids > 0), ids == 0
    ax.plot(*track.centerline.T, "--", color=CENTRE_LINE_COLOUR, lw=0.8, label="centre line")
    for mask, colour, name in ((left, LEFT_MARKER_COLOUR, "left markers (odd)"),
                               (right, RIGHT_MARKER_COLOUR, "right markers (even)")):
        ax.scatter(*xy[mask].T, s=12, color=colour, label=name, zorder=3)
        tip = xy[mask] + 0.35 * np.stack([np.cos(yaw[mask]), np.sin(yaw[mask])], 1)
        ax.plot(np.stack([xy[mask, 0], tip[:, 0]]), np.stack([xy[mask, 1], tip[:, 1]]), color=colour, lw=0.6)
    ax.scatter(*xy[finish].T, s=120, marker="*", color=FINISH_COLOUR, label="finish (id 0)", zorder=4)
    if label_every:
        for k in range(1, track.num_pairs + 1, label_every):
            for marker_id in (2 * k - 1, 2 * k):
                ax.annotate(str(marker_id), tuple(xy[marker_id - 1]), textcoords="offset points",
                            xytext=(3, 3), fontsize=7)
    for name in START_OFFSETS:
        x, y, heading = track.start_pose(name)
        ax.annotate("", xy=(x + 0.8 * math.cos(heading), y + 0.8 * math.sin(heading)), xytext=(x, y),
                    arrowprops=dict(arrowstyle="->", color=START_COLOUR, lw=1.2))
    _finish_axes(ax, "track units")


def draw_path(ax: Axes, xy, *, colour: str = PATH_COLOUR, label: str | None = None,
              start_label: str | None = None, end: str | None = None, end_label: str | None = None) -> None:
    """A driven path, (T, >= 2) positions: the line, a dot where it began and, with ``end`` ("crash" or
    "stop"), a mark where it ended."""
    xy = np.asarray(xy, dtype=float)[:, :2]
    if not len(xy):
        return
    ax.plot(*xy.T, color=colour, lw=1.5, label=label)
    ax.plot(*xy[0], "o", color=colour, ms=5, label=start_label)
    if end is not None:
        ax.plot(*xy[-1], END_MARKS[end], color=END_COLOUR, ms=8, mew=2, label=end_label)


def _finish_axes(ax: Axes, unit: str) -> None:
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y ({unit})")
    ax.grid(alpha=GRID_ALPHA)


def plot_track(track: Track, out: Path, *, path=None, label_every: int = 5, title: str | None = None) -> Path:
    """`racer track show`: a PNG of the track, its ids labelled, with a robot's path (T, 2) if given."""
    fig = Figure(figsize=(8, 8))
    ax = fig.subplots()
    draw_track(ax, track, label_every=max(1, label_every))
    if path is not None:
        draw_path(ax, path, label="robot path")
    ax.set_title(title or track.spec)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, Path(out), dpi=120, bbox_inches="tight")


def plot_paths(track: Track, runs: Sequence, out: str | Path, *, title: str | None = None) -> Path:
    """A PNG of the track and, for each run (an :class:`offline.sil.session.SilResult`), the true path
    driven, where it began and an x where it crashed; the legend gives each run's outcome."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(8, 8), dpi=110)
    ax = fig.subplots()
    draw_track(ax, track)
    for i, run in enumerate(runs):
        outcome = "finished" if run.finished else (run.stop_reason or "stopped")
        draw_path(ax, run.path[:, 1:3], colour=PATH_COLOURS[i % len(PATH_COLOURS)],
                  label=f"{run.start}: {outcome}, {100 * run.progress:.0f} %",
                  end="crash" if run.crash is not None else None)
    ax.set_title(title or f"track {track.spec}")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return _save(fig, out)


def read_path_csv(path: Path) -> np.ndarray:
    """(T, 2) positions from a CSV whose first two numeric columns (or columns named x, y) hold x, y."""
    try:
        with open(path, newline="") as f:
            rows = [r for r in csv.reader(f) if r and any(cell.strip() for cell in r)]
    except OSError as exc:
        raise RacerError(f"cannot read path {path}: {exc.strerror or exc}") from None
    if not rows:
        raise RacerError(f"path {path} is empty")
    cols = (0, 1)
    header = [c.strip().lower() for c in rows[0]]
    if "x" in header and "y" in header:
        cols, rows = (header.index("x"), header.index("y")), rows[1:]
    try:
        xy = np.array([[float(r[cols[0]]), float(r[cols[1]])] for r in rows])
    except (ValueError, IndexError):
        raise RacerError(
            f"path {path}: need numeric x, y columns (optionally a header naming x and y)"
        ) from None
    if xy.size == 0:
        raise RacerError(f"path {path} has no positions")
    return xy


# --- a field run ---------------------------------------------------------------------------------------
def plot_run(out: Path, *, odometry_m, t_s, w_sent, w_policy, stop_reason: str, title: str) -> Path:
    """`racer report --plots`: a PNG of one run's odometry path (m) and of w over time (rad/s), the w
    sent to the base beside the policy's."""
    fig = Figure(figsize=(11, 4.5))
    ax_path, ax_w = fig.subplots(1, 2)
    if len(odometry_m):
        draw_path(ax_path, odometry_m, start_label="start", end="stop", end_label=f"stop: {stop_reason}")
        ax_path.legend(loc="best", fontsize=8)
    _finish_axes(ax_path, "m")
    ax_path.set_title("odometry path")
    ax_w.step(t_s, w_sent, where="post", color=PATH_COLOUR, label="w sent")
    ax_w.step(t_s, w_policy, "--", where="post", lw=1, color=POLICY_COLOUR, label="w of the policy")
    ax_w.set(xlabel="time (s)", ylabel="angular velocity (rad/s)", title="w over time")
    ax_w.legend(loc="best", fontsize=8)
    ax_w.grid(alpha=GRID_ALPHA)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    return _save(fig, out, dpi=110)


# --- marker sheets -------------------------------------------------------------------------------------
def marker_sheet(ids: list[int], dictionary, size_mm: float, paper_mm: tuple[float, float],
                 title: str) -> Figure:
    """One page, a Figure exactly paper-sized, drawn in millimetres (y down): each marker as vector
    squares (crisp at any printer resolution) on its pad with a thin cut line, its label, the scale bar."""
    width, height = paper_mm
    figure = Figure(figsize=(width / 25.4, height / 25.4))
    ax = figure.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)
    ax.set_axis_off()
    pad = size_mm * PAD_RATIO
    for marker_id, (px, py) in zip(ids, pad_corners(len(ids), paper_mm, size_mm), strict=True):
        ax.add_patch(Rectangle((px, py), pad, pad, facecolor=PAPER, edgecolor=CUT_LINE_COLOUR, linewidth=0.3))
        x0, y0 = px + (pad - size_mm) / 2.0, py + (pad - size_mm) / 2.0
        bits = marker_bits(dictionary, marker_id)
        cell = size_mm / bits.shape[0]
        for row, column, length in black_runs(bits):
            ax.add_patch(Rectangle((x0 + column * cell, y0 + row * cell), length * cell, cell, facecolor=INK,
                                   edgecolor="none", antialiased=False))
        ax.text(px + pad / 2, py + pad + 2.0, f"id {marker_id}  {side_of(marker_id)}", ha="center", va="top",
                fontsize=9 if pad > 40 else 6)
        ax.text(px + pad / 2, py + pad + 6.5, f"{size_mm:.1f} mm", ha="center", va="top", fontsize=5,
                color=NOTE_COLOUR)
    _draw_scale_bar(ax, paper_mm, title)
    return figure


def _draw_scale_bar(ax: Axes, paper_mm: tuple[float, float], title: str) -> None:
    """The scale bar with 10 mm ticks and the print instruction; the page's title at the right."""
    x0, y, bar = scale_bar(paper_mm)
    ax.add_patch(Rectangle((x0, y), bar, 1.0, facecolor=INK, edgecolor="none"))
    for tick in np.arange(0.0, bar + 1e-9, 10.0):
        ax.add_patch(Rectangle((x0 + tick - 0.15, y - 2.0), 0.3, 2.0, facecolor=INK, edgecolor="none"))
    ax.text(x0, y + 2.5, f"{bar:.0f} mm: print at 100 % (actual size) and check with a ruler", va="top",
            fontsize=7)
    ax.text(paper_mm[0] - MARGIN_MM, y + 2.5, title, ha="right", va="top", fontsize=7, color=NOTE_COLOUR)


def write_marker_sheets(out: Path, pages: list[list[int]], titles: list[str], dictionary, size_mm: float,
                        paper_mm: tuple[float, float], *, dpi: int) -> None:
    """OUT/sheet-NNN.png (at ``dpi``) and OUT/markers.pdf with a page per sheet."""
    with PdfPages(out / "markers.pdf") as pdf:
        for number, (ids, title) in enumerate(zip(pages, titles, strict=True), start=1):
            figure = marker_sheet(ids, dictionary, size_mm, paper_mm, title)
            figure.savefig(out / f"sheet-{number:03d}.png", dpi=dpi)
            pdf.savefig(figure)


# --- training ------------------------------------------------------------------------------------------
def plot_training_rewards(rewards: np.ndarray, finished: np.ndarray, out: Path) -> Path:
    """`racer train`'s DIR/rewards.png: the reward of every episode and its running mean (as the paper's
    figure), with the running finish rate on a second axis; rewards and finished (0/1) one per episode."""
    window = max(1, min(100, len(rewards)))
    kernel = np.ones(window) / window
    fig = Figure(figsize=(8, 4.5))
    ax = fig.subplots()
    episodes = np.arange(1, len(rewards) + 1)
    ax.plot(episodes, rewards, color=REWARD_COLOUR, alpha=0.25, linewidth=0.6, label="episode reward")
    if len(rewards):
        ax.plot(episodes[window - 1:], np.convolve(rewards, kernel, "valid"), color=REWARD_COLOUR,
                label=f"mean of {window}")
    ax.set_xlabel("episode")
    ax.set_ylabel("reward")
    twin = ax.twinx()
    if len(finished):
        twin.plot(episodes[window - 1:], 100 * np.convolve(finished, kernel, "valid"), color=FINISH_COLOUR,
                  label=f"finish % (mean of {window})")
    twin.set_ylabel("finish %")
    twin.set_ylim(0, 100)
    lines = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
    ax.legend(lines, [line.get_label() for line in lines], loc="upper left", fontsize=8)
    ax.set_title(f"Training rewards ({len(rewards)} episodes)")
    fig.tight_layout()
    return _save(fig, Path(out), dpi=100)


# --- studies -------------------------------------------------------------------------------------------
def plot_performance_profiles(profiles: dict[str, dict], out: Path, *, title: str | None = None) -> Path:
    """`racer sweep report --plots`: per configuration (label -> {tau, fraction, low, high}, as
    offline/sweep/stats.py performance_profile), the fraction of its runs with finish % >= tau, and the
    95 % band of the stratified bootstrap where there is one (two seeds or more)."""
    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    for i, (label, profile) in enumerate(profiles.items()):
        colour = PATH_COLOURS[i % len(PATH_COLOURS)]
        tau = np.asarray(profile["tau"], dtype=float)
        ax.step(tau, profile["fraction"], where="post", color=colour, label=label)
        if None not in profile["low"]:
            ax.fill_between(tau, profile["low"], profile["high"], step="post", color=colour, alpha=0.2,
                            linewidth=0)
    ax.set_xlabel("finish % threshold tau")
    ax.set_ylabel("fraction of runs with finish % >= tau")
    ax.set_xlim(0, 100)
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=GRID_ALPHA)
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(title or "Performance profile (runs = seeds x evaluation rows)")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    return _save(fig, out, dpi=100)
