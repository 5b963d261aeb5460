"""Racing in the training loop (issue 16; the race preset, docs/training.md): a run's commands, the
learning reward of a step, and the validation score that chooses a racing policy.

- commands_of: a "race" run's actions (N, 2) -> (w rad/s, v units/s) by contract.race_speeds, the
  mapping the exported policy drives by; a steering run's -> (w, None), the constant speed.
- learning_reward: "paper" = reward_scale * the paper's reward - the centring term; "race" = that +
  progress_weight * the centre-line arc length gained in the step (info["progress_units"], units) -
  smoothness_penalty * |a - a_prev| (summed over steering and speed; 0 on an episode's first step) -
  failure_penalty on a crash or a loss. The paper's term rewards heading for the pair in view per step,
  whatever the speed, so standing facing a pair to the truncation outearns a lap; with heading_per_speed
  it is scaled by the commanded speed's share of the cap, (a1 + 1) / 2, and pays per unit of distance
  driven toward the pair instead. The progress term is what pays for speed. The progress and the
  deviation of the centring term are privileged: the simulator knows them, the policy never sees them.
- validate_race: the greedy policy on the validation groups (validation.py VALIDATION_GROUPS) run to
  the finish line; score = mean over the groups of finish % x (average speed of the finished runs /
  the Kobuki's 0.7 m/s cap): 100 is every run finished at the cap. A race counts a run that does not
  finish as no progress, so the score is the group's mean speed with a failed run at 0, as a share of
  the cap: a policy that finishes 5 % fewer runs must be more than 5 % faster to win.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from offline.learning.agents import Agent, TrainingSettings
from offline.learning.validation import VALIDATION_GROUPS, VALIDATION_SEED
from offline.world.sim import BatchSim
from onboard import contract as C
from onboard.errors import ConfigError

ACTIONS = ("steer", "race")
REWARDS = ("paper", "race")


def check_racing_settings(algo: str, config: TrainingSettings) -> None:
    """ConfigError unless the run's action, reward and finish rule are known and fit the algorithm."""
    if config.action not in ACTIONS or config.reward not in REWARDS or config.finish not in ("seen", "line"):
        raise ConfigError(f"action {config.action!r}, reward {config.reward!r}, finish {config.finish!r}: "
                          f"expected action in {ACTIONS}, reward in {REWARDS}, finish seen or line")
    if config.heading_per_speed and not (config.action == "race" and config.reward == "race"):
        raise ConfigError("heading_per_speed scales the heading term by the learned speed: it needs "
                          "action 'race' and reward 'race'")
    if config.action == "race" and algo != "td3":
        raise ConfigError(f"racing actions (steering and speed) are continuous: td3 only, not {algo}")


def commands_of(config: TrainingSettings, angular_velocity: Callable) -> Callable:
    """actions -> (angular velocity (N,) rad/s, speed (N,) units/s or None: the constant speed)."""
    if config.action == "race":
        return C.race_speeds
    return lambda actions: (angular_velocity(actions), None)


class ActionMemory:
    """The action each robot of one simulator took last step, for the smoothness term."""

    def __init__(self):
        self.last: np.ndarray | None = None  # (N, width)
        self.fresh: np.ndarray | None = None  # (N,) the robot's episode starts with this step

    def change(self, actions: np.ndarray, done: np.ndarray) -> np.ndarray:
        """|a - a_prev| (N,) summed over the action's columns (0 on an episode's first step); then
        remember `actions`, and that robots `done` start a new episode next step."""
        a = np.asarray(actions, dtype=np.float64).reshape(len(actions), -1)
        change = np.zeros(len(a)) if self.last is None else np.abs(a - self.last).sum(axis=1)
        if self.fresh is not None:
            change[self.fresh] = 0.0
        self.last, self.fresh = a, np.asarray(done, dtype=bool).copy()
        return change


def learning_reward(config: TrainingSettings, rewards: np.ndarray, info: dict, width: float,
                    actions: np.ndarray, memory: ActionMemory, done: np.ndarray) -> np.ndarray:
    """The reward the agent learns from for one step of a simulator of track width `width` (units)."""
    offset = info["deviation"] / (0.5 * width)  # 1 = at the edge
    heading = config.reward_scale * rewards
    if config.reward == "paper":
        return heading - config.centre_penalty * offset**2
    if config.heading_per_speed:
        heading = heading * (np.clip(np.asarray(actions)[:, 1], -1.0, 1.0) + 1.0) / 2.0
    paper = heading - config.centre_penalty * offset**2
    failed = info["crashed"] | info["lost"]
    change = memory.change(actions, done)
    return (paper + config.progress_weight * info["progress_units"] - config.smoothness_penalty * change
            - config.failure_penalty * failed)


def race_episode_columns(info: dict, i: int) -> dict:
    """The racing columns of an episode's row of rewards.csv: lap time (s) and average speed (m/s),
    empty when the robot did not cross the finish line."""
    lap = float(info["lap_time_s"][i])
    if np.isnan(lap):
        return {"lap_time_s": "", "avg_speed_m_s": ""}
    return {"lap_time_s": round(lap, 2),
            "avg_speed_m_s": round(float(info["distance_units"][i]) / lap * C.UNIT_LENGTH_M, 4)}


def validate_race(agent: Agent, sims: list[BatchSim]) -> dict[str, float]:
    """Per validation group (simulators with finish "line"): finish % and the mean average speed (m/s)
    of its finished runs; "score" as the module docstring says."""
    result, weighted = {}, []
    for (name, *_), sim in zip(VALIDATION_GROUPS, sims, strict=True):
        obs = sim.reset(seed=VALIDATION_SEED)
        done = np.zeros(sim.num_envs, dtype=bool)
        while not done.all():
            obs, _, terminated, truncated, info = sim.step(*C.race_speeds(agent.act(obs, explore=False)))
            done |= terminated | truncated
        finished = ~np.isnan(info["lap_time_s"])
        speed = info["distance_units"][finished] / info["lap_time_s"][finished] * C.UNIT_LENGTH_M
        result[name] = round(100.0 * float(finished.mean()), 2)
        result[f"{name} m/s"] = round(float(speed.mean()) if finished.any() else 0.0, 4)
        weighted.append(result[name] * result[f"{name} m/s"] / C.KOBUKI_MAX_SPEED_M_S)
    result["score"] = round(float(np.mean(weighted)), 4)
    return result
