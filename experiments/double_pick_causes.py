"""Where do the simulated double picks come from: merged bags, or masks bleeding over a
neighbour's edge? And do the latent model's samples agree on them?

    python experiments/double_pick_causes.py [--images 60] [--data data/a23] [--threads T]
        [--json experiments/results/double_pick_causes.json]

A double-pick site is a pixel where a cup (12 mm radius) centred there lies inside exactly
one predicted mask and touches two or more ground-truth bags (the circle DPR's event,
`metrics.double_pick_sites`). Each site is blamed on the mask it lies in: a *merge* when
that mask covers at least `MERGE_COVER` of a second bag, else *bleed* (the mask spills
over a neighbour's edge). For MaskRCNN, the latent prior mean, its 0.9-confidence masks
and the prior mean eroded by 3 px (about the same area), this counts sites of each kind;
and for the prior mean's sites, the share that are sites again in each of the 16
samples (do samples agree?) and in the confidence masks (does intersecting remove them?).
A picture (`--figure`) shows the scenes where MaskRCNN has the most merge sites.
"""

from __future__ import annotations

import argparse
import heapq
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
from lab.inputs import DATA_SET, open_data_set, open_model
from tqdm import tqdm

from picksim.bench.diagnosis import MERGE_COVER
from picksim.bench.figures import overlay_instances
from picksim.bench.registry import WEIGHTS_DIR
from picksim.errors import run_script
from picksim.provenance import provenance
from picksim.robot.gripper import cup_radius_px
from segmentation.inference import detect, draw_samples, prepare, sample_generator
from segmentation.maskrcnn import image_tensor
from segmentation.metrics import double_pick_sites, erode, label_map
from segmentation.postprocess import confidence_masks

K, P, ERODE_PX = 16, 0.9, 3
SHOWN_SCENES = 3
MERGE_RGB, BLEED_RGB = (255, 0, 0), (255, 230, 0)


def merged(masks: np.ndarray, truths: np.ndarray) -> np.ndarray:
    """(N,) bool: does mask i cover MERGE_COVER of at least two ground-truth bags?"""
    if not len(masks) or not len(truths):
        return np.zeros(len(masks), bool)
    inter = masks.reshape(len(masks), -1).astype(np.float32) @ truths.reshape(
        len(truths), -1).T.astype(np.float32)
    share = inter / np.maximum(truths.reshape(len(truths), -1).sum(axis=1), 1)
    return (share >= MERGE_COVER).sum(axis=1) >= 2


def sites(masks: np.ndarray, truths: np.ndarray, gt: np.ndarray, radius: float
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """(double-pick sites, of them from merged masks, cup-inside-one sites) as (H, W) bool,
    and how many masks merge two bags; `radius`: the cup's, in pixels."""
    one, double = double_pick_sites(masks, gt, radius)
    flagged = merged(masks, truths)
    from_merge = double & erode(masks[flagged], radius).any(axis=0)
    return double, from_merge, one, int(flagged.sum())


def with_sites(color: np.ndarray, masks: np.ndarray, double: np.ndarray,
               from_merge: np.ndarray) -> np.ndarray:
    """Masks tinted over the colour image, double-pick sites painted: merges red, bleed
    yellow."""
    out = overlay_instances(color, label_map(masks))
    out[double & ~from_merge] = BLEED_RGB
    out[from_merge] = MERGE_RGB
    return out


def figure(shown: list[tuple[int, int, dict[str, Any]]], path: Path) -> None:
    rows = sorted(shown, reverse=True)
    fig, axes = plt.subplots(len(rows), 3, figsize=(10, 2.5 * len(rows)), squeeze=False)
    titles = ("colour, true bags", "MaskRCNN", f"latent, {P:g}-confidence masks")
    for r, (merge_sites, _, panel) in enumerate(rows):
        for c, image in enumerate(panel["panels"]):
            axes[r, c].imshow(image)
            axes[r, c].set_axis_off()
            axes[r, c].set_title(f"{titles[c]}" + (f" (scene {panel['image_id']}, "
                                 f"{merge_sites} merge sites)" if c == 1 else ""), fontsize=8)
    fig.suptitle("double-pick sites: red = the mask merges two bags, yellow = it bleeds "
                 "over an edge", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


@torch.no_grad()
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--images", type=int, default=60)
    parser.add_argument("--maskrcnn", default=str(WEIGHTS_DIR / "maskrcnn.pt"))
    parser.add_argument("--latent", default=str(WEIGHTS_DIR / "latent_conv.pt"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--json", default="experiments/results/double_pick_causes.json")
    parser.add_argument("--figure", default="experiments/results/double_pick_sites.png")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    dataset = open_data_set(args.data, "val")
    radius = cup_radius_px(dataset.pixel_size)
    baseline = prepare(open_model(args.maskrcnn, "maskrcnn"))
    latent = prepare(open_model(args.latent, "latent"))
    ways = ("maskrcnn", "prior_mean", "confidence", f"prior_mean_eroded_{ERODE_PX}px")
    totals = {w: {"double": 0, "from_merge": 0, "inside_one": 0, "merged_masks": 0,
                  "masks": 0} for w in ways}
    kept = {"in_samples": [], "in_confidence": 0, "prior_mean_sites": 0}
    shown: list[tuple[int, int, dict[str, Any]]] = []  # a heap of the most merge sites
    count = min(args.images, len(dataset))
    for index in tqdm(range(count), desc="images", unit="img"):
        color, height = dataset.arrays(index)
        image = image_tensor(color, height)
        truths = dataset.truth_masks(index).astype(bool)
        gt = label_map(truths)
        image_id = dataset.images[index]["id"]
        draws = list(draw_samples(latent, image, K, sample_generator(args.seed, color, height)))
        mean = detect(latent, image).masks
        found = {"maskrcnn": detect(baseline, image).masks,
                 "prior_mean": mean, "confidence": confidence_masks(draws, P).masks,
                 ways[3]: erode(mean, ERODE_PX)}
        maps, blamed = {}, {}
        for way, masks in found.items():
            double, from_merge, one, merges = sites(masks, truths, gt, radius)
            maps[way], blamed[way] = double, from_merge
            t = totals[way]
            t["double"] += int(double.sum())
            t["from_merge"] += int(from_merge.sum())
            t["inside_one"] += int(one.sum())
            t["merged_masks"] += merges
            t["masks"] += len(masks)
        base = maps["prior_mean"]
        kept["prior_mean_sites"] += int(base.sum())
        kept["in_confidence"] += int((base & maps["confidence"]).sum())
        kept["in_samples"].extend(
            int((base & double_pick_sites(d.masks, gt, radius)[1]).sum()) for d in draws)
        panel = {"image_id": image_id, "panels": [overlay_instances(color, gt)] + [
            with_sites(color, found[w], maps[w], blamed[w]) for w in ("maskrcnn", "confidence")]}
        entry = (int(blamed["maskrcnn"].sum()), index, panel)
        (heapq.heappush if len(shown) < SHOWN_SCENES else heapq.heappushpop)(shown, entry)
    rows: dict[str, Any] = {}
    for way, t in totals.items():
        rows[way] = {**t, "site_rate": t["double"] / max(t["inside_one"], 1),
                     "merge_share_of_sites": t["from_merge"] / max(t["double"], 1)}
    sites_total = max(kept["prior_mean_sites"], 1)
    result = {**provenance(), "images": count, "K": K, "p": P, "merge_share": MERGE_COVER,
              "ways": rows,
              "prior_mean_sites_again_in_a_sample": sum(kept["in_samples"]) / (K * sites_total),
              "prior_mean_sites_left_in_confidence_masks": kept["in_confidence"] / sites_total}
    out = Path(args.json)
    out.write_text(json.dumps(result, indent=2) + "\n")
    lines = ["# Causes of simulated double picks", "",
             f"`{result['command']}` at `{result['commit']}` ({result['machine']})", "",
             f"{count} val images. Sites: pixels where a centred cup lies inside one mask and "
             f"touches two bags; merge: the mask covers >= {MERGE_COVER:.0%} of two bags.", "",
             "| way | masks | merged masks | sites / inside-one sites | sites from merges |",
             "|---|---|---|---|---|"]
    for way, r in rows.items():
        lines.append(f"| {way} | {r['masks']} | {r['merged_masks']} | "
                     f"{100 * r['site_rate']:.2f} % | {100 * r['merge_share_of_sites']:.0f} % |")
    lines += ["", "Of the prior mean's double-pick sites, "
              f"{100 * result['prior_mean_sites_again_in_a_sample']:.0f} % are sites again in a "
              "sample (mean over the 16), and "
              f"{100 * result['prior_mean_sites_left_in_confidence_masks']:.0f} % are left in the "
              f"p = {P} confidence masks."]
    lines += ["", f"![double-pick sites](../../{args.figure})"]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
    figure(shown, Path(args.figure))
    print("\n".join(lines))


if __name__ == "__main__":
    run_script(main, "double_pick_causes.py")
