"""What film creases do to the robot: sealed cups and double picks against the crease
density (SceneConfig.film_crease_density), for the oracle, every touching pair merged,
and MaskRCNN on the shipped weights.

    python experiments/crease_sweep.py [--grasps 300] [--workers 2] [--seed 0]
        [--densities 0 5 10 20] [--out runs/crease-sweep]

The protocol keeps the density at 0: no crease count of a real cell's bags is known here,
and the paper's cell sealed 4.76 cups per pick where this cell seals about 7.7. The sweep
says which density would bring the cups there, and whether double picks would then still
come out as the cell's (MaskRCNN 4.40 %), so that a measured crease count can be put in
without surprise. Every point is an ordinary resumable run folder under --out, the same
starting totes at every density (creases are invisible: the scenes are the same). Writes
experiments/results/crease_sweep.{json,md}.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from picksim.bench.harness import RunSpec, run
from picksim.bench.results import cups_text, rate_text
from picksim.config import SceneConfig
from picksim.errors import run_script
from picksim.protocol import NAMED_RUNS
from picksim.provenance import provenance, write_result
from picksim.robot.creases import leak_probability
from picksim.robot.gripper import CUP_RADIUS

RUNS = ("oracle", "oracle-merge", "maskrcnn")
CELL = {"mean_sealed_cups": 4.76, "dpr": 0.044}  # the paper's cell, MaskRCNN


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=300)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--densities", type=float, nargs="+", default=[0.0, 5.0, 10.0, 20.0])
    parser.add_argument("--out", default="runs/crease-sweep")
    args = parser.parse_args()
    rows = []
    for density in args.densities:
        scene = dataclasses.replace(SceneConfig(), film_crease_density=density)
        for name in RUNS:
            spec = RunSpec(grasps=args.grasps, seed=args.seed, **NAMED_RUNS[name])
            summary = run(spec, Path(args.out) / f"d{density:g}" / name, workers=args.workers,
                          scene_config=scene)
            rows.append({"density": density, "run": name,
                         "lip_leak_probability": leak_probability(density, CUP_RADIUS),
                         **{k: summary[k] for k in (
                             "model", "attempts", "double_picks", "dpr", "dpr_ci95", "misses",
                             "miss_reasons", "mean_sealed_cups", "sealed_cups_ci95")}})
    result = {**provenance(), "seed": args.seed, "cell": CELL, "rows": rows}
    md = ["# Film creases against sealed cups and double picks", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}); the "
          f"protocol's tote but for `film_crease_density`, seed {args.seed}, shipped weights. "
          f"The paper's cell: MaskRCNN {100 * CELL['dpr']:.2f} % double picks at "
          f"{CELL['mean_sealed_cups']} sealed cups.", "",
          "| creases per m | a lip leaks | run | attempts | double picks (95 % CI) | misses "
          "| sealed cups per lift (95 % CI) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['density']:g} | {100 * r['lip_leak_probability']:.0f} % | {r['model']} "
                  f"| {r['attempts']} | {r['double_picks']} = {rate_text(r)} | {r['misses']} | "
                  f"{cups_text(r)} |")
    write_result("crease_sweep", result, "\n".join(md))


if __name__ == "__main__":
    run_script(main, "crease_sweep.py")
