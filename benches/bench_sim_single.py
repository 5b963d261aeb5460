"""Steps per second of one simulated robot through the Gymnasium API (gymnasium.make, all wrappers).

Random actions from the action space (episodes end often, so resets are included) and the pursuit
baseline (long episodes). Prints the median and the best of several timed runs, then the cost of
one call of the state and pair functions the robot shares (onboard/perception/state.py) on one robot's
detections (the floor under a single-env step), of the camera model on one robot, and of
gymnasium.make's wrappers around an env that does nothing.

    python benches/bench_sim_single.py
"""

import statistics
import time
import timeit

import gymnasium as gym
import numpy as np

import offline  # noqa: F401  (registers the environments)
from offline.world.sim import BatchSim
from onboard.contract import TD3_MAX_ANGULAR_VELOCITY
from onboard.control.pursuit import pursuit_angular_velocity
from onboard.perception.state import build_state, find_pair

STEPS, REPEATS = 2000, 5


def time_random(env_id: str) -> list[float]:
    env = gym.make(env_id)
    env.reset(seed=0)
    env.action_space.seed(0)
    rates = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for _ in range(STEPS):
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            if term or trunc:
                env.reset()
        rates.append(STEPS / (time.perf_counter() - t0))
    return rates


def time_pursuit() -> list[float]:
    env = gym.make("racer/ArucoTrack-v0")
    env.reset(seed=0)
    theta, has_pair, rates = 0.0, False, []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for _ in range(STEPS):
            w = pursuit_angular_velocity(theta, has_pair)
            action = np.array([w / TD3_MAX_ANGULAR_VELOCITY], dtype=np.float32)
            _, _, term, trunc, info = env.step(action)
            theta, has_pair = info["theta"], info["has_pair"]
            if term or trunc:
                env.reset()
                theta, has_pair = 0.0, False
        rates.append(STEPS / (time.perf_counter() - t0))
    return rates


class NullEnv(gym.Env):
    """An env that does nothing: what gymnasium.make's wrappers cost a step."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (12,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(12, np.float32), {}

    def step(self, action):
        return np.zeros(12, np.float32), 0.0, False, False, {}


gym.register("NullEnv-v0", entry_point=NullEnv)


def main() -> None:
    for name, rates in (
        ("ArucoTrack-v0, random actions", time_random("racer/ArucoTrack-v0")),
        ("ArucoTrackDiscrete-v0, random actions", time_random("racer/ArucoTrackDiscrete-v0")),
        ("ArucoTrack-v0, pursuit baseline", time_pursuit()),
    ):
        print(f"{name:40s} median {statistics.median(rates):8.0f} steps/s   best {max(rates):8.0f} steps/s")

    # The detections one simulated robot hands the state functions each step (int16 ids, float32).
    sim = BatchSim(1, tracks=["0,90"], starts="C", seed=0)
    sim.reset()
    ids, x, z, valid, _ = sim._detect(slice(None))  # (1, K) each
    null_env = gym.make("NullEnv-v0")
    null_env.reset(seed=0)
    null_action = np.zeros(1, np.float32)
    for name, call in (("build_state, one robot", lambda: build_state(ids, x, z, valid)),
                       ("find_pair, one robot", lambda: find_pair(ids, x, z, valid)),
                       ("camera model, one robot", lambda: sim._detect(slice(None))),
                       ("gymnasium.make wrappers, null env step", lambda: null_env.step(null_action))):
        per_call = min(timeit.repeat(call, number=2000, repeat=REPEATS)) / 2000
        print(f"{name:40s} {per_call * 1e6:8.1f} us per call (best of {REPEATS})")


if __name__ == "__main__":
    main()
