"""`racer train`: train a DQN or TD3 policy in the simulator and save its checkpoint, replay and rewards."""

from __future__ import annotations

import argparse

import numpy as np

from offline.learning.agents import ALGORITHMS
from offline.learning.agents.common import VALIDATE_EVERY_EPISODES
from offline.learning.train import train


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {text!r}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algo", required=True, choices=sorted(ALGORITHMS), help="the learning algorithm")
    parser.add_argument("--noise", action="store_true", help="train on noisy tracks (markers displaced)")
    parser.add_argument("--preset", default="fast", choices=["fast", "paper", "race"],
                        help="hyperparameters: fast (default, vectorised, randomised), the paper's, or "
                             "race (td3: steering and speed to the finish line; docs/training.md)")
    parser.add_argument("--episodes", type=_positive_int, default=None,
                        help="episodes to train (default: the preset's)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--out", required=True, help="output directory: checkpoint, replay, rewards")
    parser.add_argument("--resume", action="store_true", help="continue the run saved in --out")
    parser.add_argument("--conditions", default="ideal", metavar="NAME",
                        help="world conditions of the training simulators: ideal (default), lab, dim, "
                             "bright, or random (drawn per episode: randomised); docs/conditions.md")
    parser.add_argument("--select", choices=["validation", "last"], default=None,
                        help="the exported policy: the best on the validation tracks (fast preset's "
                             "default) or the last one (paper preset's default)")


def run(args: argparse.Namespace) -> int:
    from offline.world.conditions import conditions

    conditions(args.conditions)  # an unknown name fails before anything runs
    overrides = {}
    if args.select == "last":
        overrides["validate_every"] = 0
    elif args.select == "validation":
        overrides["validate_every"] = VALIDATE_EVERY_EPISODES
    checkpoint = train(args.algo, preset=args.preset, noise=args.noise, episodes=args.episodes,
                       seed=args.seed, out=args.out, resume=args.resume, overrides=overrides,
                       conditions=args.conditions)
    log = checkpoint["episode_log"][-100:]
    print(f"trained {checkpoint['algo']} ({checkpoint['preset']}, noise={checkpoint['noise']}) for "
          f"{checkpoint['episodes']} episodes, {checkpoint['total_env_steps']} env steps in "
          f"{checkpoint['wall_time_s'] / 60:.1f} min ({checkpoint['cpu_time_s'] / 60:.1f} CPU min); "
          f"last 100 episodes: "
          f"mean reward {np.mean([r['reward'] for r in log]):.1f}, "
          f"finish {100 * np.mean([r['finished'] for r in log]):.0f} %; saved in {args.out}")
    if checkpoint["selection"]["rule"] == "best validation":
        chosen = checkpoint["selection"]
        print(f"exported policy: episode {chosen['episode']}, validation finish % {chosen['validation']}")
    return 0
