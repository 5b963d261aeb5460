"""`racer markers`: printable marker sheets (PNG and PDF) at true size.

    racer markers --ids 0-180 --size-mm 151 --out sheets/

Print at 100 % ("actual size") and check the scale bar with a ruler.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from offline.tools.markers import DEFAULT_SIZE_MM, PAPER_MM, layout, parse_ids
from onboard.errors import ConfigError, RacerError
from onboard.perception.detect import aruco_dictionary


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ids", type=parse_ids, default=parse_ids("0-180"), help="e.g. 0-180 or 1,2,7-9")
    parser.add_argument("--size-mm", type=float, default=DEFAULT_SIZE_MM, help="black square edge, mm")
    parser.add_argument("--out", required=True, help="folder for sheet-NNN.png and markers.pdf")
    parser.add_argument("--paper", choices=sorted(PAPER_MM), default="a4")
    parser.add_argument("--dictionary", default="DICT_4X4_1000")
    parser.add_argument("--dpi", type=int, default=300, help="PNG resolution")


def run(args: argparse.Namespace) -> int:
    if not args.size_mm > 0:
        raise ConfigError(f"--size-mm must be positive, got {args.size_mm}")
    dictionary = aruco_dictionary(args.dictionary)
    count = dictionary.bytesList.shape[0]
    if args.ids[-1] >= count:
        raise ConfigError(f"{args.dictionary} holds ids 0..{count - 1}; asked for {args.ids[-1]}")
    paper = PAPER_MM[args.paper]
    columns, rows, _, _ = layout(paper, args.size_mm)
    per_page = columns * rows
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RacerError(f"cannot create {out}: {exc.strerror}") from None
    pages = [args.ids[i : i + per_page] for i in range(0, len(args.ids), per_page)]
    titles = [f"{args.dictionary} ids {ids[0]}-{ids[-1]}, page {number}/{len(pages)}"
              for number, ids in enumerate(pages, start=1)]
    from offline.tools.plots import write_marker_sheets

    write_marker_sheets(out, pages, titles, dictionary, args.size_mm, paper, dpi=args.dpi)
    layout_text = f"{per_page} markers of {args.size_mm:.1f} mm per {args.paper} page"
    print(f"wrote {len(pages)} sheets ({layout_text}) and markers.pdf to {out}")
    return 0
