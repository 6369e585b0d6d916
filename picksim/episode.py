"""One episode: build a tote, then observe, segment, plan and pick until it is done."""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from picksim.bullet import BulletSim
from picksim.camera import camera_rig
from picksim.config import SceneConfig
from picksim.fusion import TopDownGrid
from picksim.observation import Observation, observe
from picksim.picking import PickConfig, PickOutcome, execute
from picksim.planner import Grasp, GraspPlanner
from picksim.robot import Arm, ArmConfig
from picksim.scene import Scene, build_scene
from picksim.segmenter import Segmenter


@dataclass(frozen=True)
class EpisodeRules:
    max_picks: int = 30
    max_misses_in_a_row: int = 3


@dataclass(frozen=True)
class Attempt:
    """One grasp attempt of an episode, with what the policy saw."""

    step: int
    grasp: Grasp | None
    outcome: PickOutcome | None  # None when the planner found no grasp
    observation: Observation
    bags_left: int
    timings: dict[str, float]  # seconds: observe (render + fuse), segment, plan

    def record(self) -> dict[str, Any]:
        return {"step": self.step, "grasp": None if self.grasp is None else vars(self.grasp),
                "outcome": None if self.outcome is None else self.outcome.to_dict(),
                "bags_left": self.bags_left, "timings": self.timings}


class PickCell:
    """A tote, two cameras and the arm in one simulation."""

    def __init__(self, sim: BulletSim, config: SceneConfig, seed: int,
                 arm_config: ArmConfig | None = None) -> None:
        self.scene: Scene = build_scene(sim, config, seed)
        self.arm = Arm(sim, arm_config or ArmConfig())
        self.cameras = camera_rig(config)
        self.grid = TopDownGrid.from_config(config)
        self.noise = self.scene.noise_rng()

    def observe(self) -> Observation:
        self.arm.park()
        return observe(self.scene.sim, self.cameras, self.grid, self.scene.instance_of_body,
                       self.noise)


def run_episode(sim: BulletSim, config: SceneConfig, seed: int, segmenter: Segmenter,
                planner: GraspPlanner, pick: PickConfig | None = None,
                rules: EpisodeRules | None = None) -> Iterator[Attempt]:
    """Yield every attempt of one episode: stop when empty, at max_picks or 3 misses in a row.

    After a miss the tote is unchanged and a deterministic planner would try the same grasp
    again, so the planner is told to skip the masks of the grasps that failed since the
    last pick.
    """
    pick, rules = pick or PickConfig(), rules or EpisodeRules()
    cell = PickCell(sim, config, seed)
    misses = 0
    failed: list[tuple[float, float]] = []
    for step in range(rules.max_picks):
        if not cell.scene.bags:
            return
        t0 = time.perf_counter()
        observation = cell.observe()
        t1 = time.perf_counter()
        prediction = segmenter.predict(observation)
        t2 = time.perf_counter()
        grasp = planner.plan(observation, prediction, tuple(failed))
        t3 = time.perf_counter()
        outcome = None if grasp is None else execute(cell.scene, cell.arm, grasp, pick)
        yield Attempt(step=step, grasp=grasp, outcome=outcome, observation=observation,
                      bags_left=len(cell.scene.bags),
                      timings={"observe": t1 - t0, "segment": t2 - t1, "plan": t3 - t2})
        missed = outcome is None or outcome.outcome == "miss"
        misses = misses + 1 if missed else 0
        if grasp is not None and missed:
            failed.append((grasp.x, grasp.y))
        elif not missed:
            failed.clear()
        if misses >= rules.max_misses_in_a_row:
            return
