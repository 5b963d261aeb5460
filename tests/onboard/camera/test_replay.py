"""ReplaySource: a folder in name order, a video file, frame by frame or in real time, the end, errors."""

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
    assert [f.t for f in frames] == pytest.approx([0.0, 1 / 30, 2 / 30])  # the folder's time, 30 fps
    assert source.ended and not source.lost and source.latest() is None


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
    source = open_camera(f"replay:{tmp_path / 'run'}", realtime=True, fps=10.0, clock=lambda: now[0])
    now[0] += 3.0  # the recording starts at the first call, not when the source was opened
    assert source.latest().seq == 0
    now[0] += 0.25  # frames 1 and 2 came and went: a slow reader skips to the newest
    frame = source.latest()
    assert frame.seq == 2 and int(frame.image[0, 0, 0]) == 20 and frame.t == pytest.approx(103.2)
    assert source.latest() is frame  # nothing new yet: the same frame again
    now[0] += 0.3  # frame 5, the last, came due at 103.5 s
    assert source.latest().seq == 5 and not source.ended
    now[0] += 0.1  # its period is over: the recording has ended, the last frame stays
    assert source.latest().seq == 5 and source.ended and not source.lost


def test_a_5_hz_reader_of_a_5_fps_folder_gets_every_frame_once(tmp_path, write_images):
    write_images(tmp_path / "run", [f"{i:02d}.png" for i in range(8)])
    now = [0.0]
    source = ReplaySource(tmp_path / "run", fps=5.0, realtime=True, clock=lambda: now[0])
    seqs = []
    while not source.ended:
        frame = source.latest()
        assert now[0] - frame.t < 0.2 + 1e-9 or source.ended
        seqs.append(frame.seq)
        now[0] += 0.2
    assert seqs[:8] == list(range(8))


@pytest.mark.parametrize(
    "uri,message", [("replay:/no/such/dir", "does not exist"), ("replay:", "needs a path")]
)
def test_replay_errors(uri, message):
    with pytest.raises(RacerError, match=message):
        open_camera(uri)


def test_empty_replay_directory(tmp_path):
    with pytest.raises(RacerError, match="no .* images"):
        open_camera(f"replay:{tmp_path}")
