"""`racer markers`: printable ArUco marker sheets at true size, as PNG pages and one multi-page PDF.

    racer markers --ids 0-180 --size-mm 151 --out sheets/

Each marker is drawn as vector squares (crisp at any printer resolution) on its white pad (the pad is
0.2 / 0.1778 of the marker, as on the original track, with a thin grey cut line), labelled with its id
and its side of the track (odd: left, even: right, 0: finish). Every page carries a 100 mm scale bar:
print at 100 % ("actual size") and check it with a ruler. Markers are laid out in a grid that fills
the paper (A4 or US letter); the default marker size is the track's (0.1778 units of 0.85 m = 151 mm),
one per A4 page.
"""

from __future__ import annotations

import argparse

import cv2
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from onboard import contract as C
from onboard.errors import ConfigError

PAPER_MM = {"a4": (210.0, 297.0), "letter": (215.9, 279.4)}
MARGIN_MM = 10.0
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


def draw_marker(ax, bits: np.ndarray, x_mm: float, y_mm: float, size_mm: float) -> None:
    """Black cells as rectangles, one per horizontal run, top-left of the marker at (x_mm, y_mm)."""
    cell = size_mm / bits.shape[0]
    for row, line in enumerate(bits):
        col = 0
        while col < len(line):
            if not line[col]:
                col += 1
                continue
            start = col
            while col < len(line) and line[col]:
                col += 1
            ax.add_patch(
                Rectangle(
                    (x_mm + start * cell, y_mm + row * cell),
                    (col - start) * cell,
                    cell,
                    facecolor="black",
                    edgecolor="none",
                    antialiased=False,
                )
            )


def layout(paper_mm: tuple[float, float], size_mm: float) -> tuple[int, int, float, float]:
    """Grid columns and rows per page and the cell pitch (x, y) in mm for markers of ``size_mm``."""
    width, height = paper_mm
    pad = size_mm * PAD_RATIO
    pitch_x, pitch_y = pad + 6.0, pad + LABEL_MM
    columns = int((width - 2 * MARGIN_MM + 6.0) // pitch_x)
    rows = int((height - 2 * MARGIN_MM - SCALE_BAND_MM) // pitch_y)
    if columns < 1 or rows < 1:
        raise ConfigError(
            f"a {size_mm:.0f} mm marker ({pad:.0f} mm with its pad) does not fit on "
            f"{width:.0f}x{height:.0f} mm paper with {MARGIN_MM:.0f} mm margins"
        )
    return columns, rows, pitch_x, pitch_y


def sheet(ids: list[int], dictionary, size_mm: float, paper_mm: tuple[float, float], title: str) -> Figure:
    """One page as a matplotlib Figure exactly paper-sized, drawn in millimetres (y down)."""
    width, height = paper_mm
    columns, rows, pitch_x, pitch_y = layout(paper_mm, size_mm)
    figure = Figure(figsize=(width / 25.4, height / 25.4))
    FigureCanvasAgg(figure)
    ax = figure.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)
    ax.set_axis_off()
    pad = size_mm * PAD_RATIO
    used_width = columns * pitch_x - 6.0
    left = (width - used_width) / 2.0
    for k, marker_id in enumerate(ids):
        row, column = divmod(k, columns)
        px, py = left + column * pitch_x, MARGIN_MM + row * pitch_y
        ax.add_patch(Rectangle((px, py), pad, pad, facecolor="white", edgecolor="0.75", linewidth=0.3))
        margin = (pad - size_mm) / 2.0
        draw_marker(ax, marker_bits(dictionary, marker_id), px + margin, py + margin, size_mm)
        ax.text(
            px + pad / 2,
            py + pad + 2.0,
            f"id {marker_id}  {side_of(marker_id)}",
            ha="center",
            va="top",
            fontsize=9 if pad > 40 else 6,
        )
        ax.text(
            px + pad / 2, py + pad + 6.5, f"{size_mm:.1f} mm", ha="center", va="top", fontsize=5, color="0.4"
        )
    # Scale bar: 100 mm with 10 mm ticks (shorter when the paper is narrow).
    bar = min(SCALE_BAR_MM, width - 2 * MARGIN_MM)
    y = height - MARGIN_MM - 6.0
    x0 = MARGIN_MM
    ax.add_patch(Rectangle((x0, y), bar, 1.0, facecolor="black", edgecolor="none"))
    for tick in np.arange(0.0, bar + 1e-9, 10.0):
        ax.add_patch(Rectangle((x0 + tick - 0.15, y - 2.0), 0.3, 2.0, facecolor="black", edgecolor="none"))
    ax.text(
        x0,
        y + 2.5,
        f"{bar:.0f} mm: print at 100 % (actual size) and check with a ruler",
        va="top",
        fontsize=7,
    )
    ax.text(width - MARGIN_MM, y + 2.5, title, ha="right", va="top", fontsize=7, color="0.4")
    return figure
