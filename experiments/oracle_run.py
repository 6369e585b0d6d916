"""The physics floor: `picksim run --model oracle` on default scenes, written down.

    python experiments/oracle_run.py [--grasps 500] [--workers 2] [--out runs/oracle]

Runs (or resumes) the oracle run through the same harness as `picksim run`, then writes
experiments/results/oracle_run.{json,md}: the robot table, misses by reason, the wall
time and where the time of an attempt goes.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path

from picksim.bench.harness import RunSpec, run
from picksim.bench.results import format_table, read_records
from picksim.errors import run_script
from picksim.provenance import provenance


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--grasps", type=int, default=500)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="runs/oracle")
    parser.add_argument("--json", default="experiments/results/oracle_run.json")
    args = parser.parse_args()
    start = time.perf_counter()
    summary = run(RunSpec(model="oracle", grasps=args.grasps), Path(args.out),
                  workers=args.workers)
    wall = time.perf_counter() - start
    records, _ = read_records(Path(args.out) / "records.jsonl")
    cups = Counter(c["reason"] for r in records for c in r["cups"] if c["open"])
    result = {**provenance(), "workers": args.workers, "wall_s": round(wall, 1),
              "attempts_per_s": round(summary["attempts"] / wall, 3),
              "open_cup_results": dict(cups), **summary}
    out = Path(args.json)
    out.write_text(json.dumps(result, indent=2) + "\n")
    phases = ", ".join(f"{k} {v:.3f}" for k, v in summary["mean_phase_s"].items())
    md = ["# Oracle run: the physics floor", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']})", "",
          format_table([summary]), "",
          f"{summary['episodes']} episodes, {result['wall_s']} s wall with {args.workers} "
          f"workers ({result['attempts_per_s']} attempts/s).", "",
          f"Misses by reason: {summary['miss_reasons']}", "",
          f"Open cups by seal-test result: {dict(cups)}", "",
          f"Mean seconds per attempt, by phase (pick phases inside `attempt`): {phases}"]
    out.with_suffix(".md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    run_script(main, "oracle_run.py")
