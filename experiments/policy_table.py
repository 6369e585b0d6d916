"""What a grasp policy in the env must beat: the baseline policies on fixed seeds, with
mean reward, single-pick, double-pick (Wilson) and miss rates.

    python experiments/policy_table.py [--steps 500] [--seed 0] [--workers 2]
        [--cell FILE] [--policies random oracle maskrcnn latent-p0.9 learned]

`random`: a uniform pose over the action space, every cup open; `learned`: the shipped
grasp-quality net (`picksim.bench.learned_policy`, trained by
experiments/release/train_grasp_policy.py on seed 101's totes, so seed 0's are held out), which
never sees a mask; the others the benchmark's planner on a segmenter's masks
(`picksim.bench.policies.SegmentationPolicy`; the oracle's masks are the ground truth, the
best a mask-based policy does). Each plays whole episodes by `picksim run`'s loop and
rules (30 attempts at most, three misses in a row end a tote) through the env's own step,
so its reward is the env's (+1 a single pick, -5 a double, 0 a miss). Writes
experiments/results/policy_table.{json,md}.
"""

from __future__ import annotations

import argparse
import functools

from tqdm import tqdm

from picksim.bench.harness import play, score
from picksim.bench.learned_policy import LearnedGraspPolicy
from picksim.bench.policies import RandomPolicy
from picksim.bench.policy import Rules
from picksim.bench.registry import make_policy
from picksim.bench.results import rate_text
from picksim.bench.runspec import RunSpec
from picksim.errors import run_script
from picksim.protocol import NAMED_RUNS, PROTOCOL_VERSION
from picksim.provenance import provenance, repository_path, write_result
from picksim.robot.cell import CellConfig


def factory(name: str, seed: int):
    if name == "random":
        return functools.partial(RandomPolicy, seed)
    if name == "learned":
        return LearnedGraspPolicy
    return functools.partial(make_policy, RunSpec.from_fields(seed=seed, **NAMED_RUNS[name]))


def table(rows: list[dict]) -> str:
    """The policies' rows as Markdown (README quotes it through figures.py)."""
    lines = ["| policy | attempts | mean reward (95 % CI) | single picks | double picks (95 % "
             "CI) | misses | sealed cups per lift |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lo, hi = r["reward_ci95"]
        cups = "-" if r["mean_sealed_cups"] is None else f"{r['mean_sealed_cups']:.2f}"
        lines.append(f"| {r['policy']} | {r['attempts']} | {r['mean_reward']:.3f} [{lo:.3f}, "
                     f"{hi:.3f}] | {100 * r['single_rate']:.1f} % | {r['double_picks']} = "
                     f"{rate_text(r)} | {100 * r['miss_rate']:.1f} % | {cups} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cell", help="JSON file of CellConfig overrides (a named cell)")
    parser.add_argument("--policies", nargs="+",
                        default=["random", "oracle", "maskrcnn", "latent-p0.9", "learned"],
                        choices=["random", "learned", *sorted(NAMED_RUNS)])
    args = parser.parse_args()
    cell = CellConfig.load(args.cell) if args.cell else CellConfig()
    rows = []
    for name in args.policies:
        records = []
        with tqdm(total=args.steps, unit="attempt", desc=name) as bar:
            for episode in play(factory(name, args.seed), args.steps, Rules(seed=args.seed),
                                cell=cell, workers=args.workers):
                records += episode
                bar.update(len(episode))
        rows.append({"policy": name, **score(records)})
    result = {**provenance(), "protocol": PROTOCOL_VERSION, "seed": args.seed,
              "cell": repository_path(args.cell) if args.cell else "the protocol's",
              "rows": rows}
    md = ["# Baseline policies in the env", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}); the "
          f"protocol's tote, {result['cell']} cell, seed {args.seed}, shipped weights; "
          "reward +1 a single pick, -5 a double, 0 a miss.", "", table(rows)]
    write_result("policy_table", result, "\n".join(md))


if __name__ == "__main__":
    run_script(main, "policy_table.py")
