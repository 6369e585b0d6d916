"""How often one cell of a code grid holds a gap end to end and a pack's seal both: the
seams a code of one value per cell cannot tell apart, since the two look alike.

    python experiments/cell_seams.py [--data data/a23] [--split val] [--images 100]
        [--strides 16,32] [--name cell_seams]

The grid truth path (`encoder_truth_statistic` "grid", segmentation.latent_truth.grid_truth)
and the placed injection give the global code one value per 32 px cell; the spatial
layout gives one per 16 px cell. Where a gap between two flush bags end to end falls only
in cells that also hold a seal, a cell's "two bags meet here" cannot say which of the
two alike seams to split: the decoder must guess there, as MaskRCNN does. Per stride, of
the gaps end to end: how many share at least one cell with a seal and how many have all
their cells shared; of the seals, how many share a cell with such a gap. The seams are
those of `lab.seams`, on each tote's compartments rebuilt from its seed.
Writes experiments/results/<name>.{json,md}; needs a data set.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from lab.compartments import CompartmentTruth
from lab.inputs import DATA_SET, open_data_set
from lab.seams import seam_cells
from tqdm import tqdm

from picksim.errors import run_script
from picksim.provenance import provenance, write_result
from segmentation.data import ToteDataset


def shared_cells(seams: list[tuple[str, set[tuple[int, int]]]]) -> dict[str, int]:
    """Counts over one tote's seams (kind, cells): gaps end to end, those with a cell that
    also holds a seal, those whose every cell does; seals, those with a cell that also
    holds such a gap."""
    seal_cells = set().union(*(cells for kind, cells in seams if kind == "seal"))
    gap_cells = set().union(*(cells for kind, cells in seams if kind == "flush_end"))
    gaps = [cells for kind, cells in seams if kind == "flush_end"]
    seals = [cells for kind, cells in seams if kind == "seal"]
    return {"gaps": len(gaps),
            "gaps_sharing_a_cell": sum(bool(cells & seal_cells) for cells in gaps),
            "gaps_all_cells_shared": sum(bool(cells) and cells <= seal_cells for cells in gaps),
            "seals": len(seals),
            "seals_sharing_a_cell": sum(bool(cells & gap_cells) for cells in seals)}


def measure(dataset: ToteDataset, images: int, strides: list[int]) -> dict[str, Any]:
    """`shared_cells` summed over the first `images` totes, per stride."""
    compartments = CompartmentTruth(dataset)
    totals: dict[int, dict[str, int]] = {s: {} for s in strides}
    count = min(images, len(dataset))
    for index in tqdm(range(count), desc="totes", unit="tote"):
        _, height = dataset.arrays(index)
        truths = dataset.truth_masks(index).astype(bool)
        parts, item_of = compartments.labels(dataset, index, truths)
        for stride in strides:
            counts = shared_cells(seam_cells(parts, height, item_of, stride))
            for key, value in counts.items():
                totals[stride][key] = totals[stride].get(key, 0) + value
    return {"images": count, "strides": {str(s): totals[s] for s in strides}}


def markdown(result: dict[str, Any]) -> str:
    def share(n: int, of: int) -> str:
        return f"{n} ({n / of:.0%})" if of else "0"

    md = ["# Gaps and seals in one code cell", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}); "
          f"{result['images']} {result['split']} totes of `{result['data']}`.", "",
          "A gap end to end looks like a pack's seal; a code of one value per cell tells "
          "them apart only where they fall in different cells.", "",
          "| cell | gaps end to end | sharing a cell with a seal | every cell shared | "
          "seals | sharing a cell with a gap |", "|---|---|---|---|---|---|"]
    for stride, t in result["strides"].items():
        md.append(f"| {stride} px | {t['gaps']} | {share(t['gaps_sharing_a_cell'], t['gaps'])}"
                  f" | {share(t['gaps_all_cells_shared'], t['gaps'])} | {t['seals']} | "
                  f"{share(t['seals_sharing_a_cell'], t['seals'])} |")
    return "\n".join(md) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--split", default="val")
    parser.add_argument("--images", type=int, default=100)
    parser.add_argument("--strides", default="16,32")
    parser.add_argument("--name", default="cell_seams")
    args = parser.parse_args()
    try:
        strides = [int(s) for s in args.strides.split(",")]
    except ValueError:
        strides = []
    if not strides or min(strides) <= 0:
        print(f"cell_seams: --strides wants positive whole pixels, got {args.strides!r}",
              file=sys.stderr)
        sys.exit(2)
    dataset = open_data_set(args.data, args.split)
    result = {**provenance(), "data": args.data, "split": args.split,
              **measure(dataset, args.images, strides)}
    write_result(args.name, result, markdown(result))


if __name__ == "__main__":
    run_script(main, "cell_seams")
