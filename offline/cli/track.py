"""`racer track show SPEC`: a top-down picture of a track, optionally with a robot's path.

Left (odd id) markers blue, right (even id) orange, ids labelled every few pairs, the finish marker
a red star, the centre line dashed, the three start poses as arrows; a path CSV (columns x, y in
track units, with or without a header row) is drawn in red.
"""

from __future__ import annotations

import argparse
import csv
import math
import re
from pathlib import Path

import numpy as np

from offline.world.track import START_OFFSETS, Track, build_track
from onboard.errors import RacerError

LEFT_COLOUR, RIGHT_COLOUR, PATH_COLOUR = "tab:blue", "tab:orange", "tab:red"


def accept_track_specs(parser: argparse.ArgumentParser) -> None:
    """Let `parser` read a spec that starts with a minus sign (a left turn, "-90,45") as a value.

    argparse takes any word starting with "-" for an option unless it looks like a negative number;
    widening its notion of a number to spec strings makes "--track -90,45" work without "=".
    """
    parser._negative_number_matcher = re.compile(r"^-\d[\d.,@x+-]*$")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="track_command", metavar="ACTION", required=True)
    show = sub.add_parser("show", help="draw a track spec top-down to a PNG", description=__doc__)
    accept_track_specs(show)
    show.add_argument("spec", help="track spec, e.g. -90,90 or 0x5,-135@6x20,60@14 or oval-acw")
    show.add_argument("--noise", action="store_true", help="apply the training track noise")
    show.add_argument("--seed", type=int, default=None, help="seed of the track noise")
    show.add_argument("--width", type=float, default=2.0, help="track width, units (default 2)")
    show.add_argument("--out", type=Path, default=Path("track.png"), help="output PNG (default track.png)")
    show.add_argument("--path", type=Path, default=None, help="CSV of robot positions x,y to draw")
    show.add_argument("--label-every", type=int, default=5, metavar="N", help="label ids every N pairs")


def run(args: argparse.Namespace) -> int:
    track = build_track(args.spec, width=args.width, noise=args.noise, seed=args.seed)
    path = read_path_csv(args.path) if args.path else None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 8))
    draw_track(ax, track, path=path, label_every=args.label_every)
    ax.set_title(f"{track.spec}: {track.num_pairs} pairs, {track.length:.1f} units")
    try:
        fig.savefig(args.out, dpi=120, bbox_inches="tight")
    except OSError as exc:
        raise RacerError(f"cannot write {args.out}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    print(args.out)
    return 0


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


def draw_track(ax, track: Track, *, path: np.ndarray | None = None, label_every: int = 5) -> None:
    """Draw `track` (and an optional path (T, 2)) on a matplotlib Axes, equal aspect, track units."""
    ids, xy = track.marker_ids, track.marker_xy
    left, right, finish = ids % 2 == 1, (ids % 2 == 0) & (ids > 0), ids == 0
    ax.plot(*track.centerline.T, "--", color="0.6", lw=0.8, label="centre line")
    for mask, colour, name in ((left, LEFT_COLOUR, "left (odd)"), (right, RIGHT_COLOUR, "right (even)")):
        ax.scatter(*xy[mask].T, s=14, color=colour, label=name, zorder=3)
        # A short tick along each marker's normal shows which way its face looks.
        tip = xy[mask] + 0.35 * np.stack(
            [np.cos(track.marker_normal_yaw[mask]), np.sin(track.marker_normal_yaw[mask])], 1
        )
        ax.plot(np.stack([xy[mask, 0], tip[:, 0]]), np.stack([xy[mask, 1], tip[:, 1]]), color=colour, lw=0.6)
    ax.scatter(*xy[finish].T, s=160, marker="*", color="tab:red", label="finish (id 0)", zorder=4)
    step = max(1, label_every)
    for k in range(1, track.num_pairs + 1, step):
        for marker_id in (2 * k - 1, 2 * k):
            x, y = xy[marker_id - 1]
            ax.annotate(str(marker_id), (x, y), textcoords="offset points", xytext=(3, 3), fontsize=7)
    for name in START_OFFSETS:
        x, y, yaw = track.start_pose(name)
        ax.annotate(
            "",
            xy=(x + 0.8 * math.cos(yaw), y + 0.8 * math.sin(yaw)),
            xytext=(x, y),
            arrowprops=dict(arrowstyle="->", color="tab:green", lw=1.2),
        )
    if path is not None and len(path):
        ax.plot(*np.asarray(path)[:, :2].T, color=PATH_COLOUR, lw=1.2, label="robot path")
    ax.set_aspect("equal")
    ax.set_xlabel("x, units")
    ax.set_ylabel("y, units")
    ax.grid(True, lw=0.3)
    ax.legend(loc="best", fontsize=8)
