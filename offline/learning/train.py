"""`racer train`: train a DQN or TD3 policy in the batched simulator.

    racer train --algo {td3,dqn} [--noise] [--preset {fast,paper}] [--episodes N] [--seed S] --out DIR
                [--resume]

The loop: every robot of the batch acts (exploring), the simulator steps all of them, each transition
goes into the replay buffer, and the agent takes `gradient_steps_per_transition` gradient steps per
collected transition. Finished episodes (the simulator resets those robots by itself) become rows of
DIR/rewards.csv. Every 500 episodes and at the end the run is saved: DIR/checkpoint.pt (see
offline/learning/agents/__init__.py for the format), DIR/policy.pt (the checkpoint without the resume state),
DIR/replay.npz (the replay buffer, for --resume), DIR/rewards.csv and DIR/rewards.png. --resume
continues from DIR's checkpoint with the same settings; robots start fresh episodes.
"""

from __future__ import annotations

import csv
import os
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from offline.learning.agents import AGENT_CLASSES, ALGORITHMS, PRESETS_BY_ALGO, read_checkpoint
from offline.world.track import TWO_SEGMENT_SPECS
from onboard.errors import ConfigError

CHECKPOINT_EVERY_EPISODES = 500
CSV_FIELDS = ("episode", "reward", "steps", "progress", "finished", "segments")


# --- training tracks (domain randomisation) -----------------------------------------------------------
def random_track_specs(rng: np.random.Generator, count: int) -> list[str]:
    """Two-segment tracks unlike the paper's: inner radii 4..16, turns up to 180 degrees, 8..20 pairs."""
    specs = []
    for _ in range(count):
        parts = []
        for _ in range(2):
            angle = int(rng.choice([-1, 1]) * rng.integers(0, 13) * 15)
            radius = float(np.round(rng.uniform(4.0, 16.0), 1))
            pairs = int(rng.integers(8, 21))
            parts.append(f"{angle}@{radius:g}x{pairs}" if angle else f"0x{pairs}")
        specs.append(",".join(parts))
    return specs


# The "randomised" training set-up: (share of the robots, tracks, camera, detection noise per unit of
# distance, dropout, track width). Tracks: "paper" = two random paper segments per episode, "other" =
# random_track_specs, "mixed" = both. Each group changes a few things at a time; together they cover
# the stress conditions of `racer evaluate` and more.
RANDOMISED_GROUPS = (
    (0.125, "paper", "paper", 0.0, 0.0, 2.0),
    (0.125, "paper", "paper", 0.1, 0.0, 1.75),
    (0.125, "paper", "paper", 0.0, 0.3, 2.0),
    (0.125, "paper", "d435", 0.05, 0.2, 1.5),
    (0.125, "other", "paper", 0.0, 0.0, 2.5),
    (0.125, "other", "d435", 0.03, 0.1, 1.75),
    (0.125, "mixed", "paper", 0.0, 0.1, 1.5),
    (0.125, "mixed", "paper", 0.05, 0.0, 2.0),
)


def random_chain_specs(rng: np.random.Generator, count: int, segments: int = 6) -> list[str]:
    """Long tracks of the paper's segments (turns of 0..90 degrees either way, radius 10), like the oval."""
    return [",".join(str(int(a)) for a in rng.choice(np.arange(-90, 91, 15), size=segments))
            for _ in range(count)]


def make_training_sims(config, noise: bool, seed: int) -> list:
    """The simulators of a run: BatchSims whose robots together are config.num_envs.

    "paper": one simulator of the paper's training (two random paper segments per episode).
    "randomised": the robots split over RANDOMISED_GROUPS. `noise` turns on track noise (marker
    positions and angles displaced per episode) everywhere.
    """
    from offline.world.sim import CAMERA_PRESETS, BatchSim

    common = dict(track_noise=noise, max_steps=config.max_steps, autoreset=True)
    if config.tracks == "paper":
        return [BatchSim(config.num_envs, camera=config.camera, seed=seed, **common)]
    if config.tracks != "randomised":
        raise ConfigError(f"unknown training track set-up {config.tracks!r} (expected paper or randomised)")
    rng = np.random.default_rng(seed)
    counts = [int(round(share * config.num_envs)) for share, *_ in RANDOMISED_GROUPS]
    counts[0] += config.num_envs - sum(counts)
    sims = []
    for i, (count, (_, tracks, camera, noise_per_unit, dropout, width)) in enumerate(
        zip(counts, RANDOMISED_GROUPS, strict=True)
    ):
        if count <= 0:
            continue
        model = replace(CAMERA_PRESETS[camera], noise_per_unit=noise_per_unit, dropout=dropout)
        specs = {"paper": None, "other": random_track_specs(rng, 300),
                 "mixed": [*TWO_SEGMENT_SPECS, *random_track_specs(rng, 169)]}[tracks]
        sims.append(BatchSim(count, tracks=specs, track_assignment="random", camera=model, width=width,
                             seed=seed + 1000 * i, **common))
    return sims


# --- validation (choosing the policy to export) --------------------------------------------------------
# (name, tracks, camera, detection noise per unit, dropout, width); 48 robots each, starts L / C / R.
# Tracks unlike the evaluation's tables: their own seed, long chains instead of the oval.
VALIDATION_GROUPS = (
    ("long chains", "chains", "paper", 0.0, 0.0, 2.0),
    ("other geometry", "other", "paper", 0.0, 0.0, 2.0),
    ("dropout 0.3", "paper", "paper", 0.0, 0.3, 2.0),
    ("width 1.5", "other", "paper", 0.0, 0.0, 1.5),
    ("d435, noise 0.05, dropout 0.2", "paper", "d435", 0.05, 0.2, 2.0),
)
VALIDATION_ROBOTS = 48
VALIDATION_SEED = 20_260_000
VALIDATION_MAX_STEPS = 1500


def make_validation_sims(noise: bool) -> list:
    from offline.world.sim import CAMERA_PRESETS, BatchSim

    rng = np.random.default_rng(VALIDATION_SEED)
    sims = []
    for _, tracks, camera, noise_per_unit, dropout, width in VALIDATION_GROUPS:
        specs = {"chains": random_chain_specs(rng, VALIDATION_ROBOTS),
                 "other": random_track_specs(rng, VALIDATION_ROBOTS),
                 "paper": list(rng.choice(TWO_SEGMENT_SPECS, VALIDATION_ROBOTS))}[tracks]
        model = replace(CAMERA_PRESETS[camera], noise_per_unit=noise_per_unit, dropout=dropout)
        sims.append(BatchSim(VALIDATION_ROBOTS, tracks=specs, starts=["L", "C", "R"], track_noise=noise,
                             camera=model, width=width, max_steps=VALIDATION_MAX_STEPS, autoreset=False))
    return sims


def validate(agent, angular_velocity, sims) -> dict[str, float]:
    """Finish % of the greedy policy per validation group, and their mean ("score")."""
    result = {}
    for (name, *_), sim in zip(VALIDATION_GROUPS, sims, strict=True):
        obs = sim.reset(seed=VALIDATION_SEED)
        done = np.zeros(sim.num_envs, dtype=bool)
        finished = np.zeros(sim.num_envs, dtype=bool)
        while not done.all():
            obs, _, terminated, truncated, info = sim.step(angular_velocity(agent.act(obs, explore=False)))
            finished |= info["finished"]
            done |= terminated | truncated
        result[name] = round(100.0 * float(finished.mean()), 2)
    result["score"] = round(float(np.mean(list(result.values()))), 2)
    return result


# --- checkpoints --------------------------------------------------------------------------------------
def save_training_state(out: Path, *, algo, preset, noise, seed, config, agent, episode_log, total_env_steps,
                        wall_time_s=0.0, cpu_time_s=0.0, policy_state=None, selection=None):
    """DIR/checkpoint.pt, DIR/policy.pt and DIR/replay.npz, each written to a temporary file first."""
    from offline.learning.export import software_version

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    checkpoint = {
        "algo": algo,
        "preset": preset,
        "noise": bool(noise),
        "seed": int(seed),
        "episodes": len(episode_log),
        "config": asdict(config),
        # the exported policy: the best validated one (see `selection`), else the current one
        "policy_state": policy_state if policy_state is not None else agent.policy.state_dict(),
        "selection": selection or {"rule": "last"},
        "agent_state": agent.state_dict(),
        "episode_log": list(episode_log),
        "total_env_steps": int(total_env_steps),
        "wall_time_s": round(float(wall_time_s), 1),  # training time over all resumes
        "cpu_time_s": round(float(cpu_time_s), 1),  # CPU time of the training process (all threads)
        "software_version": software_version(),
    }
    # policy.pt: the same without the resume state, small enough to ship beside the ONNX policy.
    policy_only = {k: v for k, v in checkpoint.items() if k not in ("agent_state", "episode_log")}
    for name, content in (("checkpoint.pt", checkpoint), ("policy.pt", policy_only)):
        torch.save(content, out / f"{name}.tmp")
        os.replace(out / f"{name}.tmp", out / name)
    agent.buffer.save(out / "replay.tmp.npz")
    os.replace(out / "replay.tmp.npz", out / "replay.npz")


def load_training_state(out: Path, agent) -> dict:
    """Restore `agent` (and its replay buffer when DIR/replay.npz exists); returns the checkpoint dict."""
    checkpoint = read_checkpoint(Path(out) / "checkpoint.pt")
    agent.load_state_dict(checkpoint["agent_state"])
    if (Path(out) / "replay.npz").is_file():
        agent.buffer.load(Path(out) / "replay.npz")
    return checkpoint


def write_rewards(out: Path, episode_log: list[dict]) -> None:
    """DIR/rewards.csv (one row per episode) and DIR/rewards.png (reward per episode, as the paper)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(Path(out) / "rewards.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        writer.writeheader()
        writer.writerows(episode_log)
    rewards = np.array([row["reward"] for row in episode_log], dtype=float)
    finished = np.array([row["finished"] for row in episode_log], dtype=float)
    window = max(1, min(100, len(rewards)))
    kernel = np.ones(window) / window
    fig, ax = plt.subplots(figsize=(8, 4.5))
    episodes = np.arange(1, len(rewards) + 1)
    ax.plot(episodes, rewards, color="tab:blue", alpha=0.25, linewidth=0.6, label="episode reward")
    if len(rewards):
        ax.plot(episodes[window - 1:], np.convolve(rewards, kernel, "valid"), color="tab:blue",
                label=f"mean of {window}")
    ax.set_xlabel("episode")
    ax.set_ylabel("reward")
    twin = ax.twinx()
    if len(finished):
        twin.plot(episodes[window - 1:], 100 * np.convolve(finished, kernel, "valid"), color="tab:green",
                  label=f"finish % (mean of {window})")
    twin.set_ylabel("finish %")
    twin.set_ylim(0, 100)
    lines = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
    ax.legend(lines, [line.get_label() for line in lines], loc="upper left", fontsize=8)
    ax.set_title(f"Training rewards ({len(rewards)} episodes)")
    fig.tight_layout()
    fig.savefig(Path(out) / "rewards.png", dpi=100)
    plt.close(fig)


# --- the training loop --------------------------------------------------------------------------------
def train(algo: str, *, preset: str = "fast", noise: bool = False, episodes: int | None = None,
          seed: int = 0, out: str | Path, resume: bool = False, progress: bool = True,
          overrides: dict | None = None) -> dict:
    """Train until `episodes` episodes have finished; returns the last checkpoint dict.

    `overrides` changes hyperparameters of the preset (for ablations; the checkpoint records them).
    """
    from tqdm import tqdm

    out = Path(out)
    config = PRESETS_BY_ALGO[algo][preset]
    config = replace(config, seed=seed, episodes=episodes or config.episodes, **(overrides or {}))
    torch.set_num_threads(config.torch_threads)
    agent = AGENT_CLASSES[algo](config, seed=seed)
    episode_log: list[dict] = []
    total_env_steps = 0
    wall_before, cpu_before = 0.0, 0.0  # time spent in earlier runs of a resumed training
    best_state, selection = None, None  # the best validated policy so far
    if resume:
        if not (out / "checkpoint.pt").is_file():
            raise ConfigError(f"--resume: no checkpoint in {out}")
        previous = load_training_state(out, agent)
        wanted = {"algo": algo, "preset": preset, "noise": noise, "seed": seed}
        differs = [f"{k} {previous[k]!r} (asked {v!r})" for k, v in wanted.items() if previous[k] != v]
        if differs:
            raise ConfigError(f"--resume: {out} was trained with other settings: {', '.join(differs)}")
        episode_log, total_env_steps = list(previous["episode_log"]), int(previous["total_env_steps"])
        wall_before, cpu_before = previous.get("wall_time_s", 0.0), previous.get("cpu_time_s", 0.0)
        if previous.get("selection", {}).get("rule") == "best validation":
            best_state, selection = previous["policy_state"], previous["selection"]
    elif (out / "checkpoint.pt").exists():
        raise ConfigError(f"{out} already holds a checkpoint: pass --resume to continue it, or another --out")
    out.mkdir(parents=True, exist_ok=True)

    angular_velocity = ALGORITHMS[algo].angular_velocity
    # A resumed run must not replay the same episodes: derive the simulators' seed from the progress.
    sims = make_training_sims(config, noise, seed=seed * 7919 + len(episode_log))
    observations = [sim.reset() for sim in sims]
    sizes = [len(o) for o in observations]
    update_credit = 0.0
    next_checkpoint = (len(episode_log) // CHECKPOINT_EVERY_EPISODES + 1) * CHECKPOINT_EVERY_EPISODES
    validation = make_validation_sims(noise) if config.validate_every > 0 else None
    next_validation = max(len(episode_log) // config.validate_every + 1, 1) * config.validate_every \
        if validation else None

    def validate_now():
        nonlocal best_state, selection
        result = validate(agent, angular_velocity, validation)
        history = [*(selection or {}).get("history", []), [len(episode_log), result["score"]]]
        if selection is None or result["score"] >= selection["validation"]["score"]:
            best_state = {k: v.clone() for k, v in agent.policy.state_dict().items()}
            selection = {"rule": "best validation", "episode": len(episode_log), "validation": result}
        selection["history"] = history

    def save():
        save_training_state(out, algo=algo, preset=preset, noise=noise, seed=seed, config=config, agent=agent,
                            episode_log=episode_log, total_env_steps=total_env_steps,
                            wall_time_s=wall_before + time.monotonic() - started,
                            cpu_time_s=cpu_before + time.process_time() - cpu_started,
                            policy_state=best_state, selection=selection)
        write_rewards(out, episode_log)

    bar = tqdm(total=config.episodes, initial=min(len(episode_log), config.episodes), unit="ep",
               disable=not progress, file=sys.stderr, dynamic_ncols=True)
    started, cpu_started, steps_at_start = time.monotonic(), time.process_time(), total_env_steps
    while len(episode_log) < config.episodes:
        obs = np.concatenate(observations)
        actions = agent.act(obs, explore=True, episodes_done=len(episode_log))
        split_actions = np.split(actions, np.cumsum(sizes)[:-1])
        for g, sim in enumerate(sims):
            specs = sim.track_specs
            next_obs, rewards, terminated, truncated, info = sim.step(angular_velocity(split_actions[g]))
            done = terminated | truncated
            final_obs = np.where(done[:, None], info["final_obs"], next_obs)
            terminal = terminated & ~(config.bootstrap_on_finish & info["finished"])
            offset = info["deviation"] / (0.5 * sim.width)  # 1 = at the edge
            learning_reward = config.reward_scale * rewards - config.centre_penalty * offset**2
            agent.observe(observations[g], split_actions[g], learning_reward, final_obs,
                          terminal.astype(np.float32))
            observations[g] = next_obs
            for i in np.flatnonzero(done):
                episode_log.append({
                    "episode": len(episode_log) + 1,
                    "reward": round(float(info["episode_reward"][i]), 3),
                    "steps": int(info["episode_steps"][i]),
                    "progress": round(float(info["progress"][i]), 4),
                    "finished": int(info["finished"][i]),
                    "segments": specs[i],
                })
        total_env_steps += len(obs)
        if agent.learning(len(episode_log)):
            update_credit += config.gradient_steps_per_transition * len(obs)
            while update_credit >= 1.0:
                agent.update()
                update_credit -= 1.0
        bar.n = min(len(episode_log), config.episodes)
        recent = episode_log[-100:]
        if recent:
            bar.set_postfix(
                steps_s=f"{(total_env_steps - steps_at_start) / max(time.monotonic() - started, 1e-9):.0f}",
                reward=f"{np.mean([r['reward'] for r in recent]):.0f}",
                finish=f"{100 * np.mean([r['finished'] for r in recent]):.0f}%",
                refresh=False,
            )
        bar.refresh()
        if validation and len(episode_log) >= next_validation and agent.learning(len(episode_log)):
            validate_now()
            next_validation += config.validate_every
        if len(episode_log) >= next_checkpoint:
            save()
            next_checkpoint += CHECKPOINT_EVERY_EPISODES
    bar.close()
    if validation:
        validate_now()
    save()
    return read_checkpoint(out / "checkpoint.pt")
