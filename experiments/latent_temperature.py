"""Ablation: would more spread between the latent model's samples make its confidence masks
beat plain erosion of MaskRCNN's masks?

    python experiments/latent_temperature.py [--images 120] [--temperatures 1,2,4,8]
        [--p 0.5,0.7,0.8,0.9,1.0] [--data data/a23] [--threads T]
        [--json experiments/results/latent_temperature.json]

The shipped latent model's samples barely differ (eval: set distance 0.11), so their
intersection acts like a mild erosion. Here the prior's standard deviation is scaled by a
temperature T before sampling (T = 1 is the model; the same noise per image for every T,
seeded as `picksim eval` seeds it, so T = 1 repeats its samples). For each T: sample
diversity, and the circle double-pick rate against pickable area of the confidence masks
over a p sweep; for reference MaskRCNN's masks and the latent model's prior-mean masks,
plain and eroded by 1-6 px, on the same images (is a confidence mask more than an erosion
of what the model finds anyway?).
Writes JSON, a Markdown table and a DPR-vs-area plot next to the JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
from lab.inputs import DATA_SET, open_data_set, open_model
from pycocotools.coco import COCO
from tqdm import tqdm

from picksim.bench.registry import WEIGHTS_DIR
from picksim.errors import run_script
from picksim.provenance import provenance, repository_path
from picksim.robot.gripper import cup_radius_px
from segmentation.evaluate import EROSION_PX, row_metrics
from segmentation.inference import detect, draw_samples, prepare, sample_generator
from segmentation.maskrcnn import image_tensor
from segmentation.metrics import erode, sample_diversity
from segmentation.postprocess import confidence_masks
from segmentation.prediction import SampleSet

K, MAIN_P = 16, 0.9
SHOWN = ("circle_dpr", "pickable_area", "AP", "AR", "MR_HP", "predictions")


def floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",")]


def subset_coco(path: Path, image_ids: list[int]) -> COCO:
    """The ground truth of the chosen images only (COCOeval scores every image it holds)."""
    full = json.loads(path.read_text())
    keep = set(image_ids)
    coco = COCO()
    coco.dataset = {**full, "images": [im for im in full["images"] if im["id"] in keep],
                    "annotations": [a for a in full["annotations"] if a["image_id"] in keep]}
    coco.createIndex()
    return coco


def summary(row: dict[str, Any]) -> dict[str, Any]:
    return {k: row[k] for k in SHOWN if k in row}


def plot(result: dict[str, Any], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for name, style, label in (("maskrcnn", "k--o", "MaskRCNN, eroded 0-6 px"),
                               ("latent_prior_mean", ":s", "latent prior mean, eroded 0-6 px")):
        erosion = [result[name], *result[f"{name}_eroded"].values()]
        ax.plot([r["pickable_area"] for r in erosion],
                [100 * r["circle_dpr"] for r in erosion], style, color="grey" if
                name != "maskrcnn" else "k", label=label)
    for t, row in result["temperatures"].items():
        sweep = list(row["sweep"].values())
        ax.plot([r["pickable_area"] for r in sweep], [100 * r["circle_dpr"] for r in sweep],
                "-o", label=f"confidence masks, T = {t} (diversity {row['diversity']:.2f})")
    ax.set_xlabel("pickable area (predicted / true)")
    ax.set_ylabel("circle double-pick rate (%)")
    ax.set_title(f"{result['images']} val images, K = {K}, p sweep {result['p']}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def table(result: dict[str, Any]) -> str:
    lines = ["# Latent sample temperature ablation", "",
             f"`{result['command']}` at `{result['commit']}` ({result['machine']})", "",
             f"{result['images']} val images, K = {K}. DPR = circle double-pick rate, area ="
             " pickable area; AP/AR/MR@HP of the p = 0.9 masks.", "",
             "| way | diversity | count std | p | DPR % | area | AP | AR | MR@HP |",
             "|---|---|---|---|---|---|---|---|---|"]

    def cells(r: dict[str, Any]) -> str:
        cols = [f"{100 * r['circle_dpr']:.2f}", f"{r['pickable_area']:.3f}"]
        cols += [f"{100 * r[k]:.1f}" if k in r else "" for k in ("AP", "AR", "MR_HP")]
        return " | ".join(cols)

    for name, label in (("maskrcnn", "MaskRCNN"), ("latent_prior_mean", "latent prior mean")):
        lines.append(f"| {label} | | | | {cells(result[name])} |")
        for px, r in result[f"{name}_eroded"].items():
            lines.append(f"| {label} eroded {px} px | | | | {cells(r)} |")
    for t, row in result["temperatures"].items():
        for p, r in row["sweep"].items():
            lines.append(f"| T = {t} | {row['diversity']:.3f} | {row['count_std']:.2f} | {p} | "
                         f"{cells(r)} |")
    return "\n".join(lines) + "\n"


@torch.no_grad()
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--images", type=int, default=120)
    parser.add_argument("--temperatures", type=floats, default=[1.0, 2.0, 4.0, 8.0])
    parser.add_argument("--p", type=floats, default=[0.5, 0.7, 0.8, 0.9, 1.0])
    parser.add_argument("--maskrcnn", default=str(WEIGHTS_DIR / "maskrcnn.pt"))
    parser.add_argument("--latent", default=str(WEIGHTS_DIR / "latent_conv.pt"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--json", default="experiments/results/latent_temperature.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    dataset = open_data_set(args.data, "val")
    count = min(args.images, len(dataset))
    ids = [dataset.images[i]["id"] for i in range(count)]
    coco = subset_coco(Path(args.data) / "annotations" / "val.json", ids)
    truths = [dataset.truth_masks(i).astype(bool) for i in range(count)]
    baseline = prepare(open_model(args.maskrcnn, "maskrcnn"))
    latent = prepare(open_model(args.latent, "latent"))
    plain: list[SampleSet] = []
    mean: list[SampleSet] = []
    merged = {t: {p: [] for p in args.p} for t in args.temperatures}
    spread = {t: {"diversity": [], "count_std": []} for t in args.temperatures}
    for index in tqdm(range(count), desc="images", unit="img"):
        color, height = dataset.arrays(index)
        image = image_tensor(color, height)
        plain.append(detect(baseline, image))
        mean.append(detect(latent, image))
        for t in args.temperatures:
            draws = list(draw_samples(latent, image, K, sample_generator(args.seed, color, height),
                                      temperature=t))
            spread[t]["diversity"].append(sample_diversity([d.masks for d in draws]))
            spread[t]["count_std"].append(float(np.std([len(d.masks) for d in draws])))
            for p in args.p:
                found = confidence_masks(draws, p)
                merged[t][p].append(SampleSet(found.masks, found.scores))

    def score(found: list[SampleSet], full: bool) -> dict[str, Any]:
        return summary(row_metrics(coco, truths, ids, found, cup_radius_px(dataset.pixel_size),
                                   full=full))

    def eroded(found: list[SampleSet]) -> dict[str, Any]:
        return {str(px): score([SampleSet(erode(f.masks, px), f.scores) for f in found], False)
                for px in EROSION_PX}

    result: dict[str, Any] = {
        **provenance(), "images": count, "K": K, "p": args.p, "seed": args.seed,
        "weights": {"maskrcnn": repository_path(args.maskrcnn),
                    "latent": repository_path(args.latent)},
        "maskrcnn": score(plain, True), "maskrcnn_eroded": eroded(plain),
        "latent_prior_mean": score(mean, True), "latent_prior_mean_eroded": eroded(mean),
        "temperatures": {}}
    for t in tqdm(args.temperatures, desc="metrics", unit="T"):
        result["temperatures"][f"{t:g}"] = {
            "diversity": float(np.mean(spread[t]["diversity"])),
            "count_std": float(np.mean(spread[t]["count_std"])),
            "sweep": {f"{p:g}": score(merged[t][p], p == MAIN_P) for p in args.p}}
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    out.with_suffix(".md").write_text(table(result))
    plot(result, out.with_suffix(".png"))
    print(table(result))


if __name__ == "__main__":
    run_script(main, "latent_temperature.py")
