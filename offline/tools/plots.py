"""Top-down path plots of software-in-the-loop runs: markers, centre line and the driven paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_paths(track, runs, out: str | Path, *, title: str | None = None) -> Path:
    """Write a PNG: the track's markers (left odd, right even, finish), its centre line, and for each
    run (a :class:`offline.sil.session.SilResult`) the true path driven, its start, its end and a crash mark.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(8, 8), dpi=110)
    ids, xy = track.marker_ids, track.marker_xy
    left, right, finish = (ids % 2 == 1), (ids > 0) & (ids % 2 == 0), ids == 0
    ax.plot(*track.centerline.T, "--", color="0.6", lw=1, label="centre line")
    ax.scatter(*xy[left].T, s=9, color="tab:blue", label="left markers (odd)")
    ax.scatter(*xy[right].T, s=9, color="tab:red", label="right markers (even)")
    ax.scatter(*xy[finish].T, s=60, marker="*", color="tab:green", label="finish (id 0)", zorder=4)
    for i, run in enumerate(runs):
        path = np.asarray(run.path)
        outcome = "finished" if run.finished else (run.stop_reason or "stopped")
        colour = f"C{(i + 2) % 10}"
        ax.plot(path[:, 1], path[:, 2], color=colour, lw=1.6,
                label=f"{run.start}: {outcome}, {100 * run.progress:.0f} %")
        ax.plot(path[0, 1], path[0, 2], "o", color=colour, ms=5)
        if run.crash is not None:
            ax.plot(path[-1, 1], path[-1, 2], "x", color="k", ms=10, mew=2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (track units)")
    ax.set_ylabel("y (track units)")
    ax.set_title(title or f"track {track.spec}")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out
