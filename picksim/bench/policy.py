"""The one interface of whatever picks the grasps: a segmenter with the planner, the
learned grasp policy, a random baseline, or a user's own.

A policy is told each new tote's seed (`reset`: a policy that draws at random draws from
it, so records do not depend on which worker played the tote) and asked for a grasp on
each observation (`act`), given the places of the grasps that failed since the last pick
(`avoid`: after a miss the tote is unchanged, and a deterministic policy would try the
same grasp again) and the env (for what only the cell knows, as the action space). It
answers with a `Decision`: the grasp (None: it refuses, an attempt with every valve
closed), the seconds its phases took, and what it knows of its masks for the records
(`picksim.bench.diagnosis.attempt_truth`; empty without masks). The episode loop that
plays policies is `picksim.bench.harness.play_episode`, the only one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from picksim.robot.gripper import CUPS, Grasp
from picksim.sim.observation import Observation

if TYPE_CHECKING:
    from picksim.bench.env import TotePickEnv

Avoid = tuple[tuple[float, float], ...]
Action = dict[str, np.ndarray]


@dataclass(frozen=True)
class Decision:
    """A policy's answer to one observation."""

    grasp: Grasp | None
    timings: dict[str, float] = field(default_factory=dict)
    truth: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Rules:
    """How an episode is played: its totes' seeds follow from `seed`, at most `max_picks`
    attempts, and `max_misses_in_a_row` misses end it (the defaults are `picksim run`'s)."""

    seed: int = 0
    max_picks: int = 30
    max_misses_in_a_row: int = 3


class Policy(Protocol):
    def reset(self, tote_seed: int) -> None: ...

    def act(self, observation: Observation, avoid: Avoid, env: TotePickEnv) -> Decision: ...


def grasp_action(grasp: Grasp | None) -> Action:
    """The env action of a grasp; no grasp is an attempt with every valve closed (a miss)."""
    if grasp is None:
        return {"pose": np.zeros(3, np.float32), "cups": np.zeros(CUPS, np.int8)}
    return {"pose": np.array([grasp.x, grasp.y, grasp.yaw], np.float32),
            "cups": np.array(grasp.cups, np.int8)}
