"""CaptureThread: the newest frame, a lost device reopened, a start-up failure raised."""

from __future__ import annotations

import time

import cv2
import pytest

from onboard.camera.frames import CaptureThread
from onboard.errors import RacerError


def wait_for(condition, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "condition not reached"
        time.sleep(0.01)


def test_capture_thread_keeps_the_newest_frame_and_reopens_a_lost_device(tmp_path, write_video):
    # A real cv2.VideoCapture on a video file stands in for the camera: when the file ends, reads fail
    # like an unplugged camera; while the file is gone, opening fails like an absent device.
    video = tmp_path / "camera.avi"
    write_video(video, 30)
    opens = []

    def open_device():
        if not video.exists():
            raise RacerError("device absent")
        capture = cv2.VideoCapture(str(video))
        opens.append(capture)
        return capture

    source = CaptureThread(open_device, stale_after_s=0.3, reopen_interval_s=0.05, max_failed_reads=2)
    try:
        # Played to the end (frames 0..29), released, opened again, and frames kept counting.
        wait_for(lambda: source.reopen_count >= 1 and source.latest().seq >= 30)
        video.rename(tmp_path / "unplugged.avi")
        wait_for(lambda: source.lost)
        assert "absent" in (source.last_error or "") or "failed reads" in (source.last_error or "")
        seq_while_lost = source.latest().seq
        (tmp_path / "unplugged.avi").rename(video)
        wait_for(lambda: not source.lost and source.latest().seq > seq_while_lost)
        assert len(opens) >= 3
    finally:
        source.close()
    assert not source._thread.is_alive()


def test_capture_thread_start_up_failure_raises():
    def absent():
        raise RacerError("no camera device /dev/video9")

    with pytest.raises(RacerError, match="video9"):
        CaptureThread(absent)
