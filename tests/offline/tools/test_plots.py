"""offline/tools/plots.py: every picture in the one colour scheme, as valid files of the expected size."""

from __future__ import annotations

import re
import struct
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure

from offline.tools import plots
from offline.tools.markers import PAPER_MM
from offline.world.track import build_track
from onboard.errors import RacerError
from onboard.perception.detect import aruco_dictionary

SCHEME = {
    name: getattr(plots, name)
    for name in ("LEFT_MARKER_COLOUR", "RIGHT_MARKER_COLOUR", "FINISH_COLOUR", "CENTRE_LINE_COLOUR",
                 "START_COLOUR", "PATH_COLOUR", "POLICY_COLOUR", "END_COLOUR", "REWARD_COLOUR")
}


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk, after checking the signature."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def pixels_of(image_bgr: np.ndarray, colour: str, tolerance: int = 6) -> int:
    r, g, b, _ = (round(255 * c) for c in to_rgba(colour))
    return int((np.abs(image_bgr.astype(int) - (b, g, r)).max(axis=2) <= tolerance).sum())


def colours_of(ax) -> set[tuple]:
    """Every face and line colour the artists on ``ax`` use, as RGBA tuples."""
    used = {tuple(to_rgba(line.get_color())) for line in ax.lines}
    for collection in ax.collections:
        used |= {tuple(c) for c in collection.get_facecolors()}
    arrows = [a.arrow_patch for a in ax.texts if getattr(a, "arrow_patch", None)]
    used |= {tuple(to_rgba(arrow.get_edgecolor())) for arrow in arrows}
    return used


def fake_run(path_xy, *, start="C", finished=True, crash=None, progress=1.0):
    t = np.arange(len(path_xy), dtype=float)[:, None]
    path = np.hstack([t, np.asarray(path_xy, dtype=float), np.zeros_like(t)])
    return SimpleNamespace(path=path, start=start, finished=finished, progress=progress, crash=crash,
                           stop_reason=None if finished else "bumper")


def test_the_scheme_gives_every_meaning_its_own_colour():
    rgba = [to_rgba(c) for c in SCHEME.values()]
    assert len(set(rgba)) == len(rgba)
    assert not set(map(to_rgba, plots.PATH_COLOURS)) & set(rgba) - {to_rgba(plots.PATH_COLOUR)}


def test_the_track_is_drawn_in_the_scheme_colours_only():
    track = build_track("-90,45")
    ax = Figure().subplots()
    plots.draw_track(ax, track, label_every=5)
    scheme = {to_rgba(SCHEME[k]) for k in ("LEFT_MARKER_COLOUR", "RIGHT_MARKER_COLOUR", "FINISH_COLOUR",
                                           "CENTRE_LINE_COLOUR", "START_COLOUR")}
    assert colours_of(ax) == scheme
    left, right, finish = ax.collections
    assert len(left.get_offsets()) == len(right.get_offsets()) == track.num_pairs
    assert finish.get_offsets().tolist() == [track.marker_xy[track.marker_ids == 0][0].tolist()]
    labels = {t.get_text() for t in ax.texts if t.get_text()}
    assert labels == {str(i) for k in range(1, track.num_pairs + 1, 5) for i in (2 * k - 1, 2 * k)}


def test_a_path_ends_in_the_crash_mark_of_the_scheme():
    ax = Figure().subplots()
    plots.draw_path(ax, [[0, 0], [1, 0], [2, 1]], end="crash")
    line, start, end = ax.lines
    assert to_rgba(line.get_color()) == to_rgba(start.get_color()) == to_rgba(plots.PATH_COLOUR)
    assert start.get_xydata().tolist() == [[0, 0]] and end.get_xydata().tolist() == [[2, 1]]
    assert end.get_marker() == "x" and to_rgba(end.get_color()) == to_rgba(plots.END_COLOUR)


def test_the_sil_path_plot(tmp_path):
    track = build_track("0x8")
    xy = np.stack([np.linspace(-1, 9, 50), np.zeros(50)], 1)
    runs = [fake_run(xy), fake_run(xy + [0, 0.4], start="L", finished=False, crash=object(), progress=0.5)]
    out = plots.plot_paths(track, runs, tmp_path / "sub" / "path.png", title="two runs")
    assert png_size(out) == (880, 880)  # 8 x 8 inches at 110 dpi
    image = cv2.imread(str(out))
    for colour in (plots.LEFT_MARKER_COLOUR, plots.RIGHT_MARKER_COLOUR, plots.FINISH_COLOUR,
                   *plots.PATH_COLOURS[:2], plots.END_COLOUR):
        assert pixels_of(image, colour) > 20, colour


def test_the_track_picture_and_an_unwritable_file(tmp_path):
    track = build_track("left")
    out = plots.plot_track(track, tmp_path / "track.png", path=np.array([[0, 0], [3, -1]]), title="left")
    width, height = png_size(out)
    assert 600 < width <= 960 and 600 < height <= 960  # 8 x 8 inches at 120 dpi, trimmed to the drawing
    assert pixels_of(cv2.imread(str(out)), plots.PATH_COLOUR) > 20
    with pytest.raises(RacerError, match="cannot write"):
        plots.plot_track(track, tmp_path / "no" / "such" / "track.png")


def test_the_report_run_plot(tmp_path):
    t = np.linspace(0, 10, 51)
    out = plots.plot_run(tmp_path / "plots" / "run.png", odometry_m=np.stack([t, np.sin(t)], 1), t_s=t,
                         w_sent=np.cos(t), w_policy=1.2 * np.cos(t), stop_reason="finish", title="a run")
    assert png_size(out) == (1210, 495)  # 11 x 4.5 inches at 110 dpi
    image = cv2.imread(str(out))
    assert pixels_of(image, plots.PATH_COLOUR) > 100 and pixels_of(image, plots.POLICY_COLOUR) > 20


def test_the_training_rewards_plot(tmp_path):
    rewards = np.random.default_rng(0).normal(size=300).cumsum()
    finished = (np.arange(300) % 3 == 0).astype(float)
    out = plots.plot_training_rewards(rewards, finished, tmp_path / "rewards.png")
    assert png_size(out) == (800, 450)  # 8 x 4.5 inches at 100 dpi
    image = cv2.imread(str(out))
    assert pixels_of(image, plots.REWARD_COLOUR) > 100 and pixels_of(image, plots.FINISH_COLOUR) > 100


def test_marker_sheets_are_paper_sized_png_pages_and_one_pdf(tmp_path):
    dictionary = aruco_dictionary("DICT_4X4_1000")
    plots.write_marker_sheets(tmp_path, [[0, 1], [2]], ["first", "second"], dictionary, 60.0, PAPER_MM["a4"],
                              dpi=50)
    for name in ("sheet-001.png", "sheet-002.png"):
        assert png_size(tmp_path / name) == (int(210 / 25.4 * 50), int(297 / 25.4 * 50))  # whole pixels
    pdf = (tmp_path / "markers.pdf").read_bytes()
    assert pdf.startswith(b"%PDF-") and len(re.findall(rb"/Type\s*/Page\b", pdf)) == 2
    boxes = re.findall(rb"/MediaBox\s*\[\s*0 0 ([\d.]+) ([\d.]+)\s*\]", pdf)
    a4_points = pytest.approx((595.28, 841.89), abs=0.1)
    assert boxes and all((float(w), float(h)) == a4_points for w, h in boxes)


def test_a_path_csv_with_or_without_a_header(tmp_path):
    named = tmp_path / "named.csv"
    named.write_text("t,y,x\n0,1,2\n1,3,4\n")
    assert plots.read_path_csv(named).tolist() == [[2, 1], [4, 3]]
    bare = tmp_path / "bare.csv"
    bare.write_text("0,1\n\n2.5,3\n")
    assert plots.read_path_csv(bare).tolist() == [[0, 1], [2.5, 3]]
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(RacerError, match="numeric x, y"):
        plots.read_path_csv(bad)
    with pytest.raises(RacerError, match="cannot read path"):
        plots.read_path_csv(tmp_path / "none.csv")


def test_the_performance_profiles_of_a_study(tmp_path):
    tau = np.linspace(0, 100, 11)
    profiles = {"a": {"tau": tau, "fraction": 1 - tau / 100, "low": 0.9 - tau / 120, "high": 1 - tau / 110},
                "b": {"tau": tau, "fraction": np.ones(11), "low": [None] * 11, "high": [None] * 11}}
    out = plots.plot_performance_profiles(profiles, tmp_path / "study" / "profile.png")
    assert png_size(out) == (700, 450)  # 7 x 4.5 inches at 100 dpi
    image = cv2.imread(str(out))
    assert all(pixels_of(image, colour) > 50 for colour in plots.PATH_COLOURS[:2])
