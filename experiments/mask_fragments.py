"""What a model's masks are, bag by bag: whole bags, merges of two, a joined pack's one
compartment, smaller parts. A model that double-picks less because its masks are
fragments is not the same as one that splits two bags where they meet.

    python experiments/mask_fragments.py --eval runs/eval-spatial-test [--eval ...]
        [--data data/a23] [--split test] [--images 200] [--name mask_fragments]

Reads the predictions `picksim eval` wrote (every row of each folder's metrics.json: the
masks as the robot gets them) and classes each mask against the ground truth, first
match wins: a *merge* covers at least MERGE_COVER (30 %) of the visible pixels of two or
more bags (the robot table's "grasp planned on a merged mask"); a
*compartment* has IoU >= 0.5 with one compartment of a joined pack (one item that looks
as two bags do: a harmless false split, the grasp still lifts one item), higher than
with the pack; a *whole* mask has IoU >= 0.5 with a bag; a *part* lies at least 80 %
inside one bag and covers less than half of it; the rest is *other* (background,
bleed). Per bag (at least 200 visible pixels): found whole by a mask that is not a
merge, held in a merge, only in parts, or missed. Each image's tote is rebuilt from its
seed to find the packs' compartments (lab.compartments). Writes
experiments/results/<name>.{json,md}.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np
from lab.compartments import MIN_BAG_PX, CompartmentTruth
from lab.inputs import DATA_SET, open_data_set
from pycocotools import mask as mask_utils
from tqdm import tqdm

from picksim.bench.diagnosis import MERGE_COVER
from picksim.errors import run_script
from picksim.provenance import provenance, repository_path, write_result
from segmentation.data import ToteDataset

WHOLE_IOU = 0.5  # the data-set metrics' "correct"
INSIDE = 0.8  # share of a part's pixels inside its one bag
MASK_KINDS = ("merge", "whole", "compartment", "part", "other")
BAG_FATES = ("whole", "in a merge", "only in parts", "missed")


def mask_kind(mask: np.ndarray, items: np.ndarray, compartments: list[np.ndarray]) -> str:
    """The class of one predicted mask (H, W) against the items (G, H, W) and the joined
    packs' compartments (each (H, W))."""
    inter = (items & mask).sum(axis=(1, 2))
    size = items.sum(axis=(1, 2))
    if (inter >= MERGE_COVER * np.maximum(size, 1)).sum() >= 2:
        return "merge"
    item_iou = (inter / np.maximum(size + mask.sum() - inter, 1)).max(initial=0.0)
    half_iou = max(((part & mask).sum() / max((part | mask).sum(), 1) for part in compartments),
                   default=0.0)
    if half_iou >= WHOLE_IOU and half_iou > item_iou:
        return "compartment"
    if item_iou >= WHOLE_IOU:
        return "whole"
    if inter.max(initial=0) >= INSIDE * max(mask.sum(), 1):
        return "part"
    return "other"


def bag_fate(bag: np.ndarray, masks: np.ndarray, kinds: list[str]) -> str:
    """What became of one ground-truth bag (H, W) under the masks (N, H, W)."""
    inter = (masks & bag).sum(axis=(1, 2))
    iou = inter / np.maximum((masks | bag).sum(axis=(1, 2)), 1)
    held = inter >= MERGE_COVER * bag.sum()
    if any(i >= WHOLE_IOU and k != "merge" for i, k in zip(iou, kinds, strict=True)):
        return "whole"
    if any(h and k == "merge" for h, k in zip(held, kinds, strict=True)):
        return "in a merge"
    return "only in parts" if (inter > 0).any() else "missed"


def predictions_by_image(folder: Path) -> dict[str, dict[int, list[dict]]]:
    """{row label: {image id: [COCO results]}} of an eval folder."""
    doc = json.loads((folder / "metrics.json").read_text())
    rows = {}
    for label, row in doc["rows"].items():
        by_image: dict[int, list[dict]] = {}
        for r in json.loads((folder / row["predictions_file"]).read_text()):
            by_image.setdefault(r["image_id"], []).append(r)
        rows[f"{label} ({row['model']})"] = by_image
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--eval", nargs="+", required=True, help="picksim eval folders")
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--split", default="test")
    parser.add_argument("--images", type=int, default=200)
    parser.add_argument("--name", default="mask_fragments")
    args = parser.parse_args()
    open_data_set(args.data, args.split)  # present and well-formed, or exit 2
    rows: dict[str, dict[int, list[dict]]] = {}
    for folder in args.eval:
        if not (Path(folder) / "metrics.json").is_file():
            parser.exit(2, f"mask_fragments: no metrics.json in {folder}: run picksim eval "
                        "--out there first\n")
        rows.update(predictions_by_image(Path(folder)))
    dataset = ToteDataset(args.data, args.split)
    packs = CompartmentTruth(dataset)
    kinds = {label: Counter() for label in rows}
    fates = {label: Counter() for label in rows}
    count = min(args.images, len(dataset))
    for index in tqdm(range(count), desc="images", unit="img"):
        truths = dataset.truth_masks(index).astype(bool)
        parts, item_of = packs.labels(dataset, index, truths)
        in_pack = Counter(item_of.values())
        compartments = [parts == label for label, item in item_of.items() if in_pack[item] > 1]
        bags = [t for t in truths if t.sum() >= MIN_BAG_PX]
        image_id = int(dataset.images[index]["id"])
        for label, by_image in rows.items():
            found = by_image.get(image_id, [])
            masks = (np.stack([mask_utils.decode(r["segmentation"]).astype(bool) for r in found])
                     if found else np.zeros((0, *truths.shape[1:]), bool))
            classes = [mask_kind(m, truths, compartments) for m in masks]
            kinds[label].update(classes)
            fates[label].update(bag_fate(b, masks, classes) for b in bags)
    table = {label: {"masks": {k: kinds[label][k] for k in MASK_KINDS},
                     "bags": {k: fates[label][k] for k in BAG_FATES}} for label in rows}
    result = {**provenance(), "eval": [repository_path(f) for f in args.eval],
              "images": count, "rows": table}
    md = ["# What the masks are, bag by bag", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}); the first "
          f"{count} images of {args.data}'s {args.split} split.", "",
          "| masks of | " + " | ".join(MASK_KINDS) + " | bags: " + " | ".join(BAG_FATES) + " |",
          "|---|" + "---|" * (len(MASK_KINDS) + len(BAG_FATES))]
    for label, counts in table.items():
        n_masks = max(sum(counts["masks"].values()), 1)
        n_bags = max(sum(counts["bags"].values()), 1)
        md.append(f"| {label} | " + " | ".join(
            f"{counts['masks'][k]} ({100 * counts['masks'][k] / n_masks:.0f} %)"
            for k in MASK_KINDS) + " | " + " | ".join(
            f"{counts['bags'][k]} ({100 * counts['bags'][k] / n_bags:.0f} %)"
            for k in BAG_FATES) + " |")
    write_result(args.name, result, "\n".join(md))


if __name__ == "__main__":
    run_script(main, "mask_fragments")
