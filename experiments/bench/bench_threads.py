"""Threads a user controls: a 30-attempt MaskRCNN run with one worker, on an idle machine
and with one core kept busy by another process, at 1 torch thread (the default) and at 2
(what a worker took before, the core count over the workers).

    python experiments/bench/bench_threads.py [--grasps 30]

Two threads on a machine whose other core is busy fight that core's process: torch's
threads spin-wait for each other. Writes experiments/results/bench_threads.{json,md}.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from picksim.bench.harness import RunSpec, run
from picksim.bench.results import read_records
from picksim.errors import run_script
from picksim.provenance import provenance, write_result

BUSY = "while True: pass"  # one core's worth of someone else's work


def timed_run(grasps: int, threads: int, busy: bool, folder: Path) -> dict:
    """One MaskRCNN run's wall time and median predict time, with or without a busy core."""
    spinner = subprocess.Popen([sys.executable, "-c", BUSY]) if busy else None
    try:
        start = time.perf_counter()
        summary = run(RunSpec(model="maskrcnn", grasps=grasps, seed=0), folder, workers=1,
                      progress=False, threads=threads)
        wall = time.perf_counter() - start
    finally:
        if spinner is not None:
            spinner.kill()
            spinner.wait()
    records, _ = read_records(folder / "records.jsonl")
    return {"threads": threads, "other_core": "busy" if busy else "idle", "wall_s": wall,
            "attempts": summary["attempts"],
            "predict_median_s": statistics.median(r["timings"]["segment"] for r in records)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=30)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        timed_run(1, 1, False, Path(scratch) / "warm-up")  # imports, weights, first scene
        for threads in (1, 2):
            for busy in (False, True):
                rows.append(timed_run(args.grasps, threads, busy,
                                      Path(scratch) / f"t{threads}-{busy}"))
                print(rows[-1], flush=True)
    idle = {r["threads"]: r["wall_s"] for r in rows if r["other_core"] == "idle"}
    for r in rows:
        r["wall_vs_idle_1_thread"] = r["wall_s"] / idle[1]
    result = {**provenance(), "grasps": args.grasps, "rows": rows,
              "target": "with one core busy, the default (1 thread) within 2x of the idle "
                        "machine's time"}
    md = ["# Torch threads per worker, with the other core busy", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}); MaskRCNN, "
          f"one worker, {args.grasps}+ attempts, seed 0 (the same records in every row).", "",
          "| torch threads | other core | wall (s) | vs idle, 1 thread | median predict (s) |",
          "|---|---|---|---|---|"]
    md += [f"| {r['threads']} | {r['other_core']} | {r['wall_s']:.1f} | "
           f"{r['wall_vs_idle_1_thread']:.2f} x | {r['predict_median_s']:.3f} |" for r in rows]
    write_result("bench_threads", result, "\n".join(md))
    return 0


if __name__ == "__main__":
    run_script(main, "bench_threads.py")
