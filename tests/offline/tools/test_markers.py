"""offline/tools/markers.py: ids, sides, the page layout in millimetres and each marker's black cells."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from offline.tools import markers
from onboard.errors import ConfigError
from onboard.perception.detect import aruco_dictionary


def test_id_ranges():
    assert markers.parse_ids("0-3,7,5-6") == [0, 1, 2, 3, 5, 6, 7]
    with pytest.raises(argparse.ArgumentTypeError, match="ids like"):
        markers.parse_ids("3-1")


def test_sides_of_the_track():
    assert [markers.side_of(i) for i in (0, 1, 2, 179, 180)] == ["finish", "left", "right", "left", "right"]


def test_the_default_size_is_the_track_marker():
    assert markers.DEFAULT_SIZE_MM == pytest.approx(151.13, abs=0.01)
    assert markers.layout(markers.PAPER_MM["a4"], markers.DEFAULT_SIZE_MM)[:2] == (1, 1)


def test_the_black_runs_cover_exactly_the_black_cells():
    bits = markers.marker_bits(aruco_dictionary("DICT_4X4_1000"), 7)
    assert bits.shape == (6, 6) and bits[0].all() and bits[:, 0].all()  # the black border
    painted = np.zeros_like(bits)
    for row, column, length in markers.black_runs(bits):
        assert length > 0 and not painted[row, column:column + length].any()
        painted[row, column:column + length] = True
    assert (painted == bits).all()
    assert markers.black_runs(bits)[0] == (0, 0, 6)  # one rectangle for the top border


def test_pads_fill_the_page_inside_its_margins():
    paper, size = markers.PAPER_MM["a4"], 40.0
    columns, rows, pitch_x, pitch_y = markers.layout(paper, size)
    assert (columns, rows) == (3, 4)
    corners = markers.pad_corners(columns * rows, paper, size)
    pad = size * markers.PAD_RATIO
    xs, ys = {x for x, _ in corners}, {y for _, y in corners}
    assert len(xs) == columns and len(ys) == rows
    assert min(xs) - markers.MARGIN_MM == pytest.approx(paper[0] - markers.MARGIN_MM - (max(xs) + pad))
    x0, y_bar, length = markers.scale_bar(paper)
    assert length == markers.SCALE_BAR_MM and max(ys) + pad + markers.LABEL_MM <= y_bar
    with pytest.raises(ConfigError, match="does not fit"):
        markers.layout(markers.PAPER_MM["letter"], 300.0)
