"""Throughput of the gymnasium env for grasp policies: steps per second in one process and
in two (gymnasium.make_vec(..., vectorization_mode="async"), an AsyncVectorEnv), and the
share of the time one process spends in reset (building and settling a tote).

    python experiments/bench/bench_env.py [--steps 120] [--seed 0]

The policy is random and seeded: a pose drawn uniformly over the tote, every cup open.
Writes experiments/results/bench_env.{json,md}.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import picksim  # noqa: F401  (registers picksim/TotePick-v0)
from picksim.errors import run_script
from picksim.protocol import PROTOCOL_VERSION
from picksim.provenance import provenance, write_result
from picksim.robot.gripper import CUPS

ENV = "picksim/TotePick-v0"


def random_action(space: gym.spaces.Dict, rng: np.random.Generator) -> dict[str, np.ndarray]:
    pose = space["pose"]
    return {"pose": rng.uniform(pose.low, pose.high).astype(np.float32),
            "cups": np.ones(CUPS, np.int8)}


def one_process(steps: int, seed: int) -> dict:
    """Steps per second of one env, and the share of the wall time spent in reset."""
    env = gym.make(ENV)
    rng = np.random.default_rng(seed)
    reset_s, done, episode = 0.0, 0, 0
    start = time.perf_counter()
    while done < steps:
        t = time.perf_counter()
        env.reset(seed=seed + episode)
        reset_s += time.perf_counter() - t
        episode += 1
        finished = False
        while not finished and done < steps:
            _, _, terminated, truncated, _ = env.step(random_action(env.action_space, rng))
            finished = terminated or truncated
            done += 1
    wall = time.perf_counter() - start
    env.close()
    return {"processes": 1, "steps": done, "episodes": episode, "wall_s": wall,
            "steps_per_s": done / wall, "reset_share": reset_s / wall}


def two_processes(steps: int, seed: int) -> dict:
    """Steps per second of two envs stepped together in worker processes (autoreset)."""
    envs = gym.make_vec(ENV, num_envs=2, vectorization_mode="async")
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    envs.reset(seed=[seed, seed + 1])
    done = 0
    while done < steps:
        actions = [random_action(envs.single_action_space, rng) for _ in range(2)]
        envs.step({k: np.stack([a[k] for a in actions]) for k in ("pose", "cups")})
        done += 2
    wall = time.perf_counter() - start
    envs.close()
    return {"processes": 2, "steps": done, "wall_s": wall, "steps_per_s": done / wall,
            "reset_share": None}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=120)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rows = [one_process(args.steps, args.seed), two_processes(args.steps, args.seed)]
    for row in rows:
        print(row, flush=True)
    result = {**provenance(), "protocol": PROTOCOL_VERSION, "steps": args.steps,
              "seed": args.seed, "rows": rows,
              "target": "at least 2 steps per second per core"}
    md = ["# Env throughput", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}); protocol "
          f"{PROTOCOL_VERSION}, a random pose with every cup open, {args.steps}+ steps, seed "
          f"{args.seed}; two processes: `gym.make_vec(..., vectorization_mode=\"async\")` "
          "with autoreset, start-up included.", "",
          "| processes | steps | steps / s | steps / s per process | share in reset |",
          "|---|---|---|---|---|"]
    for r in rows:
        share = "-" if r["reset_share"] is None else f"{100 * r['reset_share']:.0f} %"
        md.append(f"| {r['processes']} | {r['steps']} | {r['steps_per_s']:.2f} | "
                  f"{r['steps_per_s'] / r['processes']:.2f} | {share} |")
    write_result("bench_env", result, "\n".join(md))
    return 0


if __name__ == "__main__":
    run_script(main, "bench_env.py")
