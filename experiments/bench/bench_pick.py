"""Grasp attempts per second with the oracle, on one core: simulation, rendering, planning.

    python experiments/bench/bench_pick.py [--grasps 100]
        [--json experiments/results/bench_pick.json]

Goal (issue 3): at least 2 attempts per second per core (no model in the loop). Runs the
`picksim run` harness with one worker; the wall time includes building each episode's tote.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from picksim.bench.harness import RunSpec, run
from picksim.errors import run_script
from picksim.provenance import provenance

GOAL_PER_CORE = 2.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--grasps", type=int, default=100)
    parser.add_argument("--json", default="experiments/results/bench_pick.json")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        summary = run(RunSpec(model="oracle", grasps=args.grasps, seed=1), Path(tmp),
                      workers=1, progress=False)
        wall = time.perf_counter() - start
    rate = summary["attempts"] / wall
    result = {**provenance(), "attempts": summary["attempts"], "episodes": summary["episodes"],
              "wall_s": round(wall, 2), "attempts_per_s_per_core": round(rate, 3),
              "goal_per_core": GOAL_PER_CORE, "meets_goal": rate >= GOAL_PER_CORE,
              "mean_phase_s": summary["mean_phase_s"]}
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    run_script(main, "bench_pick.py")
