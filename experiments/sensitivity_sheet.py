"""The instrument's calibration sheet, written down: `picksim sensitivity` on the protocol.

    python experiments/sensitivity_sheet.py [--grasps 500] [--workers 2] [--out runs/sensitivity]

Runs (or resumes) the sheet through the same code as `picksim sensitivity`, then writes
experiments/results/sensitivity.{json,md} (with the command, commit and machine) and the
figure experiments/results/sensitivity.png (README's and docs/PROTOCOL.md's copy in docs/img
is drawn from the JSON by `python experiments/figures.py`).
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from picksim.bench.results import read_records
from picksim.bench.sensitivity import format_sheet, sensitivity
from picksim.errors import run_script
from picksim.provenance import RESULTS, provenance, write_result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--grasps", type=int, default=500)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="runs/sensitivity")
    args = parser.parse_args()
    out = Path(args.out)
    doc = sensitivity(out, args.grasps, args.seed, args.workers)
    for row in doc["rows"]:  # time of each cell's attempts, summed over workers
        records, _ = read_records(out / row["run"] / "records.jsonl")
        row["attempt_s"] = round(sum(r["timings"]["attempt"] for r in records), 1)
    result = {**provenance(), **doc}
    shutil.copyfile(out / "sensitivity.png", RESULTS / "sensitivity.png")
    times = ", ".join(f"{r['run']} {r['attempt_s'] / 60:.1f} min" for r in doc["rows"])
    md = ["# Sensitivity: the robot's response to perturbed oracles", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}); protocol "
          f"{doc['protocol']}, default `SceneConfig`, seed {doc['seed']}, at least "
          f"{doc['grasps']} attempts per cell.", "", format_sheet(doc["rows"]), "",
          "Circle DPR: the data-set double-pick rate (README, 'Data-set evaluation') of the "
          "masks each "
          "attempt was planned on, 2000 circles of the cup's radius per observation. "
          "'Grasps on a merge': planned on a mask covering >= 30 % of two bags; 'cups on two "
          "bags': of those, open cups wholly on two different bags.", "",
          "Time in attempts, summed over workers (building each episode's tote, about "
          f"0.6 s, comes on top): {times}.", "",
          "![sensitivity](sensitivity.png)"]
    write_result("sensitivity", result, "\n".join(md))


if __name__ == "__main__":
    run_script(main, "sensitivity_sheet.py")
