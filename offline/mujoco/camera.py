"""The D435 in the MuJoCo world: the scene rendered offscreen (EGL) from a robot pose, in grey.

:class:`SceneRenderer` has the interface of offline/world/render.py's MarkerRenderer that the software
in the loop's camera (offline/sil/camera.py SimCamera) uses: ``markers`` (the markers that exist for
the robot; the others are hidden) and ``render_grey(pose)``. The camera is placed from the pose it is
given (the true pose at the frame's 30 fps tick), not from the physics' body, which may have moved on
since: the optical centre ``camera_height_units`` above the pose's ground point, level, looking along
its yaw, as the fast renderer's camera. MuJoCo's cameras look along their -z axis with y up (OpenCV's
look along +z with y down); the robot's own geoms are not drawn. Multisampling is off (about 2.5 times
faster, and the detector refines corners on the edges itself); lens distortion, blur, noise and the
other conditions are applied afterwards, on the rendered image, by the camera that reads it.
"""

from __future__ import annotations

import cv2
import numpy as np

from offline.mujoco.scene import HIDDEN_GROUP, MARKER_GROUP, ROBOT_GROUP, TrackScene
from offline.world.render import DEFAULT_CAMERA_HEIGHT_UNITS, Markers, camera_axes
from onboard.errors import ConfigError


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
        self._markers = Markers.of_track(scene.track)

    @property
    def markers(self) -> Markers:
        return self._markers

    @markers.setter
    def markers(self, markers: Markers) -> None:
        """Show only these markers (a subset of the track's, by id); hide the others."""
        shown = np.zeros(len(self.scene.plates), dtype=bool)
        shown[[self.scene.row_of_id[int(i)] for i in markers.ids]] = True
        self.scene.model.geom_group[self.scene.plates] = np.where(shown, MARKER_GROUP, HIDDEN_GROUP)[:, None]
        self._markers = markers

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

    def render_grey(self, pose, **effects) -> np.ndarray:
        """The camera image (H, W) grey uint8 from robot pose (x, y, yaw) world units/rad."""
        if effects:
            raise ConfigError(f"the MuJoCo camera draws no render effects ({', '.join(effects)}): "
                              "conditions apply to its images afterwards")
        return cv2.cvtColor(self.render_rgb(pose), cv2.COLOR_RGB2GRAY)

    def close(self) -> None:
        self._renderer.close()
