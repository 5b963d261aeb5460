"""ReplaySource: a folder in name order, a video file, real-time playback, the end, clear errors."""

from __future__ import annotations

import pytest

from onboard.camera.replay import ReplaySource
from onboard.camera.uri import open_camera
from onboard.errors import RacerError


def test_replay_directory_in_name_order_then_end_of_stream(tmp_path, write_images):
    write_images(tmp_path / "run", ["frame_002.png", "frame_000.png", "frame_001.bmp"])
    (tmp_path / "run" / "notes.txt").write_text("not an image")
    source = open_camera(f"replay:{tmp_path / 'run'}")
    frames = []
    while (frame := source.latest()) is not None:
        frames.append(frame)
    # written values 0, 10, 20 in the order above; name order is 000, 001, 002
    assert [int(f.image[0, 0, 0]) for f in frames] == [10, 20, 0]
    assert [f.seq for f in frames] == [0, 1, 2]
    assert all(b.t > a.t for a, b in zip(frames, frames[1:], strict=False))
    assert source.ended and source.lost and source.latest() is None


def test_replay_video_file(tmp_path, write_video):
    write_video(tmp_path / "run.avi", 5)
    source = ReplaySource(tmp_path / "run.avi")
    values = []
    while (frame := source.latest()) is not None:
        values.append(int(frame.image[12, 16, 0]))
    assert len(values) == 5 and values == sorted(values)  # MJPG is lossy: order, not exact values
    assert source.ended


def test_replay_in_real_time_gives_the_newest_due_frame(tmp_path, write_images):
    write_images(tmp_path / "run", [f"{i:02d}.png" for i in range(6)])
    now = [100.0]
    source = ReplaySource(tmp_path / "run", fps=10.0, clock=lambda: now[0])
    assert source.latest().seq == 0
    now[0] += 0.25  # frames 1 and 2 came and went: a slow reader skips to the newest
    frame = source.latest()
    assert frame.seq == 2 and int(frame.image[0, 0, 0]) == 20 and frame.t == pytest.approx(100.2)
    assert source.latest() is frame  # nothing new yet: the same frame again
    now[0] += 1.0
    assert source.latest() is None and source.ended


@pytest.mark.parametrize(
    "uri,message", [("replay:/no/such/dir", "does not exist"), ("replay:", "needs a path")]
)
def test_replay_errors(uri, message):
    with pytest.raises(RacerError, match=message):
        open_camera(uri)


def test_empty_replay_directory(tmp_path):
    with pytest.raises(RacerError, match="no .* images"):
        open_camera(f"replay:{tmp_path}")
