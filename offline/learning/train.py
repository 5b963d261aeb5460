"""`racer train`'s loop: train a DQN or TD3 policy in the batched simulator.

Every robot of the batch acts (exploring), the simulators step all of them, each transition goes into
the replay buffer, and the agent takes `gradient_steps_per_transition` gradient steps per collected
transition. Finished episodes (the simulators reset those robots by themselves) become rows of
DIR/rewards.csv. Every CHECKPOINT_EVERY_EPISODES episodes and at the end the run is saved
(offline/learning/checkpoints.py); a resumed run continues from DIR's checkpoint with the same
settings, its robots starting fresh episodes. Its parts: the tracks in training_tracks.py, the
choice of the exported policy in validation.py, racing's commands, reward and validation in racing.py.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from offline.learning.agents import ALGORITHMS, Agent, TrainingSettings
from offline.learning.checkpoints import (
    load_training_state,
    read_checkpoint,
    save_training_state,
    write_rewards,
)
from offline.learning.racing import (
    ActionMemory,
    check_racing_settings,
    commands_of,
    learning_reward,
    race_episode_columns,
    validate_race,
)
from offline.learning.training_tracks import make_training_sims
from offline.learning.validation import PolicySelection, make_validation_sims, validate
from offline.world.sim import BatchSim
from onboard.errors import ConfigError

CHECKPOINT_EVERY_EPISODES = 500


@dataclass
class TrainingRun:
    """One run: what it is (its checkpoint's algo, preset, noise, seed, config), its agent, and how far
    it has come over all its resumes."""

    out: Path
    algo: str
    preset: str
    noise: bool
    seed: int
    config: TrainingSettings
    agent: Agent
    conditions: str = "ideal"  # the world conditions trained under (offline/world/conditions.py)
    episode_log: list[dict] = field(default_factory=list)  # one row of rewards.csv per finished episode
    total_env_steps: int = 0
    earlier_wall_time_s: float = 0.0  # spent by the earlier processes of a resumed run
    earlier_cpu_time_s: float = 0.0
    selection: PolicySelection = field(default_factory=PolicySelection)
    action_memory: dict[int, ActionMemory] = field(default_factory=dict)  # per simulator, the last actions
    # This process's start of training: its wall and CPU clocks, and total_env_steps then.
    started_wall_s: float = 0.0
    started_cpu_s: float = 0.0
    started_env_steps: int = 0

    def start_clocks(self) -> None:
        self.started_wall_s, self.started_cpu_s = time.monotonic(), time.process_time()
        self.started_env_steps = self.total_env_steps


def start_run(algo: str, *, preset: str, noise: bool, episodes: int | None, seed: int, out: Path,
              resume: bool, overrides: dict, conditions: str = "ideal") -> TrainingRun:
    """A new run into `out`, or (resume) the one saved there; ConfigError when that does not fit."""
    if preset not in ALGORITHMS[algo].presets:
        raise ConfigError(f"{algo} has no preset {preset!r} (it has {', '.join(ALGORITHMS[algo].presets)})")
    config = ALGORITHMS[algo].presets[preset]
    config = replace(config, seed=seed, episodes=episodes or config.episodes, **overrides)
    check_racing_settings(algo, config)
    torch.set_num_threads(config.torch_threads)
    agent = ALGORITHMS[algo].agent_class(config, seed=seed)
    run = TrainingRun(out, algo, preset, noise, seed, config, agent, conditions)
    if resume:
        resume_run(run)
    elif (out / "checkpoint.pt").exists():
        raise ConfigError(f"{out} already holds a checkpoint: pass --resume to continue it, or another --out")
    out.mkdir(parents=True, exist_ok=True)
    return run


def resume_run(run: TrainingRun) -> None:
    """Restore the agent and the progress of the run saved in run.out, which must have its settings."""
    if not (run.out / "checkpoint.pt").is_file():
        raise ConfigError(f"--resume: no checkpoint in {run.out}")
    previous = load_training_state(run.out, run.agent)
    wanted = {"algo": run.algo, "preset": run.preset, "noise": run.noise, "seed": run.seed,
              "conditions": run.conditions}
    differs = [f"{k} {previous.get(k, 'ideal')!r} (asked {v!r})" for k, v in wanted.items()
               if previous.get(k, "ideal") != v]
    if differs:
        raise ConfigError(f"--resume: {run.out} was trained with other settings: {', '.join(differs)}")
    run.episode_log = list(previous["episode_log"])
    run.total_env_steps = int(previous["total_env_steps"])
    run.earlier_wall_time_s = previous.get("wall_time_s", 0.0)
    run.earlier_cpu_time_s = previous.get("cpu_time_s", 0.0)
    run.selection = PolicySelection.from_checkpoint(previous)


def save_run(run: TrainingRun) -> None:
    """The checkpoint, the policy, the replay buffer and the rewards of the run as it stands."""
    save_training_state(run.out, algo=run.algo, preset=run.preset, noise=run.noise, seed=run.seed,
                        conditions=run.conditions, config=run.config, agent=run.agent,
                        episode_log=run.episode_log,
                        total_env_steps=run.total_env_steps,
                        wall_time_s=run.earlier_wall_time_s + time.monotonic() - run.started_wall_s,
                        cpu_time_s=run.earlier_cpu_time_s + time.process_time() - run.started_cpu_s,
                        policy_state=run.selection.policy_state, selection=run.selection.record)
    write_rewards(run.out, run.episode_log)


def collect_transitions(run: TrainingRun, sims: list[BatchSim], observations: list[np.ndarray],
                        commands) -> int:
    """Every robot acts once, exploring; `observations` (one array per simulator) move on in place.
    Returns the number of transitions collected."""
    obs = np.concatenate(observations)
    actions = run.agent.act(obs, explore=True, episodes_done=len(run.episode_log))
    split_actions = np.split(actions, np.cumsum([len(o) for o in observations])[:-1])
    for g, sim in enumerate(sims):
        observations[g] = step_simulator(run, sim, observations[g], split_actions[g], commands,
                                         run.action_memory.setdefault(g, ActionMemory()))
    run.total_env_steps += len(obs)
    return len(obs)


def step_simulator(run: TrainingRun, sim: BatchSim, obs: np.ndarray, actions: np.ndarray,
                   commands, memory: ActionMemory) -> np.ndarray:
    """Step one simulator: its transitions to the replay buffer, its finished episodes to the log.
    Returns the next observations (a finished robot's first one of its next episode)."""
    config = run.config
    specs = sim.track_specs
    next_obs, rewards, terminated, truncated, info = sim.step(*commands(actions))
    done = terminated | truncated
    final_obs = np.where(done[:, None], info["final_obs"], next_obs)
    terminal = terminated & ~(config.bootstrap_on_finish & info["finished"])
    reward = learning_reward(config, rewards, info, sim.width, actions, memory, done)
    run.agent.observe(obs, actions, reward, final_obs, terminal.astype(np.float32))
    for i in np.flatnonzero(done):
        run.episode_log.append({
            "episode": len(run.episode_log) + 1,
            "reward": round(float(info["episode_reward"][i]), 3),
            "steps": int(info["episode_steps"][i]),
            "progress": round(float(info["progress"][i]), 4),
            "finished": int(info["finished"][i]),
            "segments": specs[i],
            **(race_episode_columns(info, i) if config.action == "race" else {}),
        })
    return next_obs


def consider_validation(run: TrainingRun, angular_velocity, sims: list[BatchSim]) -> None:
    """Validate the current greedy policy (a racing run by racing.py's score, the others by the finish
    rate, validation.py) and let the selection keep it if it is the best so far."""
    if run.config.action == "race":
        result = validate_race(run.agent, sims)
    else:
        result = validate(run.agent, angular_velocity, sims)
    run.selection.consider(run.agent.policy, len(run.episode_log), result)


def take_gradient_steps(agent: Agent, credit: float) -> float:
    """One gradient step per whole unit of `credit`; returns the fraction left over."""
    while credit >= 1.0:
        agent.update()
        credit -= 1.0
    return credit


def show_progress(bar: tqdm, run: TrainingRun) -> None:
    """Episodes, env steps per second, and the mean reward and finish rate of the last 100 episodes."""
    bar.n = min(len(run.episode_log), run.config.episodes)
    recent = run.episode_log[-100:]
    if recent:
        seconds = max(time.monotonic() - run.started_wall_s, 1e-9)
        bar.set_postfix(
            steps_s=f"{(run.total_env_steps - run.started_env_steps) / seconds:.0f}",
            reward=f"{np.mean([r['reward'] for r in recent]):.0f}",
            finish=f"{100 * np.mean([r['finished'] for r in recent]):.0f}%",
            refresh=False,
        )
    bar.refresh()


def next_multiple(done: int, every: int) -> int:
    """The first multiple of `every` above `done`."""
    return (done // every + 1) * every


def train(algo: str, *, preset: str = "fast", noise: bool = False, episodes: int | None = None,
          seed: int = 0, out: str | Path, resume: bool = False, progress: bool = True,
          overrides: dict | None = None, conditions: str = "ideal") -> dict:
    """Train until `episodes` episodes have finished or the validation has gone stale (early stopping,
    `validation_patience`); returns the last checkpoint dict.

    `overrides` changes hyperparameters of the preset (for ablations; the checkpoint records them).
    `conditions` names the world conditions of the training simulators (offline/world/conditions.py;
    `random` draws them per episode); validation has its own worlds (validation.py VALIDATION_GROUPS).
    """
    run = start_run(algo, preset=preset, noise=noise, episodes=episodes, seed=seed, out=Path(out),
                    resume=resume, overrides=overrides or {}, conditions=conditions)
    config, agent, log = run.config, run.agent, run.episode_log
    angular_velocity = ALGORITHMS[algo].angular_velocity
    commands = commands_of(config, angular_velocity)
    # A resumed run must not replay the same episodes: the simulators' seed follows the progress.
    sims = make_training_sims(config, noise, seed=seed * 7919 + len(log), conditions=conditions)
    observations = [sim.reset() for sim in sims]
    update_credit = 0.0
    next_checkpoint = next_multiple(len(log), CHECKPOINT_EVERY_EPISODES)
    validation_sims = make_validation_sims(noise, config.finish) if config.validate_every > 0 else None
    next_validation = next_multiple(len(log), config.validate_every) if validation_sims else None
    bar = tqdm(total=config.episodes, initial=min(len(log), config.episodes), unit="ep",
               disable=not progress, file=sys.stderr, dynamic_ncols=True)
    run.start_clocks()
    while len(log) < config.episodes:
        transitions = collect_transitions(run, sims, observations, commands)
        if agent.learning(len(log)):
            update_credit += config.gradient_steps_per_transition * transitions
            update_credit = take_gradient_steps(agent, update_credit)
        show_progress(bar, run)
        if validation_sims and len(log) >= next_validation and agent.learning(len(log)):
            consider_validation(run, angular_velocity, validation_sims)
            next_validation += config.validate_every
            if run.selection.stale(config.validation_patience, config.early_stop_min_score):
                break
        if len(log) >= next_checkpoint:
            save_run(run)
            next_checkpoint += CHECKPOINT_EVERY_EPISODES
    bar.close()
    history = (run.selection.record or {}).get("history", [])
    if validation_sims and not (history and history[-1][0] == len(log)):
        consider_validation(run, angular_velocity, validation_sims)
    save_run(run)
    return read_checkpoint(run.out / "checkpoint.pt")
