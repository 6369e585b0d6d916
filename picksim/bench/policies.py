"""The policies the benchmark plays (`picksim.bench.policy.Policy`): the planner on a
segmenter's masks, and a random baseline. The learned grasp policy is in
`picksim.bench.learned_policy`; `picksim.bench.registry.make_policy` builds any of them
by name, and `picksim.bench.harness` plays and scores them.

`SegmentationPolicy` is what `picksim run` measures: on the oracle's masks the best a
mask-based policy can do, on MaskRCNN's or a latent model's what those masks cost.
`RandomPolicy` (a uniform pose over the action space, every cup open) is the floor any
learned policy must clear.
"""

from __future__ import annotations

import time

from picksim.bench.diagnosis import attempt_truth
from picksim.bench.env import TotePickEnv
from picksim.bench.policy import Avoid, Decision
from picksim.bench.segmenter import Segmenter
from picksim.robot.gripper import CUPS, Grasp
from picksim.robot.planner import GraspPlanner
from picksim.seeds import child_rng
from picksim.sim.observation import Observation


class SegmentationPolicy:
    """Observation -> masks (the segmenter) -> grasp (the planner), skipping the masks of
    the places to avoid."""

    def __init__(self, segmenter: Segmenter, planner: GraspPlanner) -> None:
        self.segmenter, self.planner = segmenter, planner

    def reset(self, tote_seed: int) -> None:
        pass  # a segmenter draws its samples from the image itself (inference.image_seed)

    def act(self, observation: Observation, avoid: Avoid, env: TotePickEnv) -> Decision:
        t0 = time.perf_counter()
        prediction = self.segmenter.predict(observation)
        t1 = time.perf_counter()
        grasp = self.planner.plan(observation, prediction, avoid)
        return Decision(grasp, {"segment": t1 - t0, "plan": time.perf_counter() - t1},
                        attempt_truth(observation, prediction, grasp))


class RandomPolicy:
    """A uniform pose over the env's action space, every cup open. Its draws follow the
    seed of the tote it acts on."""

    def __init__(self, seed: int = 0) -> None:
        self.seed, self.rng = seed, child_rng(seed)

    def reset(self, tote_seed: int) -> None:
        self.rng = child_rng(self.seed, tote_seed)

    def act(self, observation: Observation, avoid: Avoid, env: TotePickEnv) -> Decision:
        space = env.action_space["pose"]
        x, y, yaw = (float(v) for v in self.rng.uniform(space.low, space.high)
                     .astype(space.dtype))
        return Decision(Grasp(x=x, y=y, yaw=yaw, cups=(True,) * CUPS))
