"""Blur kernels of the synthetic camera (offline/world/render.py): a line of whole pixels for a
uniform frame blur, and the sub-pixel smear of a marker moving during the exposure."""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np


def line_kernel(length_px: float, angle_deg: float) -> np.ndarray:
    """A normalised linear motion-blur kernel of ``length_px`` pixels at ``angle_deg``."""
    size = int(math.ceil(length_px)) | 1
    kernel = np.zeros((size, size), dtype=np.float32)
    c = size // 2
    dx, dy = math.cos(math.radians(angle_deg)), -math.sin(math.radians(angle_deg))
    half = (length_px - 1) / 2.0
    p0 = (round(c - dx * half), round(c - dy * half))
    p1 = (round(c + dx * half), round(c + dy * half))
    cv2.line(kernel, p0, p1, 1.0, thickness=1)
    return kernel / kernel.sum()


@lru_cache(maxsize=4096)
def smear_kernel(dx_px: float, dy_px: float) -> np.ndarray:
    """A normalised kernel averaging along the segment from -(dx, dy) / 2 to (dx, dy) / 2 px.

    Points every quarter pixel along the segment are spread bilinearly over their four neighbours, so
    the smear has its true sub-pixel length; the kernel is point-symmetric about its centre, so
    OpenCV's correlation (filter2D) is the convolution.
    """
    length = math.hypot(dx_px, dy_px)
    half_x, half_y = (int(math.ceil(0.5 * abs(d))) + 1 for d in (dx_px, dy_px))
    kernel = np.zeros((2 * half_y + 1, 2 * half_x + 1), dtype=np.float32)
    t = np.linspace(-0.5, 0.5, max(2, int(math.ceil(4 * length)) + 1))
    x, y = half_x + t * dx_px, half_y + t * dy_px
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    for ox, oy, weight in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy),
                           (1, 1, fx * fy)):
        np.add.at(kernel, (y0 + oy, x0 + ox), weight)
    kernel /= kernel.sum()
    kernel.setflags(write=False)  # shared by the cache
    return kernel
