"""Grasp policies in the gymnasium env, and the score that compares them on fixed seeds.

A policy is an object with `reset(tote_seed)` (a new tote, and its seed: a policy that
draws seeds its draws from it, so records do not depend on which worker played the
tote), `act(observation, env) -> action` (the
env's action dict, from the env's observation dict; `env` is the unwrapped
`TotePickEnv`, for policies that read what only the cell knows, as the oracle does) and
`observe(action, outcome)` (what that action did). `score_policy` plays whole episodes
of fixed seeds, the same rules as `picksim run` (at most 30 attempts, three misses in a
row end the tote), on any number of worker processes with the same records.

The baselines: `RandomPolicy` (a uniform pose over the action space, every cup open) and
`PlannerPolicy` (the benchmark's planner on a segmenter's masks: on the oracle's, the
best a mask-based policy can do; on MaskRCNN's or the latent's, what `picksim run`
measures).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from typing import Any, Protocol

import numpy as np

from picksim.bench.env import TotePickEnv
from picksim.bench.harness import episode_seed, grasp_action, grasp_policy
from picksim.bench.runspec import RunSpec
from picksim.bench.stats import mean_interval, wilson_interval
from picksim.config import SceneConfig
from picksim.errors import UsageError
from picksim.robot.cell import CellConfig
from picksim.robot.gripper import CUPS
from picksim.seeds import child_rng
from picksim.workers import LOCAL, Backend, ordered_map

Action = dict[str, np.ndarray]


class Policy(Protocol):
    def reset(self, tote_seed: int) -> None: ...

    def act(self, observation: dict[str, np.ndarray], env: TotePickEnv) -> Action: ...

    def observe(self, action: Action, outcome: dict[str, Any]) -> None: ...


class RandomPolicy:
    """A uniform pose over the env's action space, every cup open: the floor any learned
    policy must clear. Its draws follow the seed of the tote it acts on."""

    def __init__(self, seed: int = 0) -> None:
        self.seed, self.rng = seed, child_rng(seed)

    def reset(self, tote_seed: int) -> None:
        self.rng = child_rng(self.seed, tote_seed)

    def act(self, observation: dict[str, np.ndarray], env: TotePickEnv) -> Action:
        pose = env.action_space["pose"]
        return {"pose": self.rng.uniform(pose.low, pose.high).astype(np.float32),
                "cups": np.ones(CUPS, np.int8)}

    def observe(self, action: Action, outcome: dict[str, Any]) -> None:
        pass


class SkipsFailedPlaces:
    """What `picksim run` does after a miss, for a policy to inherit: the tote is
    unchanged, so the places of the grasps that failed since the last pick are kept in
    `failed`, for the policy to avoid."""

    failed: list[tuple[float, float]]

    def reset(self, tote_seed: int) -> None:
        self.failed = []

    def observe(self, action: Action, outcome: dict[str, Any]) -> None:
        if outcome["outcome"] != "miss":
            self.failed.clear()
        elif action["cups"].any():  # a planned grasp that failed (not a refusal)
            self.failed.append((float(action["pose"][0]), float(action["pose"][1])))


class PlannerPolicy(SkipsFailedPlaces):
    """The benchmark's planner on a segmenter's masks, as `picksim run` plays it."""

    def __init__(self, spec: RunSpec, threads: int | None = None) -> None:
        self.inner = grasp_policy(spec, threads)
        self.failed = []

    def act(self, observation: dict[str, np.ndarray], env: TotePickEnv) -> Action:
        grasp, _, _ = self.inner(env.observation, tuple(self.failed))
        return grasp_action(grasp)


@dataclasses.dataclass(frozen=True)
class Rules:
    """How episodes are played and scored (the defaults are `picksim run`'s)."""

    seed: int = 0
    max_picks: int = 30
    max_misses_in_a_row: int = 3


def play_episode(env: TotePickEnv, policy: Policy, episode: int, rules: Rules
                 ) -> list[dict[str, Any]]:
    """One tote, played until it is empty, max_picks, or the misses rule: a record per
    attempt (the outcome, the reward, the sealed cups)."""
    tote_seed = episode_seed(rules.seed, episode)
    observation, _ = env.reset(seed=tote_seed)
    policy.reset(tote_seed)
    records, misses = [], 0
    for step in range(rules.max_picks):
        action = policy.act(observation, env)
        observation, reward, terminated, truncated, info = env.step(action)
        outcome = info["outcome"]
        policy.observe(action, outcome)
        misses = misses + 1 if outcome["outcome"] == "miss" else 0
        records.append({"episode": episode, "step": step, "outcome": outcome["outcome"],
                        "reward": float(reward), "sealed_cups": outcome["sealed_cups"],
                        "lifted": list(outcome["lifted"]), "failure": outcome["failure"]})
        if terminated or truncated or misses >= rules.max_misses_in_a_row:
            break
    return records


_worker: dict[str, Any] = {}


def _init(make_policy: Callable[[], Policy], scene: SceneConfig, cell: CellConfig,
          rules: Rules) -> None:
    _worker.update(env=TotePickEnv(scene, cell), policy=make_policy(), rules=rules)


def _play(episode: int) -> list[dict[str, Any]]:
    return play_episode(_worker["env"], _worker["policy"], episode, _worker["rules"])


def play(make_policy: Callable[[], Policy], steps: int, rules: Rules = Rules(),
         scene: SceneConfig | None = None, cell: CellConfig | None = None, workers: int = 1,
         backend: Backend = LOCAL) -> Iterator[list[dict[str, Any]]]:
    """Episodes 0, 1, ... of `make_policy()`'s policy (a picklable factory: each worker
    builds its own), in order, until at least `steps` attempts."""
    if steps < 1:
        raise UsageError(f"steps must be at least 1, got {steps}")
    made = 0
    for records in ordered_map(_play, range(10**9), _init,
                               (make_policy, scene or SceneConfig(), cell or CellConfig(),
                                rules), workers, backend):
        yield records
        made += len(records)
        if made >= steps:
            return


def score(records: list[dict[str, Any]]) -> dict[str, Any]:
    """A policy's row: mean reward (t interval), single, double (Wilson) and miss rates,
    sealed cups per lift."""
    n = len(records)
    outcomes = [r["outcome"] for r in records]
    reward, reward_lo, reward_hi = mean_interval([r["reward"] for r in records])
    cups, cups_lo, cups_hi = mean_interval([r["sealed_cups"] for r in records if r["lifted"]])
    doubles = outcomes.count("double")
    return {"attempts": n, "episodes": len({r["episode"] for r in records}),
            "mean_reward": reward, "reward_ci95": [reward_lo, reward_hi],
            "single_rate": outcomes.count("single") / n, "double_picks": doubles,
            "dpr": doubles / n, "dpr_ci95": list(wilson_interval(doubles, n)),
            "miss_rate": outcomes.count("miss") / n,
            "mean_sealed_cups": None if math.isnan(cups) else cups,
            "sealed_cups_ci95": None if math.isnan(cups) else [cups_lo, cups_hi]}
