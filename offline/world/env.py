"""Gymnasium interfaces over the batched simulator (offline/world/sim.py).

- ``racer/ArucoTrack-v0``: one robot, continuous action a in [-1, 1] (float32, shape (1,)) ->
  a * TD3_MAX_ANGULAR_VELOCITY rad/s.
- ``racer/ArucoTrackDiscrete-v0``: one robot, Discrete(2) -> DQN_ANGULAR_VELOCITIES (index 0 left).
- ``action="race"`` (continuous envs): a in [-1, 1]^2 (float32, shape (2,)) -> steering and speed by
  contract.race_speeds (w = a0 * RACE_MAX_ANGULAR_VELOCITY, v = (a1 + 1) / 2 * RACE_MAX_SPEED_UNITS_S);
  "steer" (the default) drives at the constant 0.5 units/s.
- ``gymnasium.make_vec("racer/ArucoTrack-v0", num_envs=N)`` (or the Discrete id) gives
  ArucoTrackVectorEnv: N robots stepped by one BatchSim, auto-reset in the same step
  (metadata["autoreset_mode"] = SAME_STEP, the last observation in info["final_obs"]);
  ``workers=W`` (W > 1) steps the robots in W processes instead (offline/world/parallel.py
  ParallelBatchSim), which pays at large N on a machine with W free cores. Close it with
  ``envs.close()``.

Observation: Box (12,) float32, (x, z) in camera axes (track units, x to the right) of the 6 markers
nearest in z, ascending z, the finish marker left out, missing ones (0, 10); bounds from
onboard/contract.py.
Reward: 10 cos(6 theta) clipped at 0, theta the heading error to the midpoint of the marker pair in
view (rad); 0 without a pair.
Episode ends: terminated when the finish marker is detected (finished), when the robot comes within
0.5 units of a marker (crashed, contract.CRASH_DISTANCE_UNITS) or after 10 steps in a row without a
pair (lost, contract.PAIR_WATCHDOG_STEPS); truncated after max_steps (2000). A step is 0.2 s at
0.5 units/s (offline/world/sim.py tells the step's physics). ``finish="line"`` ends a run on crossing the
finish line instead of on seeing the finish marker (offline/world/rules.py).
Types: the reward a Python float; terminated / truncated Python bools; info holds Python scalars:
finished, crashed, lost, progress, deviation, has_pair, theta, episode_steps, episode_reward,
distance_units and lap_time_s (the vector env: NaN before the finish line is crossed; the single env
has the key only once it is). The
single envs' reset info holds has_pair and theta of the first observation (what the pursuit baseline
steers by).

Constructor keywords (both): track (a spec, a list of specs of which each episode races a random
one, or None for two random segments per episode), noise (track noise), camera (preset name or
CameraModel), start ("random", "L", "C", "R"), width, max_steps, action, finish; the vector env also
workers.
reset(options=...) takes the same names (track, noise, camera, start) for that episode (the vector
env: for every robot).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from offline.world.parallel import ParallelBatchSim
from offline.world.sim import BatchSim
from onboard import contract as C

INFO_KEYS = ("finished", "crashed", "lost", "progress", "deviation", "has_pair", "theta", "episode_steps")
INFO_KEYS += ("episode_reward", "lap_time_s", "distance_units")
OPTION_KEYS = ("track", "noise", "camera", "start")
ACTIONS = ("steer", "race")


def observation_space() -> gym.spaces.Box:
    low = np.tile(np.array([-C.OBS_X_LIMIT, 0.0], dtype=np.float32), C.MARKER_COUNT)
    high = np.tile(np.array([C.OBS_X_LIMIT, C.OBS_Z_LIMIT], dtype=np.float32), C.MARKER_COUNT)
    return gym.spaces.Box(low, high, dtype=np.float32)


def action_space(discrete: bool, action: str = "steer") -> gym.spaces.Space:
    if action not in ACTIONS or (discrete and action == "race"):
        raise ValueError(f"action {action!r}: use 'steer', or 'race' with continuous actions")
    if discrete:
        return gym.spaces.Discrete(len(C.DQN_ANGULAR_VELOCITIES))
    return gym.spaces.Box(-1.0, 1.0, shape=(2 if action == "race" else 1,), dtype=np.float32)


def angular_velocity(action, discrete: bool) -> np.ndarray:
    """Actions (N,) indices or (N, 1) / (N,) normalised values -> angular velocity (N,) rad/s."""
    flat = np.asarray(action).reshape(-1)
    return C.dqn_angular_velocity(flat) if discrete else C.td3_angular_velocity(flat)


def commands(action, discrete: bool, kind: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Actions -> (angular velocity (N,) rad/s, speed (N,) units/s or None: the constant speed)."""
    if kind == "race":
        return C.race_speeds(np.asarray(action).reshape(-1, 2))
    return angular_velocity(action, discrete), None


def single_info(info: dict) -> dict[str, Any]:
    """One robot's step info as Python scalars; lap_time_s only once the finish line is crossed (NaN
    would make two equal steps' infos unequal)."""
    out = {k: info[k].item() for k in INFO_KEYS}  # one robot: each array holds one value
    if np.isnan(out["lap_time_s"]):
        del out["lap_time_s"]
    return out


class _SimSettings:
    """The simulator settings of an env, with per-episode overrides from reset options."""

    def __init__(self, track, noise, camera, start, width, max_steps, *, autoreset: bool, workers: int = 1,
                 finish: str = "seen"):
        self.defaults = {"track": track, "noise": bool(noise), "camera": camera, "start": start}
        self.width, self.max_steps, self.autoreset = float(width), int(max_steps), autoreset
        self.finish = finish
        self.workers = int(workers)
        self._sims: dict[tuple, BatchSim | ParallelBatchSim] = {}

    def sim(self, num_envs: int, options: dict | None) -> BatchSim | ParallelBatchSim:
        options = dict(options or {})
        unknown = set(options) - set(OPTION_KEYS)
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}: use {', '.join(OPTION_KEYS)}")
        chosen = {**self.defaults, **options}
        track = chosen["track"]
        tracks = tuple(track) if isinstance(track, list | tuple) else track
        key = (tracks, bool(chosen["noise"]), chosen["camera"], chosen["start"])
        if key not in self._sims:
            core = {"workers": self.workers} if self.workers > 1 else {}
            self._sims[key] = (ParallelBatchSim if core else BatchSim)(
                num_envs,
                **core,
                tracks=None if tracks is None else ([tracks] if isinstance(tracks, str) else list(tracks)),
                starts=chosen["start"],
                track_noise=bool(chosen["noise"]),
                camera=chosen["camera"],
                width=self.width,
                max_steps=self.max_steps,
                autoreset=self.autoreset,
                finish=self.finish,
                track_assignment="random",  # a list of specs: each episode races one of them
            )
        return self._sims[key]

    def close(self) -> None:
        """Stop the worker processes of the parallel simulators."""
        for sim in self._sims.values():
            if isinstance(sim, ParallelBatchSim):
                sim.close()


class ArucoTrackEnv(gym.Env):
    """One robot on one track (continuous actions); see the module docstring."""

    metadata = {"render_modes": []}
    discrete = False

    def __init__(
        self,
        *,
        track: str | None = None,
        noise: bool = False,
        camera="paper",
        start: str = "random",
        width: float = 2.0,
        max_steps: int = C.MAX_EPISODE_STEPS,
        render_mode: str | None = None,
        action: str = "steer",
        finish: str = "seen",
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported (use `racer track show`)")
        self.observation_space = observation_space()
        self.action_space = action_space(self.discrete, action)
        self.action = action
        self._settings = _SimSettings(track, noise, camera, start, width, max_steps, autoreset=False,
                                      finish=finish)
        self._sim = self._settings.sim(1, None)

    @property
    def sim(self) -> BatchSim:
        """The single-robot BatchSim of the current episode (poses, track, markers)."""
        return self._sim

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._sim = self._settings.sim(1, options)
        obs = self._sim.reset(seed=int(self.np_random.integers(2**63 - 1)))
        has_pair, theta = self._sim.observed_pair()
        return obs[0], {"has_pair": bool(has_pair[0]), "theta": float(theta[0])}

    def step(self, action):
        obs, r, terminated, truncated, info = self._sim.step(*commands(action, self.discrete, self.action))
        return (
            obs[0],
            float(r[0]),
            bool(terminated[0]),
            bool(truncated[0]),
            single_info(info),
        )


class ArucoTrackDiscreteEnv(ArucoTrackEnv):
    """One robot on one track, Discrete(2) actions (the paper's DQN): index -> DQN_ANGULAR_VELOCITIES."""

    discrete = True


class ArucoTrackVectorEnv(VectorEnv):
    """N robots in one BatchSim, auto-reset in the same step; see the module docstring."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}
    discrete = False

    def __init__(
        self,
        num_envs: int = 1,
        *,
        track: str | list[str] | None = None,
        noise: bool = False,
        camera="paper",
        start: str = "random",
        width: float = 2.0,
        max_steps: int = C.MAX_EPISODE_STEPS,
        workers: int = 1,
        render_mode: str | None = None,
        action: str = "steer",
        finish: str = "seen",
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported")
        self.num_envs = int(num_envs)
        self.single_observation_space = observation_space()
        self.single_action_space = action_space(self.discrete, action)
        self.action = action
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._settings = _SimSettings(
            track, noise, camera, start, width, max_steps, autoreset=True, workers=workers, finish=finish
        )
        self._sim = self._settings.sim(self.num_envs, None)

    @property
    def sim(self) -> BatchSim | ParallelBatchSim:
        """The batched core: a BatchSim, or with workers > 1 a ParallelBatchSim (step and reset only)."""
        return self._sim

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        if isinstance(seed, list | tuple):
            seed = seed[0]
        self._sim = self._settings.sim(self.num_envs, options)
        return self._sim.reset(seed=seed), {}

    def step(self, actions):
        obs, r, terminated, truncated, info = self._sim.step(*commands(actions, self.discrete, self.action))
        infos: dict[str, Any] = {}
        everyone = np.ones(self.num_envs, dtype=bool)
        for k in INFO_KEYS:
            infos[k], infos[f"_{k}"] = info[k], everyone
        ended = terminated | truncated
        infos["final_obs"], infos["_final_obs"] = info["final_obs"], ended
        return obs, r, terminated, truncated, infos

    def close_extras(self, **kwargs) -> None:
        self._settings.close()


class ArucoTrackDiscreteVectorEnv(ArucoTrackVectorEnv):
    discrete = True
