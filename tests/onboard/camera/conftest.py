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
