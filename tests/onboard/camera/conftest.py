"""Recorded frames for the camera tests: folders of images and short video files."""

from __future__ import annotations

import cv2
import numpy as np
import pytest


@pytest.fixture
def write_images():
    """write_images(folder, names): 8x8 images of grey value 0, 10, 20, ... in the order of names."""

    def write(folder, names):
        folder.mkdir(exist_ok=True)
        for value, name in enumerate(names):
            cv2.imwrite(str(folder / name), np.full((8, 8, 3), 10 * value, np.uint8))

    return write


@pytest.fixture
def write_video():
    """write_video(path, frames): an MJPG video of 32x24 frames that grow brighter frame by frame."""

    def write(path, frames: int):
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), 10.0, (32, 24))
        for value in range(frames):
            writer.write(np.full((24, 32, 3), (20 * value) % 250, np.uint8))
        writer.release()

    return write


@pytest.fixture
def rs():
    """pyrealsense2 (the realsense extra, part of dev), loaded as the sources load it."""
    from onboard.camera.realsense import SdkMissing, import_pyrealsense2

    try:
        return import_pyrealsense2()
    except SdkMissing as exc:
        pytest.skip(str(exc))


@pytest.fixture
def noise_frames():
    """noise_frames(n, width=64, height=48, seed=0): n random BGR images (nothing compresses them)."""

    def make(n: int, width: int = 64, height: int = 48, seed: int = 0):
        rng = np.random.default_rng(seed)
        return [rng.integers(0, 256, (height, width, 3), dtype=np.uint8) for _ in range(n)]

    return make


@pytest.fixture
def make_recording(rs):
    """make_recording(path, images, fps=30, t0=5.0, depths=None, intrinsics=None): a .db3 recording made
    through the software device, frame i stamped t0 + i / fps s; returns its intrinsics (default: a
    pinhole with distortion)."""
    from onboard.camera.intrinsics import Intrinsics
    from onboard.camera.recording import CameraRecorder

    def make(path, images, *, fps=30.0, t0=5.0, depths=None, intrinsics=None):
        height, width = images[0].shape[:2]
        k = np.array([[0.9 * width, 0, width / 2 - 0.5], [0, 0.9 * width, height / 2 + 0.25], [0, 0, 1]])
        intrinsics = intrinsics or Intrinsics(width, height, k, np.array([0.1, -0.05, 0.001, -0.002, 0.01]))
        with CameraRecorder(path, intrinsics, fps=fps, depth=depths is not None) as recorder:
            for i, image in enumerate(images):
                recorder.write(image, t0 + i / fps, None if depths is None else depths[i])
        return intrinsics

    return make
