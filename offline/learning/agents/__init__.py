"""The learning agents, one file per algorithm (dqn.py, td3.py), and their one registry.

ALGORITHMS maps an algorithm's name ("td3", "dqn": `racer train --algo`, a checkpoint's and a policy
file's algorithm) to its Algorithm record (common.py): the hyperparameter dataclass, the agent class,
the presets, the exported module's builder and the action -> angular velocity mapping.
"""

from __future__ import annotations

from offline.learning.agents import dqn, td3
from offline.learning.agents.common import Agent, Algorithm, TrainingSettings

ALGORITHMS: dict[str, Algorithm] = {algorithm.name: algorithm for algorithm in (td3.ALGORITHM, dqn.ALGORITHM)}

__all__ = ["ALGORITHMS", "Agent", "Algorithm", "TrainingSettings", "dqn", "td3"]
