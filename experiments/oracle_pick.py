"""The physics floor: ground-truth masks, the default planner, default scenes.

    python experiments/oracle_pick.py [--attempts 300] [--workers 2] [--seed 0]
        [--json experiments/results/oracle_pick.json]

Runs whole episodes (seeded 0, 1, 2, ...) until at least `--attempts` grasp attempts,
and writes the robot table (double-pick rate with its Wilson interval, sealed cups per
lifted grasp, misses by reason) and where the time of an attempt goes.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from provenance import provenance  # noqa: E402

from picksim.bullet import BulletSim  # noqa: E402
from picksim.config import SceneConfig  # noqa: E402
from picksim.episode import run_episode  # noqa: E402
from picksim.planner import GraspPlanner  # noqa: E402
from picksim.segmenter import OracleSegmenter  # noqa: E402
from picksim.stats import mean_interval, wilson_interval  # noqa: E402


def episode_records(seed: int) -> list[dict]:
    config = SceneConfig()
    with BulletSim(config.time_step) as sim:
        start = time.perf_counter()
        records = []
        for attempt in run_episode(sim, config, seed, OracleSegmenter(), GraspPlanner()):
            records.append({"seed": seed, **attempt.record()})
        if records:
            records[0]["episode_wall_s"] = time.perf_counter() - start
        return records


def summarize(records: list[dict]) -> dict:
    outcomes = [r["outcome"] for r in records]
    attempts = len(records)
    doubles = sum(o is not None and o["outcome"] == "double" for o in outcomes)
    singles = sum(o is not None and o["outcome"] == "single" for o in outcomes)
    misses = attempts - doubles - singles
    sealed = [o["sealed_cups"] for o in outcomes if o is not None and o["lifted"]]
    mean, lo, hi = mean_interval(sealed)
    reasons = Counter("no_grasp" if o is None else o["failure"] for o in outcomes
                      if o is None or o["outcome"] == "miss")
    cups = Counter(c["reason"] for o in outcomes if o is not None for c in o["cups"] if c["open"])
    phases: Counter = Counter()
    for r in records:
        phases.update(r["timings"])
        if r["outcome"] is not None:
            phases.update({f"pick_{k}": v for k, v in r["outcome"]["timings"].items()
                           if k != "total"})
    return {"attempts": attempts, "singles": singles, "double_picks": doubles,
            "misses": misses, "dpr": doubles / attempts,
            "dpr_ci95": list(wilson_interval(doubles, attempts)),
            "mean_sealed_cups": mean, "sealed_cups_ci95": [lo, hi],
            "miss_reasons": dict(reasons), "open_cup_results": dict(cups),
            "mean_phase_s": {k: v / attempts for k, v in sorted(phases.items())}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--attempts", type=int, default=300)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default="experiments/results/oracle_pick.json")
    args = parser.parse_args()
    start = time.perf_counter()
    records: list[dict] = []
    seed = args.seed
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        while len(records) < args.attempts:
            batch = list(range(seed, seed + 2 * args.workers))
            seed += len(batch)
            for episode in pool.map(episode_records, batch):
                records.extend(episode)
            print(f"{len(records)} attempts after {seed - args.seed} episodes", flush=True)
    wall = time.perf_counter() - start
    summary = summarize(records)
    result = {**provenance(), "episodes": seed - args.seed, "wall_s": round(wall, 1),
              "attempts_per_s": round(len(records) / wall, 3), **summary}
    out = Path(args.json)
    out.write_text(json.dumps(result, indent=2) + "\n")
    out.with_suffix(".jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    lo, hi = summary["dpr_ci95"]
    s_lo, s_hi = summary["sealed_cups_ci95"]
    md = ["# Oracle picking: the physics floor", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']})", "",
          "| model | attempts | double pick rate (95 % CI) | avg sealed cups (95 % CI) | "
          "singles | misses |", "|---|---|---|---|---|---|",
          f"| oracle | {summary['attempts']} | {100 * summary['dpr']:.2f} % "
          f"[{100 * lo:.2f}, {100 * hi:.2f}] | {summary['mean_sealed_cups']:.2f} "
          f"[{s_lo:.2f}, {s_hi:.2f}] | {summary['singles']} | {summary['misses']} |", "",
          f"Misses by reason: {summary['miss_reasons']}", "",
          f"Open cups by seal-test result: {summary['open_cup_results']}", "",
          f"{result['episodes']} episodes, {result['wall_s']} s wall with {args.workers} "
          f"workers ({result['attempts_per_s']} attempts/s).", "",
          "Mean seconds per attempt, by phase: " + ", ".join(
              f"{k} {v:.4f}" for k, v in summary["mean_phase_s"].items())]
    out.with_suffix(".md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
