"""A trivial steering task on which each agent must learn within seconds: steer back to the lane."""

from __future__ import annotations

import numpy as np

from onboard import contract as C


class ToyLane:
    """N robots with a lateral offset d (units) shown as the first marker's x; the turn moves d.

    Reward 1 - |d| per step; leaving |d| > 1.5 is terminal; 10 steps per episode. The best policy turns
    toward the lane: a negative (rightward) turn for d > 0.
    """

    def __init__(self, num_envs: int, seed: int):
        self.rng = np.random.default_rng(seed)
        self.d = self.rng.uniform(-1.0, 1.0, num_envs)
        self.t = np.zeros(num_envs, dtype=int)

    def obs(self) -> np.ndarray:
        padding = np.tile(np.array([C.PAD_X, C.PAD_Z], dtype=np.float32), C.MARKER_COUNT)
        obs = np.repeat(padding[None], len(self.d), axis=0)
        obs[:, 0], obs[:, 1] = self.d, 1.0
        return obs

    def step(self, turn: np.ndarray):
        """turn in [-1, 1], positive = left: moves the robot left, i.e. the lane centre to its right."""
        self.d = self.d + 0.3 * turn
        self.t += 1
        reward = 1.0 - np.abs(self.d)
        terminal = np.abs(self.d) > 1.5
        done = terminal | (self.t >= 10)
        next_obs = self.obs()
        self.d = np.where(done, self.rng.uniform(-1.0, 1.0, len(self.d)), self.d)
        self.t = np.where(done, 0, self.t)
        return next_obs, reward, terminal


def train_on_lane(agent, to_turn, steps: int, num_envs: int = 16) -> None:
    env = ToyLane(num_envs, seed=1)
    obs = env.obs()
    for _ in range(steps):
        actions = agent.act(obs, explore=True, episodes_done=10**6)
        next_obs, reward, terminal = env.step(to_turn(actions))
        agent.observe(obs, actions, reward, next_obs, terminal.astype(np.float32))
        obs = env.obs()
        if agent.learning(10**6):
            for _ in range(2):
                agent.update()


def greedy_turns(agent, offsets: np.ndarray) -> np.ndarray:
    env = ToyLane(len(offsets), seed=0)
    env.d = offsets.copy()
    return agent.act(env.obs(), explore=False)


OFFSETS = np.array([-0.9, -0.6, -0.3, 0.3, 0.6, 0.9])
