"""Choosing the policy to export: the greedy policy on the validation tracks, and the selection rule.

Every `validate_every` episodes (and at the end) the greedy policy drives VALIDATION_GROUPS; the
exported policy is the one with the best mean finish rate so far, a later one winning a tie
(PolicySelection). The groups' tracks are unlike the evaluation's tables: their own seed, long chains
of paper segments instead of the oval, random tight S-bends and single bends instead of the named S-bends
and hairpins.
With `validation_patience` K > 0 a run stops once K validations in a row have not beaten a best of at
least `early_stop_min_score` (PolicySelection.stale).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from torch import nn

from offline.learning.agents import Agent
from offline.learning.training_tracks import random_bend_specs, random_chain_specs, random_track_specs
from offline.world.camera import camera_model
from offline.world.sim import BatchSim
from offline.world.track import TWO_SEGMENT_SPECS

# (name, tracks, camera, detection noise per unit, dropout, width, track noise, world conditions);
# VALIDATION_ROBOTS robots each, starts L / C / R in turn. Track noise None: the run's own (--noise).
VALIDATION_GROUPS = (
    ("long chains", "chains", "paper", 0.0, 0.0, 2.0, None, "ideal"),
    ("other geometry", "other", "paper", 0.0, 0.0, 2.0, None, "ideal"),
    ("dropout 0.3", "paper", "paper", 0.0, 0.3, 2.0, None, "ideal"),
    ("width 1.5", "other", "paper", 0.0, 0.0, 1.5, None, "ideal"),
    ("d435, noise 0.05, dropout 0.2", "paper", "d435", 0.05, 0.2, 2.0, None, "ideal"),
    ("tight bends", "bends", "paper", 0.0, 0.0, 2.0, None, "ideal"),
    ("width 1.5, track noise", "paper", "paper", 0.0, 0.0, 1.5, True, "ideal"),
    ("random conditions", "paper", "paper", 0.0, 0.0, 2.0, None, "random"),
)
VALIDATION_ROBOTS = 48
VALIDATION_SEED = 20_260_000
VALIDATION_MAX_STEPS = 1500


def make_validation_sims(noise: bool, finish: str = "seen") -> list[BatchSim]:
    """One BatchSim (auto-reset off) per validation group; `noise` is the run's track noise, `finish`
    its finish rule (racing: "line", offline/learning/racing.py)."""
    rng = np.random.default_rng(VALIDATION_SEED)
    sims = []
    for _, tracks, camera, noise_per_unit, dropout, width, track_noise, world in VALIDATION_GROUPS:
        # Every group draws all four track lists, whichever it uses: the groups' tracks depend on it.
        specs = {"chains": random_chain_specs(rng, VALIDATION_ROBOTS),
                 "other": random_track_specs(rng, VALIDATION_ROBOTS),
                 "paper": list(rng.choice(TWO_SEGMENT_SPECS, VALIDATION_ROBOTS)),
                 "bends": random_bend_specs(rng, VALIDATION_ROBOTS)}[tracks]
        model = replace(camera_model(camera), noise_per_unit=noise_per_unit, dropout=dropout)
        sims.append(BatchSim(VALIDATION_ROBOTS, tracks=specs, starts=["L", "C", "R"],
                             track_noise=noise if track_noise is None else track_noise, camera=model,
                             width=width, max_steps=VALIDATION_MAX_STEPS, autoreset=False, conditions=world,
                             finish=finish))
    return sims


def validate(agent: Agent, angular_velocity: Callable, sims: list[BatchSim]) -> dict[str, float]:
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


@dataclass
class PolicySelection:
    """The policy to export: the best validated so far, or (nothing validated yet) the current one.

    `record` is the checkpoint's "selection": rule "best validation", the chosen episode, its
    validation result and the history of [episode, score] of every validation; None: rule "last".
    """

    policy_state: dict | None = None  # the chosen policy's state_dict; None: the current policy
    record: dict | None = None

    @classmethod
    def from_checkpoint(cls, checkpoint: dict) -> PolicySelection:
        """The selection a resumed run continues from."""
        record = checkpoint.get("selection", {})
        if record.get("rule") != "best validation":
            return cls()
        return cls(checkpoint["policy_state"], record)

    def consider(self, policy: nn.Module, episode: int, result: dict[str, float]) -> None:
        """Keep `policy` (after `episode` episodes) when its validation score is at least the best's."""
        history = [*(self.record or {}).get("history", []), [episode, result["score"]]]
        if self.record is None or result["score"] >= self.record["validation"]["score"]:
            self.policy_state = {k: v.clone() for k, v in policy.state_dict().items()}
            self.record = {"rule": "best validation", "episode": episode, "validation": result}
        self.record["history"] = history

    def stale(self, patience: int, min_score: float = 0.0) -> bool:
        """The best score before the last `patience` validations is at least `min_score` and none of them
        beat it (never, for patience 0)."""
        scores = [score for _, score in (self.record or {}).get("history", [])]
        if patience <= 0 or len(scores) <= patience:
            return False
        best_before = max(scores[:-patience])
        return best_before >= min_score and max(scores[-patience:]) <= best_before
