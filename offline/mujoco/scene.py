"""A track, the Kobuki and the D435 as one MuJoCo model (MJCF written here, compiled in memory).

Units are metres (a track unit is ``unit_length_m``), the world's axes the track's (x, y on the
floor, z up). What the model holds:

- the markers: each one's bit pattern (cv2.aruco.generateImageMarker, as offline/world/render.py
  draws them) on a white pad at its true size, centre height and facing yaw, as a thin textured plate
  in front of a grey backing board (the board hides the plate's back, on which the texture would
  read mirrored), on a thin post behind it. MuJoCo projects a box's 2-D texture along the box's local
  z axis, so each plate's z axis is the marker's normal (toward the viewer) and its y axis up. The
  markers are visual only (no contacts): the crash rule is the project's (offline/world/rules.py);
- the Kobuki: a free body with two hinge wheels (the wheelbase and the wheel radius of
  kobuki/kinematics.py) under velocity actuators whose torque is limited, and two casters that take
  contact priority, so that their zero friction wins over the floor's (MuJoCo otherwise combines the
  larger); its frame's origin is the ground point below the centre between the wheels;
- the D435: a world camera with the session's intrinsics (``sensorsize``, ``focalpixel``,
  ``principalpixel``; the fast renderer's near clip), placed for each frame by
  offline/mujoco/camera.py;
- a room: a grey floor and four light walls around the track (the fast renderer's floor and wall).

Visual groups: the markers are drawn in MARKER_GROUP, hidden markers move to HIDDEN_GROUP and the
robot's geoms are in ROBOT_GROUP (the camera sits inside the robot, which it never sees).
"""

from __future__ import annotations

import os

import cv2
import numpy as np

from kobuki.kinematics import WHEEL_RADIUS_M, WHEELBASE_M
from offline.world.render import NEAR_PLANE_UNITS, PAD_SIZE_UNITS
from onboard import contract as C
from onboard.camera.intrinsics import Intrinsics
from onboard.errors import ConfigError
from onboard.perception.detect import aruco_dictionary

TIMESTEP_S = 0.002
MARKER_GROUP, ROBOT_GROUP, HIDDEN_GROUP = 1, 3, 4
PLATE_THICKNESS_M = 0.001  # the printed plate, in front of its board
BOARD_THICKNESS_M = 0.004
POST_RADIUS_M = 0.008
CELL_PX = 24  # texture pixels per bit cell
# The Kobuki with the Turtlebot2's structure, laptop and camera (estimate: the base is 2.35 kg, the
# rest a few kg). The wheels' torque limit is an estimate: far above what kobuki_core's accelerations
# take (0.5 m/s^2 is about 0.05 N m per wheel), below what would spin a wheel on the floor (at 1 N m a
# step from rest to 0.3 m/s spins them and turns the body by 3 degrees).
BODY_MASS_KG = 6.0
BODY_RADIUS_M = 0.175
WHEEL_TORQUE_LIMIT_NM = 0.5
WHEEL_GAIN_NM_S = 5.0  # velocity actuator gain: torque per rad/s of wheel speed error
CASTER_RADIUS_M = 0.012
CASTER_OFFSET_M = 0.12  # front and back of the wheel axle
ROOM_MARGIN_M = 20.0  # the room's walls beyond the farthest marker


def import_mujoco():
    """The mujoco module, rendering headless through EGL unless MUJOCO_GL says otherwise (it must be
    set before the import); a ConfigError naming the extra when MuJoCo is not installed."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco
    except ImportError:
        raise ConfigError("the MuJoCo world needs MuJoCo: pip install 'aruco-racer[mujoco]'") from None
    return mujoco


def pad_texture(dictionary, marker_id: int) -> np.ndarray:
    """Marker ``marker_id``'s bit pattern with its black border on the white pad, BGR uint8, as printed."""
    cells = dictionary.markerSize + 2
    side = cells * CELL_PX
    margin = round(side * (PAD_SIZE_UNITS / C.MARKER_SIZE_UNITS - 1.0) / 2.0)
    pad = np.full((side + 2 * margin, side + 2 * margin), 255, dtype=np.uint8)
    pad[margin : margin + side, margin : margin + side] = cv2.aruco.generateImageMarker(
        dictionary, int(marker_id), side, borderBits=1
    )
    return cv2.cvtColor(pad, cv2.COLOR_GRAY2BGR)


def _numbers(*values: float) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def camera_principal_offset(intrinsics: Intrinsics) -> tuple[float, float]:
    """MuJoCo's ``principalpixel``: the principal point's offset from the image centre ((W - 1) / 2,
    (H - 1) / 2 in OpenCV's pixel coordinates), x to the right and y up (MuJoCo's camera axes)."""
    return (-(intrinsics.cx - (intrinsics.width - 1) / 2.0),
            -(intrinsics.cy - (intrinsics.height - 1) / 2.0))


def _camera_xml(intrinsics: Intrinsics) -> str:
    w, h = intrinsics.width, intrinsics.height
    return (f'<camera name="d435" mode="fixed" sensorsize="{w} {h}" resolution="{w} {h}" '
            f'focalpixel="{_numbers(intrinsics.fx, intrinsics.fy)}" '
            f'principalpixel="{_numbers(*camera_principal_offset(intrinsics))}"/>')


def _marker_xml(row: int, xy_m, yaw: float, height_m: float, pad_m: float) -> str:
    """One marker's plate, board and post; the plate's front face is the marker's centre plane."""
    normal = np.array([np.cos(yaw), np.sin(yaw)])
    right = np.array([-np.sin(yaw), np.cos(yaw)])  # the viewer's right, seen from the front
    axes = f'xyaxes="{_numbers(right[0], right[1], 0, 0, 0, 1)}"'
    plate = np.asarray(xy_m) - normal * PLATE_THICKNESS_M / 2
    board = np.asarray(xy_m) - normal * (PLATE_THICKNESS_M + BOARD_THICKNESS_M / 2)
    post = np.asarray(xy_m) - normal * (PLATE_THICKNESS_M + BOARD_THICKNESS_M + POST_RADIUS_M)
    post_top = height_m - pad_m / 2
    # A pad that reaches the floor stands on it; a post too short to see is a sliver under the board.
    post_half = max(post_top / 2, POST_RADIUS_M / 4)
    visual = f'contype="0" conaffinity="0" group="{MARKER_GROUP}"'
    return (
        f'<geom name="plate{row}" type="box" material="marker{row}" {visual} {axes} '
        f'size="{_numbers(pad_m / 2, pad_m / 2, PLATE_THICKNESS_M / 2)}" '
        f'pos="{_numbers(plate[0], plate[1], height_m)}"/>\n'
        f'<geom name="board{row}" type="box" material="board" {visual} {axes} '
        f'size="{_numbers(pad_m / 2, pad_m / 2, BOARD_THICKNESS_M / 2)}" '
        f'pos="{_numbers(board[0], board[1], height_m)}"/>\n'
        f'<geom name="post{row}" type="cylinder" material="board" {visual} '
        f'size="{_numbers(POST_RADIUS_M, post_half)}" pos="{_numbers(post[0], post[1], post_half)}"/>'
    )


def _robot_xml() -> str:
    """The Kobuki: body, two driven wheels, two frictionless casters (see the module docstring)."""
    half = WHEELBASE_M / 2
    robot = f'contype="1" conaffinity="1" group="{ROBOT_GROUP}"'
    wheels = "".join(
        f'<body name="{side}_wheel" pos="0 {y:.6g} {WHEEL_RADIUS_M:.6g}">'
        f'<joint name="{side}_wheel" type="hinge" axis="0 1 0"/>'
        f'<geom type="cylinder" size="{WHEEL_RADIUS_M:.6g} 0.01" zaxis="0 1 0" mass="0.15" '
        f'friction="1.0 0.005 0.0001" {robot}/></body>'
        for side, y in (("left", half), ("right", -half))
    )
    casters = "".join(
        f'<geom type="sphere" size="{CASTER_RADIUS_M}" pos="{x:.6g} 0 {CASTER_RADIUS_M}" mass="0.02" '
        f'priority="1" condim="1" friction="0 0 0" {robot}/>'
        for x in (CASTER_OFFSET_M, -CASTER_OFFSET_M)
    )
    body_height = 0.09
    return (
        f'<body name="kobuki"><freejoint name="base"/>'
        f'<geom type="cylinder" size="{BODY_RADIUS_M} {body_height / 2}" '
        f'pos="0 0 {WHEEL_RADIUS_M + body_height / 2 - 0.01:.6g}" mass="{BODY_MASS_KG}" rgba=".2 .2 .2 1" '
        f'contype="0" conaffinity="0" group="{ROBOT_GROUP}"/>{wheels}{casters}</body>'
    )


def _room_xml(half_m: float) -> str:
    """The floor and four walls of a square room, each drawn as one quad (an infinite plane is drawn
    as a fine grid of them, and a skybox costs more than all the markers; a plane's third size is
    its grid's spacing)."""
    size = f'size="{_numbers(half_m, half_m, half_m)}"'
    walls = "".join(
        f'<geom type="plane" {size} pos="{_numbers(half_m * x, half_m * y, 0)}" '
        f'zaxis="{_numbers(-x, -y, 0)}" material="wall" contype="0" conaffinity="0" group="0"/>'
        for x, y in ((1, 0), (-1, 0), (0, 1), (0, -1))
    )
    return f'<geom name="floor" type="plane" {size} material="floor" group="0"/>{walls}'


def _actuators_xml() -> str:
    limit = _numbers(-WHEEL_TORQUE_LIMIT_NM, WHEEL_TORQUE_LIMIT_NM)
    return "".join(
        f'<velocity name="{side}_wheel" joint="{side}_wheel" kv="{WHEEL_GAIN_NM_S}" '
        f'forcelimited="true" forcerange="{limit}"/>'
        for side in ("left", "right")
    )


class TrackScene:
    """The compiled model of a track (an offline.world.track.Track) and its MjData.

    ``row_of_id`` maps a marker id to its row in the track's marker arrays (and its geoms' names);
    ``plates`` are the plate, board and post geom ids of each row, (M, 3).
    """

    def __init__(self, track, intrinsics: Intrinsics, *, unit_length_m: float = C.UNIT_LENGTH_M,
                 dictionary: str = "DICT_4X4_1000"):
        mujoco = import_mujoco()
        self.mujoco = mujoco
        self.track = track
        self.intrinsics = intrinsics
        self.unit_length_m = float(unit_length_m)
        xml, assets = self._mjcf(aruco_dictionary(dictionary))
        self.model = mujoco.MjModel.from_xml_string(xml, assets)
        self.data = mujoco.MjData(self.model)
        ids = np.asarray(track.marker_ids).reshape(-1)
        self.row_of_id = {int(marker_id): row for row, marker_id in enumerate(ids)}
        self.plates = np.array([
            [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f"{kind}{row}")
             for kind in ("plate", "board", "post")]
            for row in range(len(ids))
        ], dtype=np.int64).reshape(len(ids), 3)
        self.camera_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, "d435")
        mujoco.mj_forward(self.model, self.data)

    def _mjcf(self, dictionary) -> tuple[str, dict[str, bytes]]:
        """The model's XML and its textures (PNG bytes by file name)."""
        unit = self.unit_length_m
        track = self.track
        pad_m = PAD_SIZE_UNITS * unit
        assets, materials, markers = {}, [], []
        for row, marker_id in enumerate(np.asarray(track.marker_ids).reshape(-1)):
            assets[f"marker{row}.png"] = cv2.imencode(".png", pad_texture(dictionary, marker_id))[1].tobytes()
            materials.append(f'<texture name="marker{row}" type="2d" file="marker{row}.png"/>'
                             f'<material name="marker{row}" texture="marker{row}" specular="0"/>')
            xy = np.asarray(track.marker_xy[row], dtype=np.float64) * unit
            markers.append(_marker_xml(row, xy, float(track.marker_normal_yaw[row]),
                                       float(track.marker_height[row]) * unit, pad_m))
        w, h = self.intrinsics.width, self.intrinsics.height
        room = float(np.abs(np.asarray(track.marker_xy)).max()) * unit + ROOM_MARGIN_M
        # The clip planes are in units of the model's extent: an extent of 1 makes them metres.
        xml = f"""<mujoco model="racer track {track.spec}">
  <option timestep="{TIMESTEP_S}" integrator="implicitfast"/>
  <visual>
    <global offwidth="{w}" offheight="{h}"/>
    <quality offsamples="0" shadowsize="0"/>
    <headlight ambient="0.6 0.6 0.6" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
    <map znear="{NEAR_PLANE_UNITS * unit:.6g}" zfar="{4 * room:.6g}"/>
  </visual>
  <statistic extent="1" center="0 0 0"/>
  <asset>
    <material name="board" rgba="0.35 0.35 0.35 1" specular="0"/>
    <material name="floor" rgba="0.75 0.75 0.75 1" specular="0"/>
    <material name="wall" rgba="0.62 0.62 0.62 1" specular="0"/>
    {"".join(materials)}
  </asset>
  <worldbody>
    {_room_xml(room)}
    {_camera_xml(self.intrinsics)}
    {chr(10).join(markers)}
    {_robot_xml()}
  </worldbody>
  <actuator>{_actuators_xml()}</actuator>
</mujoco>"""
        return xml, assets
