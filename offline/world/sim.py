"""The batched simulator: N unicycle robots on N tracks, a camera model, the paper's rules, in numpy.

One ``step`` moves every robot, finds what each camera sees, builds the observation and the reward
with the robot's own functions (onboard/perception/state.py), decides termination and resets finished robots -
with array operations over the whole batch, never a Python loop over robots.

Robot: a unicycle at CONTROL_RATE_HZ with constant forward speed LINEAR_SPEED_UNITS_S (0.1 units per
step); the pose is the camera's optical centre on the ground, the camera looks along the yaw.

Camera (CameraModel): a marker is detected when all of these hold -
  - its depth z (distance along the optical axis) is within [min_range, max_range];
  - both ends of its printed square lie inside the horizontal field of view;
  - its projected width is at least min_width_px pixels (foreshortening included);
  - its face turns toward the camera by at most max_facing_deg (angle between the marker's normal and
    the line to the camera);
  - no nearer marker hides it: each marker covers an interval of horizontal and of vertical image
    slope (its two ends; its bottom and top edges seen from the camera height); a marker whose image
    rectangle overlaps that of a nearer marker in front of the camera is hidden. Only markers at most
    OCCLUDER_SPAN places apart in track order (3 to 4 pairs) are tested against each other: cheap,
    and on this layout the markers that line up are those of the same side two pairs apart.
Then, optionally: Gaussian noise on x and z with a standard deviation proportional to the distance,
dropout of single detections, and a latency of whole steps (the policy sees older detections; the
crash check uses the true pose). Every random draw comes from the simulator's seeded generator.

Each robot only sees the stretch of its track from WORLD_BEHIND units behind to max_range +
WORLD_AHEAD units ahead of it along the centre line (like the paper's Gazebo runs, which loaded only
the current and the next segment): it keeps the visibility test cheap, and on a closed track (the
ovals) the lap's last pairs and the finish marker, which lie over the start, appear only at the end.
A robot more than WORLD_AHEAD units off the centre line may miss markers a real camera would see; it
is lost long before that matters.

Rules (the paper): reward 10 cos(6 theta) clipped at 0 toward the marker pair's midpoint; terminated
when the finish marker is detected (finished), when the true distance from the robot to any marker is
<= CRASH_DISTANCE_UNITS (crashed), or after PAIR_WATCHDOG_STEPS consecutive steps without a pair
(lost); truncated after max_steps.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from offline.world.track import (
    CENTERLINE_STEP,
    START_OFFSETS,
    TWO_SEGMENT_SPECS,
    Track,
    TrackSpecError,
    apply_track_noise,
    build_track,
)
from onboard import contract as C
from onboard.errors import ConfigError
from onboard.perception.state import build_state, find_pair, finish_seen, reward

STEP_S = 1.0 / C.CONTROL_RATE_HZ
STEP_UNITS = C.LINEAR_SPEED_UNITS_S * STEP_S  # 0.1 units per step
WORLD_BEHIND = 1.0  # units of track behind the robot that exist for it (none behind it is seen or hit)
WORLD_AHEAD = 1.5  # units of track beyond the camera's max range that exist for it
OCCLUDER_SPAN = 7  # occluders are tested among the markers at most this many places away in track order


@dataclass(frozen=True)
class CameraModel:
    """The simulated camera. Distances in track units, angles in degrees."""

    hfov_deg: float = 60.0  # horizontal field of view
    image_width_px: int = 640
    image_height_px: int = 480
    min_range: float = 0.05  # depth clip planes (the original's Gazebo camera: 0.05 to 8)
    max_range: float = 8.0
    min_width_px: float = 6.0  # narrowest detectable marker (OpenCV's default minimum perimeter ~ 4.8 px)
    max_facing_deg: float = 70.0  # ArUco fails on markers seen more obliquely than this
    height: float = 0.3  # optical centre above the ground; between the low and the high markers
    noise_per_unit: float = 0.0  # std of the x and z noise per unit of distance to the marker
    dropout: float = 0.0  # probability that a detectable marker is missed in a step
    latency_steps: int = 0  # detections reach the policy this many steps late

    @property
    def focal_px(self) -> float:
        return (self.image_width_px / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    def validate(self) -> CameraModel:
        if not 0 < self.hfov_deg < 180:
            raise ConfigError(f"camera hfov_deg must be in (0, 180), got {self.hfov_deg}")
        if not 0 <= self.min_range < self.max_range:
            raise ConfigError(
                f"camera needs 0 <= min_range < max_range, got {self.min_range}, {self.max_range}"
            )
        if not 0 <= self.dropout < 1 or self.noise_per_unit < 0 or self.latency_steps < 0:
            raise ConfigError("camera noise_per_unit and latency_steps must be >= 0 and dropout in [0, 1)")
        return self


CAMERA_PRESETS: dict[str, CameraModel] = {
    "paper": CameraModel(),  # the stock Gazebo camera of the paper's simulation: 60 deg, 640x480
    "d435": CameraModel(hfov_deg=55.0),  # RealSense D435 colour stream at 640x480 (4:3), ~55 deg
}


def camera_model(camera: str | CameraModel) -> CameraModel:
    """A preset name or a CameraModel -> a validated CameraModel."""
    if isinstance(camera, CameraModel):
        return camera.validate()
    if camera not in CAMERA_PRESETS:
        raise ConfigError(f"unknown camera preset {camera!r}: use one of {', '.join(CAMERA_PRESETS)}")
    return CAMERA_PRESETS[camera]


class _TrackBank:
    """Every track a simulator may use, padded to common widths so robots index them by number."""

    def __init__(self, specs: Sequence[str], width: float, camera: CameraModel):
        self.specs = tuple(specs)
        self.tracks: list[Track] = [_cached_track(s, width) for s in self.specs]
        t = len(self.tracks)
        nv = np.array([len(tr.centerline) for tr in self.tracks])
        nm = np.array([len(tr.marker_ids) for tr in self.tracks])
        self.kc = kc = int(nv.max())
        # Markers that exist for a robot near each centre-line vertex: a contiguous index window.
        lo = np.zeros((t, kc), dtype=np.int64)
        hi = np.zeros((t, kc), dtype=np.int64)
        for i, tr in enumerate(self.tracks):
            marker_s = np.append(np.repeat(tr.pair_s, 2), tr.length)
            vs = np.append(tr.centerline_s, np.full(kc - nv[i], tr.centerline_s[-1]))
            lo[i] = np.searchsorted(marker_s, vs - WORLD_BEHIND, side="left")
            hi[i] = np.searchsorted(
                marker_s, vs + CENTERLINE_STEP + camera.max_range + WORLD_AHEAD, side="right"
            )
        self.window = max(int((hi - lo).max()), 1)  # K: candidate markers per robot per step
        self.cand_lo = lo
        self.occlusion_offsets = range(1, min(OCCLUDER_SPAN, self.window - 1) + 1)
        mpad = int(nm.max()) + self.window
        self.marker_xy = np.full((t, mpad, 2), _FAR)  # padding: far away, so never seen nor hit
        self.marker_yaw = np.zeros((t, mpad))
        self.marker_height = np.zeros((t, mpad))
        self.marker_ids = np.full((t, mpad), -1, dtype=_ID_DTYPE)
        # Centre line, padded with zero-length pieces at the end.
        self.cl_a = np.zeros((t, kc, 2))
        self.cl_ab = np.zeros((t, kc, 2))
        self.cl_s = np.zeros((t, kc))
        self.passed = np.zeros((t, kc), dtype=np.int64)  # pairs passed at each vertex
        self.next_pair_s = np.full((2, t, kc), np.inf)  # the next two pairs' arc lengths after a vertex
        self.num_pairs = np.array([tr.num_pairs for tr in self.tracks])
        self.start = np.zeros((t, 3, 3))  # (track, L/C/R, x y yaw)
        for i, tr in enumerate(self.tracks):
            m = nm[i]
            self.marker_xy[i, :m] = tr.marker_xy
            self.marker_yaw[i, :m] = tr.marker_normal_yaw
            self.marker_height[i, :m] = tr.marker_height
            self.marker_ids[i, :m] = tr.marker_ids
            line = np.concatenate([tr.centerline, np.repeat(tr.centerline[-1:], kc - nv[i] + 1, axis=0)])
            self.cl_a[i] = line[:-1]
            self.cl_ab[i] = np.diff(line, axis=0)
            self.cl_s[i] = np.append(tr.centerline_s, np.full(kc - nv[i], tr.length))
            passed = np.searchsorted(tr.pair_s, self.cl_s[i] + 1e-9, side="right")
            self.passed[i] = passed
            pair_s = np.append(tr.pair_s, [np.inf, np.inf])
            self.next_pair_s[0, i] = pair_s[passed]
            self.next_pair_s[1, i] = pair_s[passed + 1]
            for k, name in enumerate(START_NAMES):
                self.start[i, k] = tr.start_pose(name)
        cl_len2 = np.maximum(np.einsum("tkj,tkj->tk", self.cl_ab, self.cl_ab), 1e-18)
        # (start x, start y, vector x, vector y, squared length) of each piece, (5, T * Kc): one table
        # that a single `take` reads for all five.
        pieces = (self.cl_a[..., 0], self.cl_a[..., 1], self.cl_ab[..., 0], self.cl_ab[..., 1], cl_len2)
        self.centerline_pieces = np.stack(pieces).reshape(5, -1)
        self.max_vertex = np.maximum(nv - 2, 0)


START_NAMES = ("L", "C", "R")
# Marker ids inside the simulator (track specs keep them <= track.MAX_MARKER_ID): int16 moves a
# quarter of int64's bytes through the camera and the state functions.
_ID_DTYPE = np.int16
_FAR = 1e4  # units: where padding markers stand
# Centre-line pieces searched around a robot's last one each step: pieces are 0.25 units or shorter
# (whole straights and arcs cut evenly), a step is 0.1 units.
_TRACK_WINDOW = np.arange(-1, 3)


@lru_cache(maxsize=512)
def _cached_track(spec: str, width: float) -> Track:
    return build_track(spec, width=width)


class BatchSim:
    """N robots racing N tracks in lockstep.

    tracks: None draws two random segments per episode (the paper's training); a list of specs assigns
    robot i the spec tracks[i % len(tracks)] for every episode (track_assignment="cycle", e.g. the
    169 evaluation tracks on 169 robots) or draws one uniformly per episode ("random").
    starts: "random" (L, C or R per episode), one of "L", "C", "R", or a sequence: robot i starts at
    starts[i % len(starts)].
    autoreset: a finished robot starts its next episode at once; the step returns that episode's first
    observation and info["final_obs"] the last one. Without autoreset a finished robot stands still,
    keeps returning its final observation and flags with zero reward until reset().
    """

    def __init__(
        self,
        num_envs: int,
        *,
        tracks: Sequence[str] | None = None,
        starts: str | Sequence[str] = "random",
        track_noise: bool = False,
        camera: str | CameraModel = "paper",
        width: float = 2.0,
        max_steps: int = C.MAX_EPISODE_STEPS,
        seed: int | None = None,
        autoreset: bool = True,
        track_assignment: str = "cycle",
    ):
        if num_envs < 1:
            raise ConfigError(f"num_envs must be >= 1, got {num_envs}")
        if isinstance(tracks, str):
            tracks = [tracks]
        if tracks is not None and len(tracks) == 0:
            raise TrackSpecError(
                "tracks: give at least one track spec, or None for random two-segment tracks"
            )
        if track_assignment not in ("cycle", "random"):
            raise ConfigError(f"track_assignment must be 'cycle' or 'random', got {track_assignment!r}")
        self.num_envs = n = int(num_envs)
        self.camera = camera_model(camera)
        self.width = float(width)
        self.max_steps = int(max_steps)
        self.track_noise = bool(track_noise)
        self.autoreset = bool(autoreset)
        self.random_tracks = tracks is None or track_assignment == "random"
        self._bank = _TrackBank(
            TWO_SEGMENT_SPECS if tracks is None else list(tracks), self.width, self.camera
        )
        self._fixed_track = np.arange(n) % len(self._bank.specs)
        self._start_code = self._parse_starts(starts, n)
        self.rng = np.random.default_rng(seed)

        bank = self._bank
        self.window = k = bank.window
        mpad = bank.marker_ids.shape[1]
        self._offsets = np.arange(k)
        self._row_base = np.arange(n) * mpad
        # Per-robot state.
        self._track = np.zeros(n, dtype=np.int64)
        self._pose = np.zeros((n, 3))
        self._vertex = np.zeros(n, dtype=np.int64)  # centre-line piece of each robot on its track
        self._piece = np.zeros(n, dtype=np.int64)  # the same, numbered flat over the bank
        self._s = np.zeros(n)
        self._deviation = np.zeros(n)
        self._steps = np.zeros(n, dtype=np.int64)
        self._no_pair = np.zeros(n, dtype=np.int64)
        self._episode_reward = np.zeros(n)
        self._done = np.zeros(n, dtype=bool)  # only without autoreset: finished and standing still
        self._final = None  # without autoreset: the frozen (obs, terminated, truncated) of finished robots
        self._final_progress = np.zeros(n)
        # Per-robot copies of their track's markers (each episode may noise them afresh): x, y, normal
        # x, normal y (world) and bottom edge above the camera, packed so that one `take` reads all five.
        # float32: relative positions of a few units need no more, and the camera runs twice as fast.
        self._markers = np.zeros((5, n, mpad), dtype=np.float32)
        self._mx, self._my, self._nx, self._ny, self._bottom = self._markers
        self._ids = np.full((n, mpad), -1, dtype=_ID_DTYPE)
        self._cache = np.zeros((5, k, n), dtype=np.float32)  # the same, for the markers that exist now
        self._cache_ids = np.full((k, n), -1, dtype=_ID_DTYPE)
        self._cache_start = np.full(n, -1, dtype=np.int64)  # window start each cache column holds
        self._latency = self.camera.latency_steps
        self._history = None  # detections of the last latency_steps steps, when latency > 0
        self._obs = np.zeros((n, C.OBS_SIZE), dtype=np.float32)
        self._has_pair = np.zeros(n, dtype=bool)  # the marker pair in self._obs's detections
        self._theta = np.zeros(n)
        # When a reset draws nothing at random (no track noise, no detection noise or dropout, no
        # latency), the first view from a start is the same every episode: it is worked out once per
        # track and start and copied from then on (at N = 2048 the resets of a step otherwise cost
        # about a fifth of it: ~150 numpy calls on a few rows).
        self._first_views = None  # per (track, start): each of _first_view_state()'s values
        cam = self.camera
        if not (self.track_noise or cam.noise_per_unit or cam.dropout or self._latency):
            t = len(self._bank.specs)
            self._first_known = np.zeros((t, 3), dtype=bool)
            self._first_views = {name: np.zeros((t, 3, *a.shape[1:]), dtype=a.dtype)
                                 for name, a in self._first_view_state().items()}

    # --- public ---------------------------------------------------------------------------------
    @property
    def poses(self) -> np.ndarray:
        """(N, 3) x, y, yaw of every robot, world units / rad (a copy)."""
        return self._pose.copy()

    @property
    def track_specs(self) -> list[str]:
        """The spec of each robot's current track."""
        return [self._bank.specs[i] for i in self._track]

    def track(self, robot: int) -> Track:
        """Robot `robot`'s current track, noise-free (the markers it sees carry its episode's noise)."""
        return self._bank.tracks[self._track[robot]]

    def marker_positions(self, robot: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ids, xy (M, 2), normal yaw (M,)) of the markers robot `robot` races (with its noise)."""
        keep = self._ids[robot] >= 0
        ids = self._ids[robot, keep].astype(np.int64)
        xy = np.stack([self._mx[robot, keep], self._my[robot, keep]], axis=1)
        return ids, xy, np.arctan2(self._ny[robot, keep], self._nx[robot, keep])

    def observed_pair(self) -> tuple[np.ndarray, np.ndarray]:
        """(has_pair (N,) bool, theta (N,) rad) of the observations the last reset or step returned,
        after an auto-reset those of the new episode's first one: what the pursuit baseline steers by
        (a step's info holds the same for the observation it returns, or for its final one)."""
        return self._has_pair.copy(), self._theta.copy()

    def set_poses(self, poses) -> None:
        """Place the robots at poses (N, 3) x, y, yaw (world units / rad) without starting new episodes."""
        poses = np.asarray(poses, dtype=np.float64).reshape(self.num_envs, 3)
        self._pose[:] = poses
        for i in range(self.num_envs):  # a global search on each robot's track (not in the hot path)
            track = self.track(i)
            s, _ = track.project(poses[i, :2])
            vertex = np.searchsorted(track.centerline_s, s, side="right") - 1
            self._vertex[i] = min(max(int(vertex), 0), self._bank.max_vertex[self._track[i]])
        self._follow_centerline(slice(None))

    def detect(self):
        """What every camera sees from its current pose: (ids, x, z, valid), each (N, K), camera axes.

        Detection noise and dropout draw from the simulator's generator; latency does not apply.
        """
        ids, x, z, valid, _ = self._detect(slice(None))
        return ids.astype(np.int64), x.astype(np.float64), z.astype(np.float64), valid.copy()

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Start a new episode on every robot. Returns obs (N, 12) float32."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self._done[:] = False
        self._final = None
        self._reset_rows(np.arange(self.num_envs))
        return self._obs.copy()

    def step(self, angular_velocity_rad_s):
        """Advance every robot one control step (1 / CONTROL_RATE_HZ s) at angular velocity w (N,) rad/s.

        Returns (obs (N, 12) float32, reward (N,), terminated (N,), truncated (N,), info).
        """
        w = np.asarray(angular_velocity_rad_s, dtype=np.float64)
        if w.shape != (self.num_envs,):  # a scalar or (1,) for everyone (broadcast_to costs ~5 us)
            w = np.broadcast_to(w, (self.num_envs,))
        if self._final is None:  # nobody stands still
            self._move(w, STEP_UNITS)
            self._steps += 1
        else:
            moving = ~self._done
            self._move(np.where(moving, w, 0.0), np.where(moving, STEP_UNITS, 0.0))
            self._steps += moving
        ids, x, z, valid, nearest2 = self._detect(slice(None))
        # (N, K) views of the camera's (K, N) arrays, no copies: the state functions reduce along rows.
        ids, x, z, valid = self._delay(ids, x, z, valid)
        obs = build_state(ids, x, z, valid)
        has_pair, _, _, theta, _, _ = find_pair(ids, x, z, valid)
        r = reward(theta, has_pair)
        self._no_pair = np.where(has_pair, 0, self._no_pair + 1)
        finished = finish_seen(ids, valid)
        crashed = (nearest2 <= C.CRASH_DISTANCE_UNITS**2) & ~finished
        lost = (self._no_pair >= C.PAIR_WATCHDOG_STEPS) & ~finished & ~crashed
        terminated = finished | crashed | lost
        truncated = (self._steps >= self.max_steps) & ~terminated
        progress = np.where(finished, 1.0, self._progress())
        if self._final is not None:  # robots that finished earlier stand still and repeat their end
            f_obs, f_term, f_trunc = self._final
            done = self._done
            obs[done], r[done] = f_obs[done], 0.0
            terminated, truncated = np.where(done, f_term, terminated), np.where(done, f_trunc, truncated)
            finished, crashed, lost = finished & ~done, crashed & ~done, lost & ~done
            progress = np.where(done, self._final_progress, progress)
        self._episode_reward += r
        info = {
            "finished": finished,
            "crashed": crashed,
            "lost": lost,
            "progress": progress,
            "deviation": self._deviation.copy(),
            "has_pair": has_pair,
            "theta": theta,
            "episode_steps": self._steps.copy(),
            "episode_reward": self._episode_reward.copy(),
            "final_obs": obs.copy(),
        }
        ended = terminated | truncated
        # This step's obs becomes the simulator's own before any reset writes first observations into
        # it: the array returned by the previous step belongs to the caller and must not change.
        self._obs = obs
        self._has_pair, self._theta = has_pair.copy(), theta.copy()
        if self.autoreset:
            rows = np.flatnonzero(ended)
            if rows.size:
                self._reset_rows(rows)
        else:
            newly = ended & ~self._done
            if newly.any():
                if self._final is None:
                    self._final = (obs.copy(), terminated.copy(), truncated.copy())
                    self._final_progress = progress.copy()
                f_obs, f_term, f_trunc = self._final
                f_obs[newly], f_term[newly], f_trunc[newly] = obs[newly], terminated[newly], truncated[newly]
                self._final_progress[newly] = progress[newly]
                self._done |= newly
        return obs, r, terminated, truncated, info

    # --- episodes -------------------------------------------------------------------------------
    @staticmethod
    def _parse_starts(starts, n: int) -> np.ndarray | None:
        """Start codes 0/1/2 (L/C/R) per robot, or None for a random start per episode."""
        if isinstance(starts, str):
            if starts == "random":
                return None
            starts = [starts]
        codes = []
        for s in starts:
            key = str(s).upper()
            if key not in START_OFFSETS:
                raise ConfigError(f"unknown start {s!r}: use L, C, R, 'random' or a sequence of them")
            codes.append(START_NAMES.index(key))
        return np.array(codes)[np.arange(n) % len(codes)]

    def _reset_rows(self, rows: np.ndarray) -> None:
        bank, n = self._bank, len(rows)
        if self.random_tracks:
            tr = self.rng.integers(0, len(bank.specs), size=n)
        else:
            tr = self._fixed_track[rows]
        start = self.rng.integers(0, 3, size=n) if self._start_code is None else self._start_code[rows]
        self._track[rows] = tr
        self._pose[rows] = bank.start[tr, start]
        self._vertex[rows] = 0
        self._s[rows] = 0.0
        self._steps[rows] = 0
        self._no_pair[rows] = 0
        self._episode_reward[rows] = 0.0
        xy, yaw = bank.marker_xy[tr], bank.marker_yaw[tr]
        if self.track_noise:
            xy, yaw = apply_track_noise(xy, yaw, self.rng)
        self._mx[rows], self._my[rows] = xy[..., 0], xy[..., 1]
        self._nx[rows], self._ny[rows] = np.cos(yaw), np.sin(yaw)
        self._bottom[rows] = bank.marker_height[tr] - C.MARKER_SIZE_UNITS / 2.0 - self.camera.height
        self._ids[rows] = bank.marker_ids[tr]
        self._cache_start[rows] = -1
        if self._first_views is None:
            self._first_view(rows)
            return
        views, per_robot = self._first_views, self._first_view_state()
        known = self._first_known[tr, start]
        if not known.all():  # work these out, then remember them
            new = ~known
            self._first_view(rows[new])
            for name, values in per_robot.items():
                views[name][tr[new], start[new]] = values[rows[new]]
            self._first_known[tr[new], start[new]] = True
        for name, values in per_robot.items():
            values[rows[known]] = views[name][tr[known], start[known]]

    def _first_view_state(self) -> dict[str, np.ndarray]:
        """The per-robot arrays that _first_view sets (self._obs is replaced every step: read it now)."""
        return {"obs": self._obs, "has_pair": self._has_pair, "theta": self._theta, "vertex": self._vertex,
                "piece": self._piece, "s": self._s, "deviation": self._deviation}

    def _first_view(self, rows: np.ndarray) -> None:
        """Centre-line place, observation and marker pair of robots just placed at their starts."""
        self._follow_centerline(rows)
        ids, x, z, valid, _ = self._detect(rows)
        if self._latency:
            if self._history is None:
                shape = (self._latency, self.num_envs, self.window)
                self._history = [
                    np.full(shape, -1, np.int64),
                    np.zeros(shape),
                    np.zeros(shape),
                    np.zeros(shape, bool),
                ]
            for buffer, current in zip(self._history, (ids, x, z, valid), strict=True):
                buffer[:, rows] = current
        self._obs[rows] = build_state(ids, x, z, valid)
        self._has_pair[rows], _, _, self._theta[rows], _, _ = find_pair(ids, x, z, valid)

    # --- motion and the centre line -------------------------------------------------------------
    def _move(self, w: np.ndarray, v_step) -> None:
        """Unicycle over one step, integrated at the mid-step heading (exact enough at 0.08 rad/step)."""
        pose = self._pose
        mid_yaw = pose[:, 2] + 0.5 * w * STEP_S
        pose[:, 0] += v_step * np.cos(mid_yaw)
        pose[:, 1] += v_step * np.sin(mid_yaw)
        pose[:, 2] = np.mod(pose[:, 2] + w * STEP_S + math.pi, 2 * math.pi) - math.pi
        self._follow_centerline(slice(None))

    def _follow_centerline(self, rows) -> None:
        """Each robot's nearest centre-line piece (searched near its last one), arc length and deviation.

        Pieces are numbered flat over the bank (track * Kc + vertex), so one `take` serves every table.
        The search window is laid out (4, R), robots along the rows: numpy runs long inner loops so.
        """
        bank = self._bank
        tr = self._track[rows]
        first = tr * bank.kc
        window = _TRACK_WINDOW[:, None] + self._vertex[rows]
        flat = np.minimum(np.maximum(window + first, first), first + bank.max_vertex[tr])  # np.clip, cheaper
        ax, ay, abx, aby, len2 = bank.centerline_pieces.take(flat, axis=1)
        rx, ry = self._pose[rows, 0] - ax, self._pose[rows, 1] - ay
        t = np.minimum(np.maximum((rx * abx + ry * aby) / len2, 0.0), 1.0)  # np.clip, without its overhead
        d2 = (rx - t * abx) ** 2 + (ry - t * aby) ** 2
        pick = (np.argmin(d2, axis=0), np.arange(len(tr)))
        piece = flat[pick]
        self._vertex[rows] = piece - first
        self._piece[rows] = piece
        self._s[rows] = bank.cl_s.take(piece) + t[pick] * np.sqrt(len2[pick])
        self._deviation[rows] = np.sqrt(d2[pick])

    def _progress(self) -> np.ndarray:
        """Fraction of pair midpoints passed, from each robot's arc length."""
        bank, piece, s = self._bank, self._piece, self._s + 1e-9
        passed = bank.passed.take(piece) + (s >= bank.next_pair_s[0].take(piece))
        passed += s >= bank.next_pair_s[1].take(piece)
        return passed / bank.num_pairs[self._track]

    # --- camera -----------------------------------------------------------------------------------
    def _detect(self, rows):
        """What each camera sees: (ids, x, z, valid) (R, K) in camera axes, and the squared true
        distance (R,) to the nearest marker that exists for the robot.

        Works on (K, R) arrays (candidate marker, robot) so that comparing each marker with its
        neighbours along the track slices whole contiguous rows.
        """
        cam = self.camera
        mx, my, nx, ny, bottom, ids = self._candidates(rows)
        pose = self._pose[rows].astype(np.float32)
        px, py = pose[:, 0], pose[:, 1]
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        dx, dy = mx - px, my - py
        z = dx * c + dy * s
        x = dx * s - dy * c  # camera x points to the robot's right
        dist2 = dx * dx + dy * dy
        nearest2 = dist2.min(axis=0)
        # The marker's ends are its centre -/+ half its width along the face (-ny, nx), in camera axes.
        half = np.float32(C.MARKER_SIZE_UNITS / 2.0)
        hz = half * (nx * s - ny * c)
        hx = -half * (nx * c + ny * s)
        z1, z2 = z + hz, z - hz
        front = (z >= cam.min_range) & (z1 > 1e-6) & (z2 > 1e-6)
        # Each marker's image rectangle: lower (lo) and upper (hi) ends of its horizontal slope range
        # (its two ends) and of its vertical one (bottom and top edges), stacked so that occlusion
        # compares both ranges in one operation.
        lo, hi = np.empty((2, 2, *z.shape), dtype=np.float32)
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (x + hx) / z1, (x - hx) / z2  # horizontal image slope of the two ends
            tlo, thi = np.minimum(t1, t2, out=lo[0]), np.maximum(t1, t2, out=hi[0])
            np.copyto(tlo, np.float32(np.nan), where=~front)  # not in front: neither seen nor hiding anything
            np.divide(bottom, z, out=lo[1])
            np.add(lo[1], np.float32(C.MARKER_SIZE_UNITS) / z, out=hi[1])
        tan_half = math.tan(math.radians(cam.hfov_deg) / 2.0)
        visible = front & (z <= cam.max_range) & (tlo >= -tan_half) & (thi <= tan_half)
        visible &= (thi - tlo) >= cam.min_width_px / cam.focal_px
        # Facing: cos(angle between the normal and the line to the camera) >= cos(max_facing); n.d, with
        # d from the camera to the marker, is negative when the face looks at the camera.
        n_dot_d = nx * dx + ny * dy
        cos_max = math.cos(math.radians(cam.max_facing_deg))
        visible &= (n_dot_d < 0) & (n_dot_d * n_dot_d >= cos_max * cos_max * dist2)

        # Occlusion by a nearer marker among the neighbours along the track (NaN never overlaps).
        hidden = np.zeros_like(visible)
        for o in self._bank.occlusion_offsets:
            a, b = (slice(None), slice(None, -o)), (slice(None), slice(o, None))  # markers j - o and j
            horizontal, vertical = (lo[a] < hi[b]) & (lo[b] < hi[a])
            overlap = horizontal & vertical
            a_nearer = z[:-o] < z[o:]
            hidden[o:] |= overlap & a_nearer
            hidden[:-o] |= overlap > a_nearer  # overlap and not a_nearer, in one operation
        visible &= ~hidden

        if cam.dropout > 0:
            visible &= self.rng.random(visible.shape) >= cam.dropout
        if cam.noise_per_unit > 0:
            sigma = cam.noise_per_unit * np.sqrt(dist2)
            x = x + sigma * self.rng.standard_normal(x.shape, dtype=np.float32)
            z = z + sigma * self.rng.standard_normal(z.shape, dtype=np.float32)
        return ids.T, x.T, z.T, visible.T, nearest2

    def _candidates(self, rows):
        """The markers that exist for each robot now, (K, R) arrays: x, y, normal x, normal y, bottom, id.

        Kept in (K, N) caches and refreshed only for robots whose window moved (every few steps).
        """
        start = self._bank.cand_lo.take(self._piece)
        moved = np.flatnonzero(start != self._cache_start)
        if moved.size:
            flat = self._offsets[:, None] + (self._row_base[moved] + start[moved])
            self._cache[:, :, moved] = self._markers.reshape(5, -1).take(flat, axis=1)
            self._cache_ids[:, moved] = self._ids.take(flat)
            self._cache_start[moved] = start[moved]
        return (*self._cache[:, :, rows], self._cache_ids[:, rows])

    def _delay(self, ids, x, z, valid):
        """Detections as the policy receives them, latency_steps late."""
        if not self._latency:
            return ids, x, z, valid
        out = []
        for buffer, current in zip(self._history, (ids, x, z, valid), strict=True):
            oldest = buffer[0].copy()
            buffer[:-1] = buffer[1:]
            buffer[-1] = current
            out.append(oldest)
        return tuple(out)
