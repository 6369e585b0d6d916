"""The trade-off the paper argues, on the robot: double-pick rate against mean sealed cups
for the latent model's confidence masks at several p, and for MaskRCNN eroded by N px.

    python experiments/tradeoff.py [--grasps 500] [--p 0.5,0.7,0.8,0.9,0.95]
        [--erode 0,2,4,6] [--workers 2] [--seed 0] [--out runs/tradeoff]
        [--latent latent] [--latent-weights FILE] [--config FILE] [--cell FILE]
        [--name tradeoff]

Every point is an ordinary resumable run folder under --out, on the same seed and so the
same starting totes; shrinking masks lowers double picks by lowering the holding force on
every item, confidence masks should do it only where the bags are ambiguous. The latent
points are the latent model named by --latent (any of the registry's: `latent`, the
reference form, `latent-placed`, ...), on --latent-weights where given (a candidate
against the shipped MaskRCNN). The folders are named by model and point
(`latent-placed-p0.9`, `maskrcnn-2px`), so trade-offs of several latents share one --out
and its MaskRCNN points. --config and --cell name a tote and a cell (`assets/totes/`,
`assets/cells/`) as `picksim run` takes them; a trade-off of another tote or cell needs an
--out of its own.
Writes experiments/results/<name>.{json,md,png}; `python experiments/figures.py` draws
README's copy in docs/img.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from matplotlib.figure import Figure

from picksim.bench.harness import RunSpec, run
from picksim.bench.registry import LATENT_FORMS
from picksim.bench.results import cups_text, rate_text
from picksim.bench.run_options import SampleOptions
from picksim.config import SceneConfig
from picksim.errors import run_script
from picksim.protocol import PROTOCOL_VERSION
from picksim.provenance import RESULTS, provenance, write_result
from picksim.robot.cell import CellConfig


def numbers(text: str, kind: type) -> list:
    return [kind(v) for v in text.split(",") if v.strip()]


def plot(rows: list[dict], path: Path, latent: str) -> None:
    figure = Figure(figsize=(6.4, 4.4))
    axes = figure.subplots()
    for family, marker in (("latent", "o"), ("maskrcnn", "s")):
        points = [r for r in rows if r["family"] == family]
        x = [r["mean_sealed_cups"] for r in points]
        y = [100 * r["dpr"] for r in points]
        low = [100 * (r["dpr"] - r["dpr_ci95"][0]) for r in points]
        high = [100 * (r["dpr_ci95"][1] - r["dpr"]) for r in points]
        axes.errorbar(x, y, yerr=[low, high], marker=marker, capsize=3,
                      label=f"{latent}, confidence masks" if family == "latent"
                      else "MaskRCNN, eroded")
        for r, xi, yi in zip(points, x, y, strict=True):
            axes.annotate(r["point"], (xi, yi), textcoords="offset points", xytext=(4, 4),
                          fontsize=8)
    axes.set_xlabel("mean sealed cups per lifted grasp")
    axes.set_ylabel("robot double-pick rate (%, Wilson 95 %)")
    axes.legend()
    axes.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=500)
    parser.add_argument("--p", default="0.5,0.7,0.8,0.9,0.95")
    parser.add_argument("--erode", default="0,2,4,6")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="runs/tradeoff")
    parser.add_argument("--latent", default="latent", choices=sorted(LATENT_FORMS),
                        help="the latent model of the confidence-mask points")
    parser.add_argument("--latent-weights", help="checkpoint for the latent points "
                        "(default: the model's shipped weights)")
    parser.add_argument("--config", help="JSON file of SceneConfig overrides (a named tote)")
    parser.add_argument("--cell", help="JSON file of CellConfig overrides (a named cell)")
    parser.add_argument("--name", default="tradeoff")
    args = parser.parse_args()
    points = ([("latent", f"p={p:g}", RunSpec(model=args.latent, options=SampleOptions(p=p),
                                              weights=args.latent_weights))
               for p in numbers(args.p, float)]
              + [("maskrcnn", f"{px} px", RunSpec(model="maskrcnn", erode=px))
                 for px in numbers(args.erode, int)])
    scene = SceneConfig.load(args.config) if args.config else SceneConfig()
    cell = CellConfig.load(args.cell) if args.cell else CellConfig()
    rows = []
    for family, name, spec in points:
        spec = dataclasses.replace(spec, grasps=args.grasps, seed=args.seed)
        folder = Path(args.out) / f"{spec.model}-{name.replace(' ', '').replace('=', '')}"
        print(f"tradeoff: {spec.label}", flush=True)
        s = run(spec, folder, workers=args.workers, scene_config=scene, cell_config=cell)
        rows.append({"family": family, "point": name, "model": s["model"],
                     **{k: s[k] for k in ("attempts", "double_picks", "dpr", "dpr_ci95",
                                          "mean_sealed_cups", "sealed_cups_ci95", "misses",
                                          "circle_dpr", "grasps_with_open_cups",
                                          "dpr_per_open_grasp")}})
    weights = args.latent_weights or f"the shipped {args.latent}"
    result = {**provenance(), "protocol": PROTOCOL_VERSION, "seed": args.seed,
              "latent": args.latent, "latent_weights": weights, "scene": scene.to_dict(),
              "cell": cell.to_dict(), "rows": rows}
    plot(rows, RESULTS / f"{args.name}.png", args.latent)
    md = ["# Double picks against sealed cups on the robot", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}); "
          f"{'the tote of ' + args.config if args.config else 'the protocol tote'}, "
          f"{'the cell of ' + args.cell if args.cell else 'the protocol cell'}, seed "
          f"{args.seed}, shipped MaskRCNN, latent points on {weights}.", "",
          "| run | attempts | double picks (95 % CI) | mean sealed cups (95 % CI) | misses | "
          "circle DPR | DPR per grasp that opened a cup |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['model']} | {r['attempts']} | {r['double_picks']} = {rate_text(r)} | "
                  f"{cups_text(r)} | {r['misses']} | {100 * r['circle_dpr']:.2f} % | "
                  f"{r['double_picks']}/{r['grasps_with_open_cups']} |")
    write_result(args.name, result, "\n".join(md))


if __name__ == "__main__":
    run_script(main, "tradeoff.py")
