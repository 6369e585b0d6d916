"""Wall time of the main job, `picksim run --model latent --p 0.9`, as a newcomer runs it.

    python experiments/bench/bench_main_job.py [--repeats 3] [--beside MODEL]
        [--name bench_main_job]

Goal (issue 35): at most 120 s on 2 cores after the install. Each repeat runs the README's
command, unchanged (200 attempts, 2 workers, seed 0, the shipped weights), as a fresh
process into a fresh folder, so the time includes starting Python and the workers
importing torch; the machine should be otherwise idle. The repeats' records must be the
same, timings aside (said in the JSON). `--beside MODEL` runs the same command with
`--model MODEL` after each repeat, alternating, so that the two are timed at the same
hour of a VM whose speed varies (their ratio per pair is in the JSON). Writes
experiments/results/NAME.{json,md}.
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

from picksim.bench.registry import BUILTINS
from picksim.errors import UsageError, run_script
from picksim.provenance import provenance, write_result

GOAL_S = 120.0
MODEL = "latent"


def command(model: str) -> list[str]:
    """The main job's command line (after the interpreter) with `--model model`."""
    return ["-m", "picksim.cli", "run", "--model", model, "--p", "0.9"]


def timed_run(out: Path, model: str = MODEL) -> tuple[float, list[dict]]:
    """One run of the main job (with `model`) into `out`: its wall time and its records
    less timings."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, *command(model), "--out", str(out)],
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
    parser.add_argument("--beside", help="a model whose main job is timed after each repeat")
    parser.add_argument("--name", default="bench_main_job")
    args = parser.parse_args()
    if args.repeats < 1:
        raise UsageError(f"--repeats must be at least 1, got {args.repeats}")
    if args.beside is not None and args.beside not in BUILTINS:
        raise UsageError(f"--beside {args.beside!r}: no such model; choose from "
                         f"{', '.join(BUILTINS)}")
    models = [MODEL, *([args.beside] if args.beside else [])]
    walls: dict[str, list[float]] = {m: [] for m in models}
    first: dict[str, list[dict]] = {}
    tmp = Path(tempfile.mkdtemp(prefix="main-job-"))
    try:
        for i in range(args.repeats):
            for model in models:
                wall, records = timed_run(tmp / f"{model}-{i}", model)
                print(f"repeat {i + 1}, {model}: {wall:.1f} s, {len(records)} records",
                      flush=True)
                walls[model].append(wall)
                if records != first.setdefault(model, records):
                    raise UsageError(f"repeat {i + 1}'s records of {model} differ from the "
                                     "first's")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    rows = {m: {"job": " ".join(["picksim", *command(m)[2:]]), "wall_s": [round(w, 1) for w in ws],
                "median_s": round(statistics.median(ws), 1), "records": len(first[m]),
                "records_identical": True} for m, ws in walls.items()}
    median = rows[MODEL]["median_s"]
    result = {**provenance(), **rows[MODEL], "goal_s": GOAL_S, "meets_goal": median <= GOAL_S}
    lines = ["| job | repeats | wall s (each) | median | goal |", "|---|---|---|---|---|"]
    for model, row in rows.items():
        goal = (f"<= {GOAL_S:.0f} s: {'met' if result['meets_goal'] else 'not met'}"
                if model == MODEL else "(timed beside it)")
        lines.append(f"| `{row['job']}` | {args.repeats} | "
                     f"{', '.join(f'{w:.1f}' for w in row['wall_s'])} | "
                     f"{row['median_s']:.1f} s | {goal} |")
    if args.beside:
        ratios = [a / b for a, b in zip(walls[MODEL], walls[args.beside], strict=True)]
        result["beside"] = {**rows[args.beside], "model": args.beside,
                            "ratio_per_pair": [round(r, 3) for r in ratios],
                            "median_ratio": round(statistics.median(ratios), 3)}
        lines += ["", f"{MODEL} / {args.beside}, pair by pair: "
                  f"{', '.join(f'{r:.2f}' for r in ratios)} (median "
                  f"{statistics.median(ratios):.2f})."]
    markdown = ("\n".join(lines) + f"\n\nCommit {result['commit']}, {result['machine']}; made "
                f"by `{result['command']}`.\n")
    write_result(args.name, result, markdown)


if __name__ == "__main__":
    run_script(main, "bench_main_job.py")
