"""Grasp attempts per second with the oracle, on one core: simulation, rendering, planning.

    python experiments/bench_pick.py [--episodes 6] [--json experiments/results/bench_pick.json]

Goal (issue 3): at least 2 attempts per second per core (no model in the loop).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from oracle_pick import episode_records, summarize  # noqa: E402
from provenance import provenance  # noqa: E402

GOAL_PER_CORE = 2.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--json", default="experiments/results/bench_pick.json")
    args = parser.parse_args()
    start = time.perf_counter()
    records = [r for seed in range(args.episodes) for r in episode_records(seed)]
    wall = time.perf_counter() - start
    rate = len(records) / wall
    summary = summarize(records)
    result = {**provenance(), "episodes": args.episodes, "attempts": len(records),
              "wall_s": round(wall, 2), "attempts_per_s_per_core": round(rate, 3),
              "goal_per_core": GOAL_PER_CORE, "meets_goal": rate >= GOAL_PER_CORE,
              "mean_phase_s": summary["mean_phase_s"],
              "note": "wall includes building each episode's tote (drop and settle)"}
    out = Path(args.json)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
