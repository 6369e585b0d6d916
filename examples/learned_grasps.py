"""The shipped learned grasp policy beside the planner on MaskRCNN's masks, on totes its
training never saw (it was trained on seed 101's; these are seed 0's).

    python -m examples.learned_grasps [--steps 60] [--workers 2]

The learned policy reads only the colour and height images: a fully convolutional net
scores every placement of the cup grid, and the policy takes the one with the most cups
expected to open (`picksim.bench.learned_policy`). Train your own with
`python experiments/release/train_grasp_policy.py --data DIR --out DIR` and pass its weights:
`functools.partial(LearnedGraspPolicy, "OUT/weights.pt")`.
"""

from __future__ import annotations

import argparse
import functools

from picksim.bench.harness import play, score
from picksim.bench.learned_policy import LearnedGraspPolicy
from picksim.bench.policy import Rules
from picksim.bench.registry import make_policy
from picksim.bench.runspec import RunSpec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=60, help="attempts per policy, at least")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    for name, factory in (("learned", LearnedGraspPolicy),
                          ("maskrcnn + planner",
                           functools.partial(make_policy, RunSpec(model="maskrcnn")))):
        records = [r for tote in play(factory, args.steps, Rules(seed=0), workers=args.workers)
                   for r in tote]
        row = score(records)
        print(f"{name}: {row['attempts']} attempts, single {100 * row['single_rate']:.1f} %, "
              f"double {row['double_picks']} ({100 * row['dpr']:.1f} %), "
              f"misses {100 * row['miss_rate']:.1f} %, sealed cups {row['mean_sealed_cups']}")


if __name__ == "__main__":
    main()
