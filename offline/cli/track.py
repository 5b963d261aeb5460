"""`racer track show SPEC`: a top-down picture of a track, optionally with a robot's path.

The markers (left odd, right even, each with a tick toward where its face looks), ids labelled every
few pairs, the finish marker, the centre line and the three start poses as arrows, in the colours of
offline/tools/plots.py; a path CSV (columns x, y in track units, with or without a header row) is
drawn over them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from offline.tools.arguments import accept_track_specs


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
    from offline.tools.plots import plot_track, read_path_csv
    from offline.world.track import build_track

    track = build_track(args.spec, width=args.width, noise=args.noise, seed=args.seed)
    path = read_path_csv(args.path) if args.path else None
    title = f"{track.spec}: {track.num_pairs} pairs, {track.length:.1f} units"
    print(plot_track(track, args.out, path=path, label_every=args.label_every, title=title))
    return 0
