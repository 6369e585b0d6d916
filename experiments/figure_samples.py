"""What the latent model's samples look like where MaskRCNN merges bags.

    python experiments/figure_samples.py --eval runs/eval --data data/a23 \
        [--images 3] [--out runs/samples.png]

Reads the model outputs that `picksim eval` cached (no model runs here), picks the
validation images where MaskRCNN's masks give the most simulated double picks, and draws
per image: the fused colour, the ground truth, MaskRCNN, the latent prior mean, four of
the K samples, the p = 0.9 confidence masks and Union-NMS.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from lab.inputs import DATA_SET, open_data_set

from picksim.bench.figures import overlay_instances
from picksim.errors import run_script
from picksim.robot.gripper import cup_radius_px
from segmentation.evaluate import read_cache
from segmentation.metrics import circle_double_pick_rate, label_map
from segmentation.postprocess import confidence_masks, union_nms
from segmentation.prediction import SampleSet

SHOWN_SAMPLES = 4

def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--eval", default="runs/eval")
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--split", default="val")
    parser.add_argument("--images", type=int, default=3)
    parser.add_argument("--p", type=float, default=0.9)
    parser.add_argument("--out", default="runs/samples.png")
    args = parser.parse_args()
    folder = Path(args.eval)
    models = json.loads((folder / "metrics.json").read_text())["models"]
    dataset = open_data_set(args.data, args.split)
    shape = (dataset.images[0]["height"], dataset.images[0]["width"])
    plain = read_cache(folder / "cache" / f"{models['maskrcnn']}.jsonl", shape)
    latent = read_cache(folder / "cache" / f"{models['latent']}.jsonl", shape)
    doubles, radius = [], cup_radius_px(dataset.pixel_size)
    for index, info in enumerate(dataset.images):
        truth = dataset.truth_masks(index).astype(bool)
        dpr = circle_double_pick_rate(plain[info["id"]].detections.masks,
                                      label_map(truth), radius, 2000, seed=index)
        doubles.append(dpr.double)
    chosen = list(np.argsort(doubles)[::-1][: args.images])
    titles = ["colour", "ground truth", "MaskRCNN", "latent prior mean",
              *[f"sample {i + 1}" for i in range(SHOWN_SAMPLES)], f"confidence p={args.p:g}",
              "Union-NMS"]
    fig, axes = plt.subplots(len(chosen), len(titles), figsize=(2.0 * len(titles),
                                                                1.5 * len(chosen)))
    axes = np.atleast_2d(axes)
    for row, index in enumerate(chosen):
        image, target = dataset.load(int(index))
        color = (image[:3] * 255).round().byte().permute(1, 2, 0).numpy()
        truth = target["masks"].numpy().astype(bool)
        image_id = dataset.images[index]["id"]
        draws = list(latent[image_id].samples)
        merged = confidence_masks(draws, args.p)
        union, _ = union_nms(draws)
        panels = [color, overlay_instances(color, label_map(truth))]
        for found in (plain[image_id].detections, latent[image_id].detections,
                      *draws[:SHOWN_SAMPLES], SampleSet(merged.masks, merged.scores),
                      SampleSet(union.masks, union.scores)):
            # Highest score first, so where masks overlap the best one shows.
            panels.append(overlay_instances(color, label_map(found.masks[np.argsort(-found.scores,
                                                                               kind="stable")])))
        for col, panel in enumerate(panels):
            axes[row, col].imshow(panel)
            axes[row, col].set_xticks([])
            axes[row, col].set_yticks([])
            if row == 0:
                axes[row, col].set_title(titles[col], fontsize=8)
        axes[row, 0].set_ylabel(f"image {image_id}\n{doubles[index]} double circles",
                                fontsize=7)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out} (images {[int(dataset.images[i]['id']) for i in chosen]})")


if __name__ == "__main__":
    run_script(main, "figure_samples.py")
