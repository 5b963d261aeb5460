"""Gymnasium interfaces over the batched simulator (offline/world/sim.py).

- ``racer/ArucoTrack-v0``: one robot, continuous action a in [-1, 1] (float32, shape (1,)) ->
  a * TD3_MAX_ANGULAR_VELOCITY rad/s.
- ``racer/ArucoTrackDiscrete-v0``: one robot, Discrete(2) -> DQN_ANGULAR_VELOCITIES (index 0 left).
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
0.5 units/s (offline/world/sim.py tells the step's physics).
Types: the reward a Python float; terminated / truncated Python bools; info holds Python scalars:
finished, crashed, lost, progress, deviation, has_pair, theta, episode_steps, episode_reward. The
single envs' reset info holds has_pair and theta of the first observation (what the pursuit baseline
steers by).

Constructor keywords (both): track (a spec, a list of specs of which each episode races a random
one, or None for two random segments per episode), noise (track noise), camera (preset name or
CameraModel), start ("random", "L", "C", "R"), width, max_steps; the vector env also workers.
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
INFO_KEYS += ("episode_reward",)
OPTION_KEYS = ("track", "noise", "camera", "start")


def observation_space() -> gym.spaces.Box:
    low = np.tile(np.array([-C.OBS_X_LIMIT, 0.0], dtype=np.float32), C.MARKER_COUNT)
    high = np.tile(np.array([C.OBS_X_LIMIT, C.OBS_Z_LIMIT], dtype=np.float32), C.MARKER_COUNT)
    return gym.spaces.Box(low, high, dtype=np.float32)


def action_space(discrete: bool) -> gym.spaces.Space:
    if discrete:
        return gym.spaces.Discrete(len(C.DQN_ANGULAR_VELOCITIES))
    return gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)


def angular_velocity(action, discrete: bool) -> np.ndarray:
    """Actions (N,) indices or (N, 1) / (N,) normalised values -> angular velocity (N,) rad/s."""
    flat = np.asarray(action).reshape(-1)
    return C.dqn_angular_velocity(flat) if discrete else C.td3_angular_velocity(flat)


class _SimSettings:
    """The simulator settings of an env, with per-episode overrides from reset options."""

    def __init__(self, track, noise, camera, start, width, max_steps, *, autoreset: bool, workers: int = 1):
        self.defaults = {"track": track, "noise": bool(noise), "camera": camera, "start": start}
        self.width, self.max_steps, self.autoreset = float(width), int(max_steps), autoreset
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
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported (use `racer track show`)")
        self.observation_space = observation_space()
        self.action_space = action_space(self.discrete)
        self._settings = _SimSettings(track, noise, camera, start, width, max_steps, autoreset=False)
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
        obs, r, terminated, truncated, info = self._sim.step(angular_velocity(action, self.discrete))
        return (
            obs[0],
            float(r[0]),
            bool(terminated[0]),
            bool(truncated[0]),
            {k: info[k].item() for k in INFO_KEYS},  # one robot: each array holds one value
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
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported")
        self.num_envs = int(num_envs)
        self.single_observation_space = observation_space()
        self.single_action_space = action_space(self.discrete)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._settings = _SimSettings(
            track, noise, camera, start, width, max_steps, autoreset=True, workers=workers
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
        obs, r, terminated, truncated, info = self._sim.step(angular_velocity(actions, self.discrete))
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
