"""Printable ArUco marker sheets at true size: which ids, which side of the track, where each marker
sits on the paper and which of its cells are black (offline/tools/plots.py draws the pages).

Each marker stands on its white pad (the pad is 0.2 / 0.1778 of the marker, as on the original
track), labelled with its id and its side of the track (odd: left, even: right, 0: finish). Every page
carries a 100 mm scale bar to check the print with a ruler. The pads are laid out in a grid that fills
the paper (A4 or US letter), in millimetres from the page's top-left corner, y down; the default
marker size is the track's (0.1778 units of 0.85 m), one per A4 page.
"""

from __future__ import annotations

import argparse

import cv2
import numpy as np

from onboard import contract as C
from onboard.errors import ConfigError

PAPER_MM = {"a4": (210.0, 297.0), "letter": (215.9, 279.4)}
MARGIN_MM = 10.0
PAD_GAP_MM = 6.0  # between two pads of a row
LABEL_MM = 12.0  # room under each pad for its label
SCALE_BAR_MM = 100.0
SCALE_BAND_MM = 18.0  # room at the bottom of the page for the scale bar
PAD_RATIO = 0.2 / C.MARKER_SIZE_UNITS  # pad edge / marker edge
DEFAULT_SIZE_MM = C.MARKER_SIZE_UNITS * C.UNIT_LENGTH_M * 1000.0


def parse_ids(text: str) -> list[int]:
    """ "0-180" or "1,2,7-9" -> sorted unique ids."""
    ids: set[int] = set()
    try:
        for part in text.split(","):
            lo, _, hi = part.strip().partition("-")
            first, last = int(lo), int(hi) if hi else int(lo)
            if first < 0 or last < first:
                raise ValueError
            ids.update(range(first, last + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(f"ids like 0-180 or 1,2,7-9, got {text!r}") from None
    return sorted(ids)


def side_of(marker_id: int) -> str:
    if marker_id == C.FINISH_ID:
        return "finish"
    return "left" if marker_id % 2 else "right"


def marker_bits(dictionary, marker_id: int) -> np.ndarray:
    """The marker's cells including the black border, (n, n) bool, True = black."""
    cells = dictionary.markerSize + 2
    return cv2.aruco.generateImageMarker(dictionary, marker_id, cells, borderBits=1) < 128


def black_runs(bits: np.ndarray) -> list[tuple[int, int, int]]:
    """(row, first column, length) of every horizontal run of black cells: one rectangle each."""
    runs = []
    for row, line in enumerate(bits):
        edges = np.flatnonzero(np.diff(np.concatenate(([0], line.astype(np.int8), [0]))))
        starts, ends = edges[::2], edges[1::2]
        runs += [(row, int(a), int(b - a)) for a, b in zip(starts, ends, strict=True)]
    return runs


def layout(paper_mm: tuple[float, float], size_mm: float) -> tuple[int, int, float, float]:
    """Grid columns and rows per page and the cell pitch (x, y) in mm for markers of ``size_mm``."""
    width, height = paper_mm
    pad = size_mm * PAD_RATIO
    pitch_x, pitch_y = pad + PAD_GAP_MM, pad + LABEL_MM
    columns = int((width - 2 * MARGIN_MM + PAD_GAP_MM) // pitch_x)
    rows = int((height - 2 * MARGIN_MM - SCALE_BAND_MM) // pitch_y)
    if columns < 1 or rows < 1:
        raise ConfigError(
            f"a {size_mm:.0f} mm marker ({pad:.0f} mm with its pad) does not fit on "
            f"{width:.0f}x{height:.0f} mm paper with {MARGIN_MM:.0f} mm margins"
        )
    return columns, rows, pitch_x, pitch_y


def pad_corners(count: int, paper_mm: tuple[float, float], size_mm: float) -> list[tuple[float, float]]:
    """Top-left corners (mm) of a page's first ``count`` pads, row by row, the grid centred across."""
    columns, _, pitch_x, pitch_y = layout(paper_mm, size_mm)
    left = (paper_mm[0] - (columns * pitch_x - PAD_GAP_MM)) / 2.0
    return [(left + (k % columns) * pitch_x, MARGIN_MM + (k // columns) * pitch_y) for k in range(count)]


def scale_bar(paper_mm: tuple[float, float]) -> tuple[float, float, float]:
    """(x, y, length) in mm of the page's scale bar: 100 mm (less on narrow paper) above the margin."""
    width, height = paper_mm
    return MARGIN_MM, height - MARGIN_MM - 6.0, min(SCALE_BAR_MM, width - 2 * MARGIN_MM)
