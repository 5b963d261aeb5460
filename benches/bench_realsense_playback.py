"""RealSense playback as fast as possible: 640x480 colour frames through librealsense's pipeline.

Records N noise frames (nothing compresses them) through the software device, then reads them back
frame by frame with PlaybackSource and prints frames/s (goal: >= 200, docs/perception.md).
Run: .venv/bin/python benches/bench_realsense_playback.py [N]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from onboard.camera.intrinsics import D435_640X480
from onboard.camera.playback import PlaybackSource
from onboard.camera.recording import CameraRecorder


def main(frames: int = 300) -> None:
    images = [np.random.default_rng(i).integers(0, 256, (480, 640, 3), dtype=np.uint8) for i in range(8)]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bench.db3"
        start = time.perf_counter()
        with CameraRecorder(path, D435_640X480, fps=30.0) as recorder:
            for i in range(frames):
                recorder.write(images[i % len(images)], i / 30.0)
        record_s = time.perf_counter() - start
        for trial in range(3):
            source = PlaybackSource(path)
            start = time.perf_counter()
            count = 0
            while source.latest() is not None:
                count += 1
            elapsed = time.perf_counter() - start
            print(f"trial {trial}: {count} frames in {elapsed:.2f} s: {count / elapsed:.0f} frames/s")
        print(f"recording {frames} frames, file closed: {record_s:.2f} s ({frames / record_s:.0f} frames/s)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 300)
