"""The batched simulator: N unicycle robots on N tracks, a camera model, the paper's rules, in numpy.

One ``step`` is the world's physics and rules, in this order, with array operations over the whole
batch, never a Python loop over robots:
1. move: a unicycle at CONTROL_RATE_HZ at each robot's forward speed (by default the constant
   LINEAR_SPEED_UNITS_S, 0.1 units per step), turned by the action's angular velocity; the pose is the
   camera's optical centre on the ground, the camera looks along the yaw. Its arc length follows it along
   the centre line (offline/world/centerline.py), its LapClock the path and the finish line (rules.py);
2. see: the camera model (offline/world/camera.py) over the markers that exist for the robot (the
   world window, offline/world/rules.py), optionally with noise, dropout and latency (the policy sees
   older detections; the crash rule uses the true pose);
3. observe and reward with the robot's own functions (onboard/perception/state.py): the observation,
   the marker pair, the reward 10 cos(6 theta) clipped at 0 toward the pair's midpoint;
4. end: finished (the finish rule "seen" or "line"), crashed or lost (offline/world/rules.py); truncated
   after max_steps; finished robots start their next episode (autoreset) or stand still.
Under ``conditions`` other than ideal or a ``speed_scale`` (v and w scaled) motion, sight and marker
placement follow offline/world/conditions.py. Every random draw comes from the simulator's seeded generator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from offline.world.bank import ID_DTYPE, FirstViews, TrackBank, check_sim_arguments, start_codes
from offline.world.camera import CameraModel, Latency, camera_model, see
from offline.world.centerline import near_pieces, pairs_passed, project
from offline.world.conditions import Dynamics, misplace, true_distance2
from offline.world.rules import STEP_S, STEP_UNITS, LapClock, check_finish_rule, crash_rule, episode_ends
from offline.world.track import TWO_SEGMENT_SPECS, Track, apply_track_noise, build_track
from onboard import contract as C
from onboard.perception.state import build_state, find_pair, finish_seen, reward

# Centre-line pieces searched around a robot's last one each step: pieces are 0.25 units or shorter
# (whole straights and arcs cut evenly), a step is 0.1 units.
PIECE_SEARCH = np.arange(-1, 3)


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
    finish: "seen" (the paper: the finish marker in view ends the run) or "line" (the run ends on
    crossing the finish line; offline/world/rules.py).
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
        conditions="ideal",  # a name, or a Conditions of offline/world/conditions.py
        speed_scale: float = 1.0,  # v and w x this (the robot slowed for its camera, as the paper's)
        finish: str = "seen",
    ):
        tracks = check_sim_arguments(num_envs, tracks, track_assignment)
        self.num_envs = n = int(num_envs)
        self.camera = camera_model(camera)
        self.width = float(width)
        self.max_steps = int(max_steps)
        self.track_noise = bool(track_noise)
        self.autoreset = bool(autoreset)
        self.finish = check_finish_rule(finish)
        self.random_tracks = tracks is None or track_assignment == "random"
        specs = TWO_SEGMENT_SPECS if tracks is None else list(tracks)
        self._bank = TrackBank(specs, [_cached_track(s, self.width) for s in specs], self.camera.max_range)
        self._fixed_track = np.arange(n) % len(self._bank.specs)
        self._start_code = start_codes(starts, n)
        self.rng = np.random.default_rng(seed)
        self._dynamics = Dynamics.of(conditions, n, speed_scale)  # None in the ideal world at scale 1
        self.window = self._bank.window
        self._init_robots()
        self._seen = self._pose if self._dynamics is None else self._dynamics.capture_pose  # the camera's
        self._init_markers()
        cam = self.camera  # first views remembered per (track, start) when a reset draws nothing at random
        drawn = self.track_noise or cam.noise_per_unit or cam.dropout or self._latency or self._dynamics
        self._first_views = None if drawn else FirstViews(len(self._bank.specs), self._first_view_state())

    def _init_robots(self) -> None:
        """Per-robot state: track, pose, place on the centre line, episode counters, last observation."""
        n = self.num_envs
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
        self._obs = np.zeros((n, C.OBS_SIZE), dtype=np.float32)
        self._has_pair = np.zeros(n, dtype=bool)  # the marker pair in self._obs's detections
        self._theta = np.zeros(n)
        self._latency = Latency(self.camera.latency_steps) if self.camera.latency_steps else None
        self._laps = LapClock(n)

    def _init_markers(self) -> None:
        """Per-robot copies of their track's markers (each episode may noise them afresh): x, y, normal
        x, normal y (world) and bottom edge above the camera, packed so that one `take` reads all five.
        float32: relative positions of a few units need no more, and the camera runs twice as fast."""
        n, k, mpad = self.num_envs, self._bank.candidates.shape[1], self._bank.marker_ids.shape[1]
        self._row_base = np.arange(n) * mpad
        self._markers = np.zeros((5, n, mpad), dtype=np.float32)
        self._mx, self._my, self._nx, self._ny, self._bottom = self._markers
        self._ids = np.full((n, mpad), -1, dtype=ID_DTYPE)
        self._cache = np.zeros((5, k, n), dtype=np.float32)  # the same, for the markers that exist now
        self._cache_ids = np.full((k, n), -1, dtype=ID_DTYPE)
        self._cache_key = np.full(n, -1, dtype=np.int64)  # the bank's window_key each cache column holds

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
        self._pose[:] = self._seen[:] = poses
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

    def step(self, angular_velocity_rad_s, linear_speed_units_s=None):
        """Advance every robot one control step (1 / CONTROL_RATE_HZ s) at angular velocity w (N,) rad/s and
        forward speed v (N,) units/s (None: the constant LINEAR_SPEED_UNITS_S; both through the limiter
        under conditions with acceleration limits). Returns (obs (N, 12) float32, reward (N,), terminated
        (N,), truncated (N,), info); info's lap_time_s (N,) s (NaN before the finish line is crossed),
        distance_units (N,) the path driven this episode (up to the line; average speed = their ratio)
        and progress_units (N,) the centre-line arc length gained in the step (privileged).
        """
        crossed, gained_s = self._drive(angular_velocity_rad_s, linear_speed_units_s)
        line = self.finish == "line"
        ids, x, z, valid, distance2 = self._detect(slice(None))
        obstacle_ids = ids.T if line else None  # this step's, before any latency
        # (N, K) views of the camera's (K, N) arrays, no copies: the state functions reduce along rows.
        if self._latency is not None:
            ids, x, z, valid = self._latency.delay((ids, x, z, valid))
        obs = build_state(ids, x, z, valid)
        has_pair, _, _, theta, _, _ = find_pair(ids, x, z, valid)
        r = reward(theta, has_pair)
        in_view = finish_seen(ids, valid)
        self._no_pair = np.where(has_pair | (in_view & line), 0, self._no_pair + 1)
        _, _, touching = crash_rule(distance2, obstacle_ids)
        finished, crashed, lost, terminated = episode_ends(crossed if line else in_view, touching,
                                                           self._no_pair)
        truncated = (self._steps >= self.max_steps) & ~terminated
        progress = np.where(finished, 1.0, self._progress())
        ends = [obs, r, terminated, truncated, finished, crashed, lost, progress]
        if self._final is not None:  # robots that finished earlier stand still and repeat their end
            ends = self._repeat_final(*ends)
        obs, r, terminated, truncated, finished, crashed, lost, progress = ends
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
            "lap_time_s": self._laps.lap_time_s.copy(), "distance_units": self._laps.distance_units.copy(),
            "progress_units": gained_s,
        }
        # This step's obs becomes the simulator's own before any reset writes first observations into
        # it: the array returned by the previous step belongs to the caller and must not change.
        self._obs = obs
        self._has_pair, self._theta = has_pair.copy(), theta.copy()
        self._end_episodes(terminated | truncated, obs, terminated, truncated, progress)
        return obs, r, terminated, truncated, info

    # --- episodes -------------------------------------------------------------------------------
    def _repeat_final(self, obs, r, terminated, truncated, finished, crashed, lost, progress):
        """Without autoreset: robots that finished earlier repeat their end with zero reward."""
        f_obs, f_term, f_trunc = self._final
        done = self._done
        obs[done], r[done] = f_obs[done], 0.0
        terminated, truncated = np.where(done, f_term, terminated), np.where(done, f_trunc, truncated)
        finished, crashed, lost = finished & ~done, crashed & ~done, lost & ~done
        progress = np.where(done, self._final_progress, progress)
        return [obs, r, terminated, truncated, finished, crashed, lost, progress]

    def _end_episodes(self, ended, obs, terminated, truncated, progress) -> None:
        """Robots whose episode ended start the next (autoreset) or freeze their end until reset()."""
        if self.autoreset:
            rows = np.flatnonzero(ended)
            if rows.size:
                self._reset_rows(rows)
            return
        newly = ended & ~self._done
        if newly.any():
            if self._final is None:
                self._final = (obs.copy(), terminated.copy(), truncated.copy())
                self._final_progress = progress.copy()
            f_obs, f_term, f_trunc = self._final
            f_obs[newly], f_term[newly], f_trunc[newly] = obs[newly], terminated[newly], truncated[newly]
            self._final_progress[newly] = progress[newly]
            self._done |= newly

    def _reset_rows(self, rows: np.ndarray) -> None:
        """New episodes for robots rows: a track and a start each, fresh markers, the first view."""
        bank, n = self._bank, len(rows)
        if self.random_tracks:
            tr = self.rng.integers(0, len(bank.specs), size=n)
        else:
            tr = self._fixed_track[rows]
        start = self.rng.integers(0, 3, size=n) if self._start_code is None else self._start_code[rows]
        self._track[rows] = tr
        self._pose[rows] = bank.start[tr, start]
        if self._dynamics is not None:
            self._dynamics.start_episodes(rows, self._pose, self.rng)
        self._vertex[rows] = 0
        self._s[rows] = 0.0
        self._steps[rows] = 0
        self._no_pair[rows] = 0
        self._episode_reward[rows] = 0.0
        self._laps.start(rows)
        self._place_markers(rows, tr)
        if self._first_views is None:
            self._first_view(rows)
        else:
            self._first_views.fill(rows, tr, start, self._first_view_state(), self._first_view)

    def _place_markers(self, rows: np.ndarray, tr: np.ndarray) -> None:
        """Robots rows' copies of their tracks' markers, noised afresh with track noise."""
        bank = self._bank
        xy, yaw = bank.marker_xy[tr], bank.marker_yaw[tr]
        if self.track_noise:
            xy, yaw = apply_track_noise(xy, yaw, self.rng)
        if self._dynamics is not None:
            xy, yaw = misplace(xy, yaw, rows, self._dynamics.samples, self.rng)
        self._mx[rows], self._my[rows] = xy[..., 0], xy[..., 1]
        self._nx[rows], self._ny[rows] = np.cos(yaw), np.sin(yaw)
        self._bottom[rows] = bank.marker_height[tr] - C.MARKER_SIZE_UNITS / 2.0 - self.camera.height
        self._ids[rows] = bank.marker_ids[tr]
        self._cache_key[rows] = -1

    def _first_view_state(self) -> dict[str, np.ndarray]:
        """The per-robot arrays that _first_view sets (self._obs is replaced every step: read it now)."""
        return {"obs": self._obs, "has_pair": self._has_pair, "theta": self._theta, "vertex": self._vertex,
                "piece": self._piece, "s": self._s, "deviation": self._deviation}

    def _first_view(self, rows: np.ndarray) -> None:
        """Centre-line place, observation and marker pair of robots just placed at their starts."""
        self._follow_centerline(rows)
        ids, x, z, valid, _ = self._detect(rows)
        if self._latency is not None:
            self._latency.prime(rows, self.num_envs, (ids, x, z, valid))
        self._obs[rows] = build_state(ids, x, z, valid)
        self._has_pair[rows], _, _, self._theta[rows], _, _ = find_pair(ids, x, z, valid)

    # --- motion and the centre line -------------------------------------------------------------
    def _drive(self, angular_velocity_rad_s, linear_speed_units_s) -> np.ndarray:
        """Move the robots that are not standing still one step: (who crossed the finish line, arc gained)."""
        w, v = (None if a is None else np.broadcast_to(np.asarray(a, dtype=np.float64), (self.num_envs,))
                for a in (angular_velocity_rad_s, linear_speed_units_s))  # a scalar or (1,): everyone
        v_step = STEP_UNITS if v is None else v * STEP_S
        before_xy, before_s = self._pose[:, :2].copy(), self._s.copy()
        if self._final is None:  # nobody stands still
            self._move(w, v_step, v)
            self._steps += 1
        else:
            moving = ~self._done
            self._move(np.where(moving, w, 0.0), np.where(moving, v_step, 0.0), v, moving)
            self._steps += moving
        fraction = self._bank.finish_crossing(self._track, before_xy, self._pose[:, :2], self._s)
        return self._laps.advance(before_xy, self._pose[:, :2], self._steps, fraction), self._s - before_s

    def _move(self, w: np.ndarray, v_step, v_units_s: np.ndarray | None, moving=None) -> None:
        """Unicycle over one step at the mid-step heading (exact enough at 0.08 rad/step), or dynamics'
        (commanded v_units_s through the limiter)."""
        pose = self._pose
        if self._dynamics is not None:
            self._dynamics.move(pose, w, moving, v_units_s)
        else:
            mid_yaw = pose[:, 2] + 0.5 * w * STEP_S
            pose[:, 0] += v_step * np.cos(mid_yaw)
            pose[:, 1] += v_step * np.sin(mid_yaw)
            pose[:, 2] = np.mod(pose[:, 2] + w * STEP_S + math.pi, 2 * math.pi) - math.pi
        self._follow_centerline(slice(None))

    def _follow_centerline(self, rows) -> None:
        """Each robot's nearest centre-line piece (searched near its last one), arc length and deviation."""
        bank = self._bank
        tr = self._track[rows]
        first = tr * bank.kc
        candidates = near_pieces(PIECE_SEARCH, self._vertex[rows] + first, first, first + bank.max_vertex[tr])
        piece, self._s[rows], self._deviation[rows] = project(
            bank.pieces, candidates, self._pose[rows, 0], self._pose[rows, 1]
        )
        self._vertex[rows] = piece - first
        self._piece[rows] = piece

    def _progress(self) -> np.ndarray:
        """Fraction of pair midpoints passed, from each robot's arc length."""
        bank = self._bank
        passed = pairs_passed(bank.passed_at_piece, bank.next_pair_s, self._piece, self._s)
        return passed / bank.num_pairs[self._track]

    # --- camera -----------------------------------------------------------------------------------
    def _detect(self, rows):
        """What each camera sees: (ids, x, z, valid) (R, K), camera axes; true squared distances (K, R)."""
        *markers, ids = self._candidates(rows)
        pose = self._seen[rows].astype(np.float32)
        bank = self._bank
        # Only the fold-back rows some robot has a marker in now: the others are padding for all.
        fold_rows = int(bank.fold_count.take(self._piece[rows]).max(initial=0)) if bank.fold_rows else 0
        sight = self._dynamics and self._dynamics.sight(rows)  # under conditions: the measured detector
        x, z, visible, distance2 = see(self.camera, markers, pose, bank.occlusion_offsets, self.rng,
                                       bank.window, fold_rows, sight, ids)
        if self._dynamics is not None:  # the camera saw the capture pose; the crash rule takes the true one
            distance2 = true_distance2(markers, self._pose[rows])
        return ids.T, x.T, z.T, visible.T, distance2

    def _candidates(self, rows):
        """The markers that exist for each robot now, (K, R) arrays: x, y, normal x, normal y, bottom, id.

        Kept in (K, N) caches and refreshed only for robots whose window changed (every few steps).
        """
        key = self._bank.window_key.take(self._piece)
        moved = np.flatnonzero(key != self._cache_key)
        if moved.size:
            flat = self._bank.candidates[self._piece[moved]].T + self._row_base[moved]
            self._cache[:, :, moved] = self._markers.reshape(5, -1).take(flat, axis=1)
            self._cache_ids[:, moved] = self._ids.take(flat)
            self._cache_key[moved] = key[moved]
        return (*self._cache[:, :, rows], self._cache_ids[:, rows])

