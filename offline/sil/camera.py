"""The software in the loop's camera: frames rendered from the world's true pose at 30 fps ticks."""

from __future__ import annotations

import math

import numpy as np

from offline.sil.world import CAMERA_FPS, World
from onboard.camera.frames import Frame, FrameSource
from onboard.camera.intrinsics import D435_640X480, Intrinsics

# The sim camera's intrinsics by camera preset name: the robot's D435 colour stream, or the stock 60 degree
# Gazebo camera the paper trained with (the simulator's "paper" preset), to compare SIL with
# `racer evaluate --camera`.
_PAPER_FOCAL_PX = 320 / math.tan(math.radians(30))  # 60 degrees over 640 px
CAMERA_INTRINSICS = {
    "d435": D435_640X480,
    "paper": Intrinsics.pinhole(640, 480, fx=_PAPER_FOCAL_PX, fy=_PAPER_FOCAL_PX, cx=320, cy=240),
}


class SimCamera(FrameSource):
    """The ``sim`` camera: the frame of the newest 30 fps tick at or before the virtual now.

    Frames are rendered lazily, only when read, by offline/world/render.py from the true pose the world
    recorded at that tick, with the markers that exist for the robot then (World.window); their
    timestamps are the tick times on the virtual clock. Under non-ideal ``conditions`` (one episode's
    ConditionSample) each frame is formed by offline/world/imaging/formation.py: smeared and skewed by
    the robot's motion, exposed, noised (seeded by ``seed`` and the tick) and distorted by the lens.
    Faults for the drills: ``covered`` (a hand over the lens: a dark frame without markers) and
    ``frozen`` (the source keeps handing out the last frame it had, with its old timestamp, as a hung
    camera driver does). A frame's BGR image is its grey render seen as three channels of one plane (a
    read-only view, no copy), which the detector reads without a colour conversion. ``renderer`` draws
    the frames: by default offline/world/render.py's MarkerRenderer of the track, or anything with its
    interface (the MuJoCo world's offline/mujoco/camera.py SceneRenderer).
    """

    def __init__(self, world: World, intrinsics: Intrinsics, *, conditions=None, seed: int = 0,
                 renderer=None, **effects):
        from offline.world.imaging.formation import ImageFormation
        from offline.world.render import MarkerRenderer, Markers

        self.world = world
        self.intrinsics = intrinsics
        self.effects = effects  # keyword arguments of MarkerRenderer.render (blur, noise, ...)
        # The episode's conditions (a ConditionSample; None = ideal: the renderer's frames as they are).
        self.formation = None
        if conditions is not None and not conditions.is_ideal:
            self.formation = ImageFormation(conditions, intrinsics, seed=seed)
            intrinsics = self.formation.render_intrinsics
        self._all = Markers.of_track(world.track)
        self._renderer = MarkerRenderer(self._all, intrinsics) if renderer is None else renderer
        self._window: np.ndarray | None = None
        self.covered = False
        self.frozen = False
        self._frame: Frame | None = None

    def latest(self) -> Frame | None:
        tick = self.world.camera_tick
        if self.frozen or (self._frame is not None and self._frame.seq == tick):
            return self._frame
        if self.covered:
            grey = np.full((self.intrinsics.height, self.intrinsics.width), 20, dtype=np.uint8)
        else:
            self._use_window(self.world.window())
            grey = self._render(tick)
        # Stamped at capture, as the D435 stamps its frames: the latency before the tick.
        captured = tick / CAMERA_FPS - self.world.latency_s
        self._frame = Frame(np.broadcast_to(grey[:, :, None], (*grey.shape, 3)), captured, tick)
        return self._frame

    def _render(self, tick: int) -> np.ndarray:
        """The tick's frame: the renderer's, or formed under the conditions with the robot's motion.

        The tick pose is the middle of the exposure (the world's latency before the tick), the robot's
        (v, w) the base's then."""
        pose = self.world.tick_pose
        if self.formation is None:
            return self._renderer.render_grey(pose, **self.effects)
        v_m_s, w_rad_s = self.world.tick_velocity
        grey = self._renderer.render_grey(
            pose, motion=self.formation.motion(v_m_s / self.world.unit_length_m, w_rad_s), **self.effects
        )
        return self.formation.expose(grey, self._renderer, pose, tick)

    def _use_window(self, window: np.ndarray) -> None:
        """Render only the markers that exist for the robot (rows of the track's marker arrays)."""
        if self._window is None or not np.array_equal(window, self._window):
            from offline.world.render import Markers

            m = self._all
            subset = Markers(m.ids[window], m.xy[window], m.normal_yaw[window], m.height[window])
            self._renderer.markers = subset
            self._window = window

    @property
    def lost(self) -> bool:
        """Never: the sim camera always has a frame (the drills fake faults with covered and frozen)."""
        return False
