"""Data-set metrics of a MaskRCNN checkpoint on one split (a stand-in for `picksim eval`).

    python experiments/eval_checkpoint.py --weights runs/train-probe/model.pt \
        --data data/probe --split val --json experiments/results/maskrcnn_probe_val.json

AP (IoU), AR (IoG), MR@HP (IoP), the circle double-pick rate (cup radius 4.8 px) and the
pickable area, with the predictions kept above score 0.5 as `picksim run` keeps them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO

sys.path.insert(0, str(Path(__file__).resolve().parent))

from provenance import provenance  # noqa: E402

from segmentation.checkpoint import load  # noqa: E402
from segmentation.data import ToteDataset  # noqa: E402
from segmentation.metrics import (  # noqa: E402
    circle_double_pick_rate,
    summarize,
)

CUP_RADIUS_PX = 0.012 / 0.0025


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--weights", required=True)
    parser.add_argument("--data", required=True)
    parser.add_argument("--split", default="val")
    parser.add_argument("--min-score", type=float, default=0.5)
    parser.add_argument("--json", required=True)
    args = parser.parse_args()
    model, _, meta = load(args.weights, "maskrcnn")
    dataset = ToteDataset(args.data, args.split)
    coco = COCO(str(Path(args.data) / "annotations" / f"{args.split}.json"))
    results, double, inside, area_pred, area_gt = [], 0, 0, 0.0, 0.0
    start = time.perf_counter()
    for index, info in enumerate(dataset.images):
        image, target = dataset.load(index)
        with torch.no_grad():
            out = model([image])[0]
        keep = out["scores"] >= args.min_score
        masks = (out["masks"][keep, 0] > 0.5).numpy()
        scores = out["scores"][keep].numpy()
        for mask, score in zip(masks, scores, strict=True):
            rle = mask_utils.encode(np.asfortranarray(mask.astype(np.uint8)))
            results.append({"image_id": info["id"], "category_id": 1, "score": float(score),
                            "segmentation": {"size": rle["size"],
                                             "counts": rle["counts"].decode("ascii")}})
        gt = np.zeros(image.shape[1:], np.int32)
        for k, m in enumerate(target["masks"].numpy()):
            gt[m > 0] = k + 1
        dpr = circle_double_pick_rate(masks, gt, CUP_RADIUS_PX, samples=2000, seed=index)
        double, inside = double + dpr.double, inside + dpr.inside_one
        area_pred += float(masks.sum())
        area_gt += float((gt > 0).sum())
    model_s = time.perf_counter() - start
    metrics = {"AP": summarize(coco, results, "iou")["AP"],
               "AR_IoG": summarize(coco, results, "iog")["AR"],
               "MR@HP_IoP": summarize(coco, results, "iop")["MR@HP"],
               "circle_dpr": double / inside if inside else None,
               # Both pooled over the split: sums of circles and of areas, not per-image means.
               "pickable_area": area_pred / area_gt if area_gt else None}
    result = {**provenance(), "weights": args.weights, "weights_meta": meta,
              "split": args.split, "images": len(dataset), "seconds": round(model_s, 1),
              **metrics}
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(metrics, indent=2))


if __name__ == "__main__":
    main()
