"""Camera frames and intrinsics: one small interface for every source.

- ``intrinsics``: :class:`Intrinsics` (pinhole model, pixels), the ``D435_640X480`` preset, and the
  calibration file (``load_calibration``, ``save_calibration``).
- ``frames``: :class:`Frame` (BGR image, capture time on the monotonic clock, sequence number), the
  :class:`FrameSource` interface (``latest()`` without blocking, ``lost``, ``intrinsics``, ``close()``),
  and :class:`CaptureThread`, which reads a live device in a thread and keeps only the newest frame.
- ``replay``: :class:`ReplaySource`, a folder of images in name order or a video file.
- ``v4l2``: :class:`V4L2Source`, a UVC camera through OpenCV's V4L2 backend (``v4l2:auto`` finds the
  D435's colour node).
- ``realsense``: :class:`RealSenseSource`, the RealSense SDK (pyrealsense2, optional, imported lazily).
- ``uri``: ``open_camera(uri, **options)``, the camera URI that names a source everywhere.
"""
