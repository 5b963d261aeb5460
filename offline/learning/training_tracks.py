"""The tracks a run trains on: the paper's set-up, or domain randomisation over RANDOMISED_GROUPS.

TrainingSettings.tracks chooses: "paper" is one simulator of the paper's training (every robot drives
two random paper segments per episode); "randomised" splits the robots over eight simulators that
each change a few things at a time (tracks, camera, detection noise, dropout, width); "racing" is
"randomised" with two more groups of tight bends (inner radii 4-6), where a policy learns the line
of a bend that the randomised groups rarely hold.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from offline.learning.agents import TrainingSettings
from offline.world.camera import camera_model
from offline.world.sim import BatchSim
from offline.world.track import TWO_SEGMENT_SPECS
from onboard.errors import ConfigError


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


def random_tight_specs(rng: np.random.Generator, count: int) -> list[str]:
    """Two-segment tracks of tight bends: inner radii 4..6, turns of 90..180 degrees either way, 6..12
    pairs."""
    specs = []
    for _ in range(count):
        parts = []
        for _ in range(2):
            angle = int(rng.choice([-1, 1]) * rng.integers(6, 13) * 15)
            radius = float(np.round(rng.uniform(4.0, 6.0), 1))
            parts.append(f"{angle}@{radius:g}x{int(rng.integers(6, 13))}")
        specs.append(",".join(parts))
    return specs


def random_bend_specs(rng: np.random.Generator, count: int) -> list[str]:
    """Tracks of one tight bend after a 5-pair straight, inner radius 4..6: in turn an S of two opposite
    turns of 45..90 degrees, then a single turn of 90..180 degrees with a 6-pair straight after it,
    either way. Unlike random_tight_specs (two tight turns in a row, no lead-in) a policy that holds
    the line of a tight bend finishes them."""
    specs = []
    for i in range(count):
        sign, radius = int(rng.choice([-1, 1])), float(np.round(rng.uniform(4.0, 6.0), 1))
        if i % 2 == 0:
            angle = sign * int(rng.integers(3, 7)) * 15
            specs.append(f"0x5,{angle}@{radius:g},{-angle}@{radius:g}")
        else:
            angle = sign * int(rng.integers(6, 13)) * 15
            specs.append(f"0x5,{angle}@{radius:g},0x6")
    return specs


def random_chain_specs(rng: np.random.Generator, count: int, segments: int = 6) -> list[str]:
    """Long tracks of the paper's segments (turns of 0..90 degrees either way, radius 10), like the oval."""
    return [",".join(str(int(a)) for a in rng.choice(np.arange(-90, 91, 15), size=segments))
            for _ in range(count)]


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


# The "racing" set-up's added groups, all of random_tight_specs tracks (drawn from their own generator,
# so the randomised groups' tracks are those of "randomised" for the same seed).
TIGHT_GROUPS = (
    (0.125, "tight", "paper", 0.0, 0.0, 2.0),
    (0.125, "tight", "d435", 0.03, 0.1, 1.75),
)
TRACK_SETUPS = ("paper", "randomised", "racing")


def make_training_sims(config: TrainingSettings, noise: bool, seed: int,
                       conditions: str = "ideal") -> list[BatchSim]:
    """The simulators of a run: BatchSims (auto-reset on) whose robots together are config.num_envs.

    "paper": one simulator of the paper's training (two random paper segments per episode).
    "randomised": the robots split over RANDOMISED_GROUPS; "racing": over RANDOMISED_GROUPS and
    TIGHT_GROUPS, in proportion to their shares. `noise` turns on track noise (marker
    positions and angles displaced per episode) everywhere; `conditions` names the world conditions of
    every simulator (offline/world/conditions.py); config.finish is their finish rule.
    """
    common = dict(track_noise=noise, max_steps=config.max_steps, autoreset=True, conditions=conditions,
                  finish=config.finish)
    if config.tracks == "paper":
        return [BatchSim(config.num_envs, camera=config.camera, seed=seed, **common)]
    if config.tracks not in TRACK_SETUPS:
        raise ConfigError(f"unknown training track set-up {config.tracks!r} (expected one of {TRACK_SETUPS})")
    groups = RANDOMISED_GROUPS + (TIGHT_GROUPS if config.tracks == "racing" else ())
    total_share = sum(share for share, *_ in groups)
    rng, tight_rng = np.random.default_rng(seed), np.random.default_rng([seed, 1])
    counts = [int(share / total_share * config.num_envs) for share, *_ in groups]  # rounded down
    counts[0] += config.num_envs - sum(counts)
    sims = []
    for i, (count, (_, tracks, camera, noise_per_unit, dropout, width)) in enumerate(
        zip(counts, groups, strict=True)
    ):
        if count <= 0:
            continue
        model = replace(camera_model(camera), noise_per_unit=noise_per_unit, dropout=dropout)
        # Every randomised group draws both track lists, whichever it uses: a seed's tracks depend on it.
        if tracks == "tight":
            specs = random_tight_specs(tight_rng, 300)
        else:
            specs = {"paper": None, "other": random_track_specs(rng, 300),
                     "mixed": [*TWO_SEGMENT_SPECS, *random_track_specs(rng, 169)]}[tracks]
        sims.append(BatchSim(count, tracks=specs, track_assignment="random", camera=model, width=width,
                             seed=seed + 1000 * i, **common))
    return sims
