"""The paper's robot table on the protocol's scenes, written down.

    python experiments/robot_table.py [--grasps 500] [--workers 2] [--out runs/robot]
        [--runs maskrcnn latent-p0.9 ...] [--config FILE] [--cell FILE] [--latent-weights FILE]
        [--maskrcnn-weights FILE] [--name robot_table]

Runs (or resumes) each run through `picksim run`'s code on the shipped weights (the
latent runs on `--latent-weights`, the MaskRCNN runs on `--maskrcnn-weights` where given:
trained candidates against each other; a lab run, `lab.counts.RUNS`, on its plug-in's),
the same seed and starting totes for all, then writes
experiments/results/<name>.{json,md}: the table with Fisher's exact test against the
first run, and for each run how its double picks came about (grasps planned on a merged
mask, cups on two bags) beside the circle double-pick rate of the same masks.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lab.counts import RUNS as LAB_RUNS

from picksim.bench.harness import RunSpec, run
from picksim.bench.results import compare
from picksim.config import SceneConfig
from picksim.errors import run_script
from picksim.protocol import NAMED_RUNS
from picksim.provenance import provenance, write_result
from picksim.robot.cell import CellConfig

RUNS = {**NAMED_RUNS, **LAB_RUNS}  # the protocol's named runs, and the lab's (plug-ins)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=500)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="runs/robot")
    parser.add_argument("--runs", nargs="+", default=["maskrcnn", "latent-p0.9"],
                        choices=sorted(RUNS))
    parser.add_argument("--config", help="JSON file of SceneConfig overrides (a named tote)")
    parser.add_argument("--cell", help="JSON file of CellConfig overrides (a named cell)")
    parser.add_argument("--latent-weights", help="checkpoint for the latent runs "
                        "(default: the shipped latent)")
    parser.add_argument("--maskrcnn-weights", help="checkpoint for the MaskRCNN runs "
                        "(default: the shipped MaskRCNN)")
    parser.add_argument("--name", default="robot_table")
    args = parser.parse_args()
    scene = SceneConfig.load(args.config) if args.config else SceneConfig()
    cell = CellConfig.load(args.cell) if args.cell else CellConfig()
    folders, rows = [], []
    for name in args.runs:
        folder = Path(args.out) / name
        spec = RUNS[name]
        weights = {"latent": args.latent_weights,
                   "maskrcnn": args.maskrcnn_weights}.get(spec["model"])
        spec = RunSpec.from_fields(grasps=args.grasps, seed=args.seed, weights=weights, **spec)
        summary = run(spec, folder, workers=args.workers, scene_config=scene, cell_config=cell)
        folders.append(folder)
        rows.append({"run": name, **{k: v for k, v in summary.items() if k != "config"}})
    table = compare(folders)
    result = {**provenance(), "rows": rows, "table": table}
    how = ["| run | circle DPR | grasps on a merge | of those, cups on two bags | of those, "
           "double | misses by reason | DPR per grasp that opened a cup |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        how.append(f"| {r['model']} | {100 * r['circle_dpr']:.2f} % | {r['planned_on_merge']} "
                   f"| {r['merge_cups_on_two_bags']} | {r['merge_cups_on_two_bags_double']} "
                   f"| {r['miss_reasons']} | {r['double_picks']}/{r['grasps_with_open_cups']} "
                   f"= {100 * r['dpr_per_open_grasp']:.2f} % |")
    weights_note = "; ".join(f"{kind} runs on {weights or 'the shipped weights'}"
                             for kind, weights in (("MaskRCNN", args.maskrcnn_weights),
                                                   ("latent", args.latent_weights)))
    md = [f"# Robot table, protocol {rows[0]['protocol']}", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}); "
          f"{'`SceneConfig` with ' + args.config if args.config else 'default `SceneConfig`'}, "
          f"{'`CellConfig` with ' + args.cell if args.cell else 'default `CellConfig`'}, "
          f"seed {args.seed}; {weights_note}.", "", table, "",
          "How the double picks came about:", "", *how]
    write_result(args.name, result, "\n".join(md))


if __name__ == "__main__":
    run_script(main, "robot_table")
