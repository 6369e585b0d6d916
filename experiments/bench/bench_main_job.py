"""Wall time of the main job, `picksim run --model latent --p 0.9`, as a newcomer runs it.

    python experiments/bench/bench_main_job.py [--repeats 3] [--name bench_main_job]

Goal (issue 35): at most 120 s on 2 cores after the install. Each repeat runs the README's
command, unchanged (200 attempts, 2 workers, seed 0, the shipped weights), as a fresh
process into a fresh folder, so the time includes starting Python and the workers
importing torch; the machine should be otherwise idle. The repeats' records must be the
same, timings aside (said in the JSON). Writes experiments/results/NAME.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from picksim.errors import UsageError, run_script
from picksim.provenance import provenance, write_result

GOAL_S = 120.0
COMMAND = ["-m", "picksim.cli", "run", "--model", "latent", "--p", "0.9"]


def timed_run(out: Path) -> tuple[float, list[dict]]:
    """One run of the main job into `out`: its wall time and its records less timings."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, *COMMAND, "--out", str(out)],
                          capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode:
        raise UsageError(f"the main job failed: {done.stderr.strip().splitlines()[-1:]}")
    records = [json.loads(line) for line in (out / "records.jsonl").read_text().splitlines()]
    return wall, [{k: v for k, v in r.items() if k != "timings"} for r in records]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--name", default="bench_main_job")
    args = parser.parse_args()
    if args.repeats < 1:
        raise UsageError(f"--repeats must be at least 1, got {args.repeats}")
    walls, first = [], None
    tmp = Path(tempfile.mkdtemp(prefix="main-job-"))
    try:
        for i in range(args.repeats):
            wall, records = timed_run(tmp / str(i))
            print(f"repeat {i + 1}: {wall:.1f} s, {len(records)} records", flush=True)
            walls.append(wall)
            first = records if first is None else first
            if records != first:
                raise UsageError(f"repeat {i + 1}'s records differ from the first's")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    median = statistics.median(walls)
    result = {**provenance(), "job": "picksim run --model latent --p 0.9",
              "wall_s": [round(w, 1) for w in walls], "median_s": round(median, 1),
              "records": len(first), "records_identical": True, "goal_s": GOAL_S,
              "meets_goal": median <= GOAL_S}
    markdown = ("| job | repeats | wall s (each) | median | goal |\n|---|---|---|---|---|\n"
                f"| `{result['job']}` | {args.repeats} | "
                f"{', '.join(f'{w:.1f}' for w in walls)} | {median:.1f} s | "
                f"<= {GOAL_S:.0f} s: {'met' if result['meets_goal'] else 'not met'} |\n\n"
                f"Commit {result['commit']}, {result['machine']}; made by "
                f"`{result['command']}`.\n")
    write_result(args.name, result, markdown)


if __name__ == "__main__":
    run_script(main, "bench_main_job.py")
