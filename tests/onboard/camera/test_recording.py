"""Recordings made through librealsense's software device and played back through its pipeline:
bit-identical images, the recording's time stamps in order, aligned depth, real-time pacing, and one
clear line for a file that is not a recording."""

from __future__ import annotations

import numpy as np
import pytest

from onboard.camera.frames import Frame
from onboard.camera.intrinsics import Intrinsics
from onboard.camera.playback import PlaybackSource
from onboard.camera.recording import CameraRecorder, RunRecording
from onboard.camera.uri import open_camera
from onboard.errors import ConfigError, RacerError


def read_all(source):
    frames = []
    while (frame := source.latest()) is not None:
        frames.append(frame)
    return frames


def test_playback_gives_back_every_image_bit_identical_with_its_time_stamp(
    tmp_path, make_recording, noise_frames
):
    images = noise_frames(40)
    intrinsics = make_recording(tmp_path / "run.db3", images, fps=30.0, t0=5.0)
    with open_camera(f"realsense:{tmp_path / 'run.db3'}") as source:
        frames = read_all(source)
        assert source.ended and not source.lost and source.latest() is None
    assert len(frames) == len(images)
    assert all(np.array_equal(f.image, image) for f, image in zip(frames, images, strict=True))
    assert [f.seq for f in frames] == list(range(40))
    assert [f.t for f in frames] == pytest.approx([5.0 + i / 30 for i in range(40)], abs=1e-6)
    assert all(f.depth_m is None for f in frames)
    # the stream's intrinsics round-trip through the file (stored as float32)
    assert np.allclose(source.intrinsics.camera_matrix, intrinsics.camera_matrix, atol=1e-4)
    assert np.allclose(source.intrinsics.dist_coeffs, intrinsics.dist_coeffs, atol=1e-6)


def test_recorded_depth_comes_aligned_with_the_colour_frame_of_its_time(
    tmp_path, make_recording, noise_frames
):
    images = noise_frames(12)
    depths = [np.full((48, 64), 0.5 + 0.25 * i, np.float32) for i in range(12)]
    depths[3][10:20, 5:15] = 0.0  # no measurement there
    pinhole = Intrinsics.pinhole(64, 48, 60.0, 60.0, 31.5, 23.5)
    make_recording(tmp_path / "depth.db3", images, fps=15.0, t0=5.0, depths=depths, intrinsics=pinhole)
    # colour only (the default): every frame
    colour = read_all(PlaybackSource(tmp_path / "depth.db3"))
    assert len(colour) == 12 and all(f.depth_m is None for f in colour)
    # with depth the SDK's syncer may drop frames at the start of a play (docs/perception.md): each
    # frame that comes is its own image with its own depth, in order
    frames = read_all(PlaybackSource(tmp_path / "depth.db3", depth=True))
    index = [round((f.t - 5.0) * 15.0) for f in frames]
    assert frames and index == sorted(set(index)) and index[-1] == 11
    for frame, i in zip(frames, index, strict=True):
        assert np.array_equal(frame.image, images[i])
        if frame.depth_m is not None:  # same intrinsics, no offset: each pixel keeps its depth, though
            measured = frame.depth_m > 0  # rs.align's rounding leaves a few pixels without any
            assert np.allclose(frame.depth_m[measured], depths[i][measured], atol=0.0005)
            assert measured.mean() > 0.9 * (depths[i] > 0).mean()
    assert sum(f.depth_m is not None for f in frames) >= len(frames) - 1  # only the first may lack it


def test_real_time_playback_gives_the_newest_due_frame_on_the_readers_clock(
    tmp_path, make_recording, noise_frames
):
    images = noise_frames(28)
    make_recording(tmp_path / "run.db3", images, fps=30.0, t0=1000.0)
    now = [50.0]
    source = PlaybackSource(tmp_path / "run.db3", realtime=True, clock=lambda: now[0])
    seen = []
    while not source.ended:
        frame = source.latest()
        seen.append((frame.seq, frame.t))
        assert np.array_equal(frame.image, images[frame.seq])
        if not source.ended:
            assert 0.0 <= now[0] - frame.t < 1 / 30 + 1e-9  # never older than one recording period
        now[0] += 0.2
    # a 5 Hz reader of a 30 fps recording: every sixth frame, stamped on the reader's clock from 50 s;
    # the last frame (27, due at 50.9 s) is still returned at 51.0 s, when the source has ended
    assert [s for s, _ in seen] == [0, 6, 12, 18, 24, 27]
    assert [t for _, t in seen] == pytest.approx([50.0, 50.2, 50.4, 50.6, 50.8, 50.9])
    assert source.latest().seq == 27 and not source.lost


@pytest.mark.parametrize("damage", ["truncated", "zeroed", "empty", "text"])
def test_a_damaged_recording_is_one_clear_line(tmp_path, make_recording, noise_frames, damage):
    path = tmp_path / "run.db3"
    make_recording(path, noise_frames(20))
    data = path.read_bytes()
    broken = {
        "truncated": data[: len(data) // 2],
        "zeroed": data[:100] + bytes(len(data) - 100),
        "empty": b"",
        "text": b"not a recording\n",
    }[damage]
    path.write_bytes(broken)
    with pytest.raises(RacerError) as caught:
        PlaybackSource(path)
    message = str(caught.value)
    assert message.startswith(f"cannot play {path}: ") and "\n" not in message


def test_playback_errors_before_the_sdk_opens_anything(tmp_path):
    with pytest.raises(RacerError, match="does not exist"):
        open_camera(f"realsense:{tmp_path / 'none.db3'}")
    (tmp_path / "clip.mp4").write_bytes(b"")
    with pytest.raises(RacerError, match=r"\.db3 or \.bag"):
        open_camera(f"realsense:{tmp_path / 'clip.mp4'}")


def test_recordings_are_db3_files_of_one_size(tmp_path, rs, noise_frames):
    intrinsics = Intrinsics.pinhole(64, 48, 50, 50, 32, 24)
    with pytest.raises(ConfigError, match=r"\.db3"):
        CameraRecorder(tmp_path / "run.bag", intrinsics, fps=30)
    with pytest.raises(ConfigError, match="no such directory"):
        CameraRecorder(tmp_path / "no" / "run.db3", intrinsics, fps=30)
    with CameraRecorder(tmp_path / "run.db3", intrinsics, fps=30) as recorder:
        with pytest.raises(RacerError, match="frame 0 is"):
            recorder.write(np.zeros((480, 640, 3), np.uint8), 0.0)


def test_a_runs_recording_keeps_each_new_frame_of_the_calibrated_size(tmp_path, rs, noise_frames):
    images = noise_frames(5)
    recording = RunRecording(tmp_path / "run.db3", Intrinsics.pinhole(64, 48, 50, 50, 32, 24), rate_hz=5.0)
    recording.write(None)
    recording.write(Frame(images[0], 10.0, 3))
    recording.write(Frame(images[0], 10.0, 3))  # the same frame in the next cycle: kept once
    recording.write(Frame(np.zeros((96, 128, 3), np.uint8), 10.2, 4))  # another size: left out
    recording.write(Frame(images[1], 10.4, 5))
    recording.close()
    frames = read_all(PlaybackSource(tmp_path / "run.db3"))
    assert [f.t for f in frames] == pytest.approx([10.0, 10.4])
    assert np.array_equal(frames[1].image, images[1])
