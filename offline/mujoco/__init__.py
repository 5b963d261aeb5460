"""The MuJoCo world of the software in the loop (`racer sil --world mujoco`): an independent check that
the fast world (offline/world/render.py and the emulator's exact arcs) is not flattering.

- :mod:`~offline.mujoco.scene`: the track's markers as textured pads on posts, the Kobuki and the D435
  as one MJCF model (:class:`TrackScene`);
- :mod:`~offline.mujoco.motion`: :class:`PhysicsMotion`, the Kobuki emulator's motion taken from the
  physics (wheels driven by the commanded speeds, the body's pose the robot's true pose);
- :mod:`~offline.mujoco.camera`: :class:`SceneRenderer`, the D435 rendered offscreen (EGL).

MuJoCo comes with the ``mujoco`` extra (``pip install 'aruco-racer[mujoco]'``).
"""


def mujoco_world(track, intrinsics, unit_length_m: float):
    """A track's MuJoCo world for one run: the emulator's motion (PhysicsMotion) and the camera's
    renderer (SceneRenderer), sharing one model and its data."""
    from offline.mujoco.camera import SceneRenderer
    from offline.mujoco.motion import PhysicsMotion
    from offline.mujoco.scene import TrackScene

    scene = TrackScene(track, intrinsics, unit_length_m=unit_length_m)
    return PhysicsMotion(scene), SceneRenderer(scene)
