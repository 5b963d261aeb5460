"""The D435 in the MuJoCo world: the scene rendered offscreen (EGL) from a robot pose, in grey.

:class:`SceneRenderer` has the interface of offline/world/render.py's MarkerRenderer that the software
in the loop's camera (offline/sil/camera.py SimCamera) uses: ``markers`` (the markers that exist for
the robot; the others are hidden) and ``render_grey(pose)``. The camera is placed from the pose it is
given (the true pose at the frame's 30 fps tick), not from the physics' body, which may have moved on
since: the optical centre ``camera_height_units`` above the pose's ground point, level, looking along
its yaw, as the fast renderer's camera, whose geometry (``marker_centres_camera``, ``pad_size_units``)
it shares. MuJoCo's cameras look along their -z axis with y up (OpenCV's look along +z with y down);
the robot's own geoms are not drawn. Multisampling is off (about 2.5 times faster, and the detector
refines corners on the edges itself).

The robot's own motion during a frame (offline/world/render.py Motion): the exposure is split into
up to MAX_SUB_RENDERS equal parts, the scene is rendered from the pose at the middle of each, each
render is smeared horizontally by the turn during its part (a box of that many pixels at the image
centre: a turn smears sideways, the forward motion far less at the distances markers are read) and
the renders are averaged. The rolling shutter then shifts each row sideways by the turn between the
centre row's time and its own (row y is exposed around (y / H - 0.5) * readout_s after the centre
row, as in the fast renderer). Light, glare, lens distortion and noise come afterwards, on the
rendered image (offline/world/imaging/formation.py, through the camera that reads it).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from offline.mujoco.scene import HIDDEN_GROUP, MARKER_GROUP, ROBOT_GROUP, TrackScene
from offline.world.render import DEFAULT_CAMERA_HEIGHT_UNITS, MarkerRenderer, Markers, Motion, camera_axes

MAX_SUB_RENDERS = 3  # renders of one frame under motion (each costs a whole render)
SUB_RENDER_SMEAR_PX = 4.0  # a further render for every this much smear (px), up to MAX_SUB_RENDERS


class SceneRenderer:
    """Renders a :class:`~offline.mujoco.scene.TrackScene`'s D435 from robot poses (x, y, yaw; track
    units, rad)."""

    def __init__(self, scene: TrackScene, *, camera_height_units: float = DEFAULT_CAMERA_HEIGHT_UNITS):
        mujoco = scene.mujoco
        self.scene = scene
        self.intrinsics = scene.intrinsics
        self.camera_height_units = float(camera_height_units)
        scene.model.vis.quality.offsamples = 0  # before the renderer makes its buffers
        self._renderer = mujoco.Renderer(scene.model, self.intrinsics.height, self.intrinsics.width)
        self._option = mujoco.MjvOption()
        self._option.geomgroup[ROBOT_GROUP] = 0
        self._option.geomgroup[HIDDEN_GROUP] = 0
        # The fast renderer's camera geometry, for the image formation's glare (and nothing drawn).
        self._geometry = MarkerRenderer(Markers.of_track(scene.track), self.intrinsics,
                                        camera_height_units=camera_height_units,
                                        unit_length_m=scene.unit_length_m)
        self.pad_size_units = self._geometry.pad_size_units
        self.marker_centres_camera = self._geometry.marker_centres_camera

    @property
    def markers(self) -> Markers:
        return self._geometry.markers

    @markers.setter
    def markers(self, markers: Markers) -> None:
        """Show only these markers (a subset of the track's, by id); hide the others."""
        shown = np.zeros(len(self.scene.plates), dtype=bool)
        shown[[self.scene.row_of_id[int(i)] for i in markers.ids]] = True
        self.scene.model.geom_group[self.scene.plates] = np.where(shown, MARKER_GROUP, HIDDEN_GROUP)[:, None]
        self._geometry.markers = markers

    def place_camera(self, pose) -> None:
        """Put the D435 at robot pose (x, y, yaw) track units, rad (module docstring)."""
        mujoco, scene = self.scene.mujoco, self.scene
        unit = scene.unit_length_m
        right, down, forward = camera_axes(pose)
        # MuJoCo camera axes as columns: x right, y up, z backward.
        rotation = np.column_stack([right, -down, -forward])
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rotation.reshape(-1))
        scene.model.cam_pos[scene.camera_id] = np.array([pose[0], pose[1], self.camera_height_units]) * unit
        scene.model.cam_quat[scene.camera_id] = quat
        mujoco.mj_camlight(scene.model, scene.data)

    def render_rgb(self, pose) -> np.ndarray:
        """The camera image (H, W, 3) RGB uint8 from robot pose (x, y, yaw)."""
        self.place_camera(pose)
        self._renderer.update_scene(self.scene.data, camera=self.scene.camera_id, scene_option=self._option)
        return self._renderer.render()

    def render_grey(self, pose, *, motion: Motion | None = None) -> np.ndarray:
        """The camera image (H, W) grey uint8 from robot pose (x, y, yaw) world units/rad, at the
        middle of the exposure when the robot moves (``motion``; module docstring)."""
        if motion is None or not motion.moves:
            return cv2.cvtColor(self.render_rgb(pose), cv2.COLOR_RGB2GRAY)
        fx, turn = self.intrinsics.fx, motion.w_rad_s
        edge = max(self.intrinsics.cx, self.intrinsics.width - self.intrinsics.cx) / fx
        smear_px = fx * abs(turn) * motion.exposure_s * (1.0 + edge * edge)  # the most of any column
        n = int(np.clip(math.ceil(smear_px / SUB_RENDER_SMEAR_PX), 1, MAX_SUB_RENDERS))
        box = max(round(fx * abs(turn) * motion.exposure_s / n), 1)
        grey = np.zeros((self.intrinsics.height, self.intrinsics.width), dtype=np.float32)
        for t in ((np.arange(n) + 0.5) / n - 0.5) * motion.exposure_s:
            part = cv2.cvtColor(self.render_rgb(motion.pose_at(pose, t)), cv2.COLOR_RGB2GRAY)
            grey += cv2.blur(part, (box, 1)).astype(np.float32)
        grey /= n
        if motion.readout_s > 0 and turn != 0:
            grey = self._skew_rows(grey, fx * turn * motion.readout_s)
        return (grey + 0.5).astype(np.uint8)

    def _skew_rows(self, grey: np.ndarray, shift_px: float) -> np.ndarray:
        """Row y shifted right by shift_px * (y / H - 0.5): the scene as each row saw it, later rows
        seeing a left turn's scene further right."""
        h, w = grey.shape
        rows = (np.arange(h, dtype=np.float32) / h - 0.5) * np.float32(shift_px)
        map_x = np.arange(w, dtype=np.float32)[None, :] - rows[:, None]
        map_y = np.broadcast_to(np.arange(h, dtype=np.float32)[:, None], (h, w))
        return cv2.remap(grey, map_x, np.ascontiguousarray(map_y), cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)

    def close(self) -> None:
        self._renderer.close()

