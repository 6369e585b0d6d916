"""Scene generation speed: settle + render + fuse + write, with 1 and 2 worker processes.

    python experiments/bench_scene.py [--scenes 40] [--json experiments/results/bench_scene.json]

Goal (issue 2): a 5000-scene data set in at most 20 minutes on a 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from provenance import provenance  # noqa: E402

from picksim.config import SceneConfig  # noqa: E402
from picksim.dataset import generate  # noqa: E402

GOAL_SCENES, GOAL_MINUTES = 5000, 20.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", type=int, default=40)
    parser.add_argument("--json", default="experiments/results/bench_scene.json")
    args = parser.parse_args()
    config = SceneConfig()
    runs = []
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            generate(Path(tmp), args.scenes, None, seed=0, config=config, workers=workers,
                     progress=False)
            wall = time.perf_counter() - start
            records = [json.loads(line) for line in
                       (Path(tmp) / "progress.jsonl").read_text().splitlines()]
        rate = args.scenes / wall
        runs.append({"workers": workers, "scenes": args.scenes, "wall_s": round(wall, 2),
                     "scenes_per_s": round(rate, 3),
                     "minutes_for_5000": round(GOAL_SCENES / rate / 60, 1),
                     "mean_bags": round(sum(r["bags"] for r in records) / len(records), 2),
                     "resampled_drops": sum(sum(r["resamples"].values()) for r in records)})
        print(runs[-1])
    result = {**provenance(), "goal": f"{GOAL_SCENES} scenes in <= {GOAL_MINUTES} min",
              "meets_goal": runs[-1]["minutes_for_5000"] <= GOAL_MINUTES, "runs": runs}
    out = Path(args.json)
    out.write_text(json.dumps(result, indent=2) + "\n")
    lines = ["# Scene generation speed", "", f"`{result['command']}` at `{result['commit']}`",
             f"({result['machine']})", "",
             "| workers | scenes | wall (s) | scenes/s | min for 5000 | mean bags |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {r['workers']} | {r['scenes']} | {r['wall_s']} | {r['scenes_per_s']} | "
              f"{r['minutes_for_5000']} | {r['mean_bags']} |" for r in runs]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
