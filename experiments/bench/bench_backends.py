"""Throughput of the worker backends: scenes and grasp attempts per second with 1 and 2
local workers and 2 Ray workers, and what Ray adds per task.

    python experiments/bench/bench_backends.py [--scenes 24] [--grasps 60] [--tasks 400]

Scenes: `picksim generate` of the protocol's tote into a scratch folder; attempts: an
oracle run (no model, so the simulator and planner are what is timed); overhead: an
ordered map of a task that does nothing, per task, on each backend. Run it on a quiet
machine. Writes experiments/results/bench_backends.{json,md}.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from picksim.bench.harness import RunSpec, run
from picksim.config import SceneConfig
from picksim.errors import run_script
from picksim.provenance import provenance, write_result
from picksim.sim.dataset import generate
from picksim.workers import LOCAL, Backend, ordered_map

SETUPS = (("local", 1, LOCAL), ("local", 2, LOCAL), ("ray", 2, Backend("ray")))


def nothing(task: int) -> int:
    return task


def nothing_to_set_up() -> None:
    pass


def empty_map_s(tasks: int, workers: int, backend: Backend) -> float:
    """Seconds to map `tasks` tasks that do nothing, workers' start-up included."""
    start = time.perf_counter()
    list(ordered_map(nothing, range(tasks), nothing_to_set_up, (), workers, backend))
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=24)
    parser.add_argument("--grasps", type=int, default=60)
    parser.add_argument("--tasks", type=int, default=400)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for name, workers, backend in SETUPS:
            folder = Path(scratch) / f"{name}-{workers}"
            start = time.perf_counter()
            generate(folder / "data", args.scenes, None, 0, SceneConfig(), workers, False,
                     backend)
            scenes_s = time.perf_counter() - start
            start = time.perf_counter()
            summary = run(RunSpec(model="oracle", grasps=args.grasps, seed=0), folder / "run",
                          workers, progress=False, backend=backend)
            run_s = time.perf_counter() - start
            few, many = (empty_map_s(n, workers, backend) for n in (args.tasks, 5 * args.tasks))
            per_task_s = (many - few) / (4 * args.tasks)
            rows.append({"backend": name, "workers": workers,
                         "scenes_per_s": args.scenes / scenes_s,
                         "attempts_per_s": summary["attempts"] / run_s,
                         "empty_task_ms": 1000 * per_task_s,
                         "start_s": few - per_task_s * args.tasks,
                         "scenes_s": scenes_s, "run_s": run_s, "attempts": summary["attempts"]})
            print(rows[-1], flush=True)
    result = {**provenance(), "scenes": args.scenes, "grasps": args.grasps,
              "tasks": args.tasks, "rows": rows,
              "note": "scene and attempt rates include starting the workers (and, for Ray, "
                      "a local Ray instance); empty_task_ms is the time each further task "
                      "that does nothing adds (from maps of N and 5 N tasks), start_s the "
                      "start-up of a map (workers, Ray)"}
    md = ["# Worker backends", "", f"`{result['command']}` at `{result['commit']}` "
          f"({result['machine']}); {args.scenes} scenes, an oracle run of {args.grasps}+ "
          f"attempts; empty maps of {args.tasks} and {5 * args.tasks} tasks. Scene and attempt "
          "rates include start-up.", "",
          "| backend | workers | scenes / s | attempts / s | per empty task (ms) | start-up (s) |",
          "|---|---|---|---|---|---|"]
    md += [f"| {r['backend']} | {r['workers']} | {r['scenes_per_s']:.2f} | "
           f"{r['attempts_per_s']:.2f} | {r['empty_task_ms']:.2f} | {r['start_s']:.1f} |"
           for r in rows]
    write_result("bench_backends", result, "\n".join(md))


if __name__ == "__main__":
    run_script(main, "bench_backends.py")
