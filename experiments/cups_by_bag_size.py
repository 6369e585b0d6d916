"""How many cups seal against the size of the bags: the oracle on totes of several product
size ranges, the measurement behind protocol 2.2's bag sizes (docs/PROTOCOL.md, "What
changed from 2.1 to 2.2").

    python experiments/cups_by_bag_size.py [--grasps 300] [--workers 2] [--seed 5]
        [--out runs/cups-by-size]

Every range is an ordinary resumable run folder under --out, the protocol's tote but for
the bag sizes. The paper's cell sealed 4.76 of 9 cups per pick; a bag that holds the whole
10.4 cm footprint seals nearly 9, and a grasp on two merged bags then never needs to
straddle their seam. Writes experiments/results/cups_by_bag_size.{json,md}.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from picksim.bench.harness import RunSpec, run
from picksim.config import SceneConfig
from picksim.errors import run_script
from picksim.provenance import provenance, write_result

# (length range, width range) in metres, largest first: protocol 2.1's bags, 2.1's and
# 2.2's together, protocol 2.2's, and smaller still (sock and underwear packs).
RANGES = (((0.18, 0.36), (0.12, 0.26)), ((0.12, 0.36), (0.08, 0.26)),
          ((0.12, 0.24), (0.08, 0.17)), ((0.10, 0.18), (0.07, 0.12)))
CELL_SEALED_CUPS = 4.76  # the paper's real cell, MaskRCNN (its robot table)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=300)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--out", default="runs/cups-by-size")
    args = parser.parse_args()
    rows = []
    for length, width in RANGES:
        name = f"{length[0]:.2f}-{length[1]:.2f}x{width[0]:.2f}-{width[1]:.2f}"
        scene = dataclasses.replace(SceneConfig(), bag_length_range=length,
                                    bag_width_range=width)
        summary = run(RunSpec(model="oracle", grasps=args.grasps, seed=args.seed),
                      Path(args.out) / name, workers=args.workers, scene_config=scene)
        rows.append({"bag_length_range": list(length), "bag_width_range": list(width),
                     **{k: summary[k] for k in ("attempts", "double_picks", "misses",
                                                "mean_sealed_cups", "sealed_cups_ci95")}})
    result = {**provenance(), "seed": args.seed, "cell_sealed_cups": CELL_SEALED_CUPS,
              "rows": rows}
    md = ["# Sealed cups against bag size (oracle)", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}); the "
          f"protocol's tote but for the bag sizes, seed {args.seed}.", "",
          "| bag length (m) | bag width (m) | attempts | sealed cups per lift (95 % CI) | "
          "double picks | misses |", "|---|---|---|---|---|---|"]
    for r in rows:
        lo, hi = r["sealed_cups_ci95"]
        md.append(f"| {r['bag_length_range'][0]}-{r['bag_length_range'][1]} | "
                  f"{r['bag_width_range'][0]}-{r['bag_width_range'][1]} | {r['attempts']} | "
                  f"{r['mean_sealed_cups']:.2f} [{lo:.2f}, {hi:.2f}] | {r['double_picks']} | "
                  f"{r['misses']} |")
    md += ["", f"The paper's cell sealed {CELL_SEALED_CUPS} cups per pick (MaskRCNN)."]
    write_result("cups_by_bag_size", result, "\n".join(md))


if __name__ == "__main__":
    run_script(main, "cups_by_bag_size.py")
