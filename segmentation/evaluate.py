"""Data-set evaluation of the paper (Table II, Table III, the double-pick and calibration
figures) for the predictions the robot would get (segmentation.inference: the same score
cut-off and seeding), and for the latent model the confidence masks or Union-NMS of its
K samples.

Model outputs are cached per image (`cache/<model>.jsonl`, RLE masks, appended as they
are made, so a run resumes and re-plotting never re-runs a model); every row's metrics go
into `metrics.json`, which later calls extend (MaskRCNN one call, the latent model
another), and tables and plots are redrawn from it.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO
from tqdm import tqdm

from segmentation.checkpoint import load
from segmentation.data import ToteDataset
from segmentation.digest import weights_key
from segmentation.inference import (
    TEXT_RULE,
    SampleRule,
    combine,
    detect,
    draw_samples,
    sample_generator,
    score_floor,
)
from segmentation.jsonl import read_jsonl
from segmentation.maskrcnn import image_tensor
from segmentation.metrics import (
    CORRECT_IOU,
    best_overlaps,
    circle_double_pick_rate,
    erode,
    generalized_energy_distance,
    iop_quantiles,
    label_map,
    pickable_area,
    roc_auc,
    sample_diversity,
    summarize,
)
from segmentation.prediction import SampleSet

CIRCLES_PER_IMAGE = 2000
P_SWEEP = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
EROSION_PX = (1, 2, 3, 4, 6)
QUANTILES = (0.05, 0.25, 0.5)
ROW_ORDER = ("Oracle", "MaskRCNN", "Latent Union NMS", "Latent Confidence Mask",
             "Latent Prior Mean")


@dataclass(frozen=True)
class Cached:
    """One image's model outputs: detections (MaskRCNN or the prior mean), and samples."""

    image_id: int
    detections: SampleSet
    samples: tuple[SampleSet, ...]
    seconds: float


def _encode(found: SampleSet) -> list[list[Any]]:
    if not len(found.masks):
        return []
    rles = mask_utils.encode(np.asfortranarray(found.masks.transpose(1, 2, 0).astype(np.uint8)))
    return [[r["counts"].decode("ascii"), float(s)] for r, s in zip(rles, found.scores,
                                                                       strict=True)]


def _decode(items: list[list[Any]], shape: tuple[int, int]) -> SampleSet:
    if not items:
        return SampleSet(np.zeros((0, *shape), bool), np.zeros(0))
    rles = [{"size": list(shape), "counts": c.encode("ascii")} for c, _ in items]
    masks = mask_utils.decode(rles).transpose(2, 0, 1).astype(bool)
    return SampleSet(masks, np.array([s for _, s in items]))


def read_cache(path: Path, shape: tuple[int, int]) -> dict[int, Cached]:
    """The cached images by id; an image on a torn last line is predicted again."""
    return {r["image_id"]: Cached(r["image_id"], _decode(r["detections"], shape),
                                  tuple(_decode(s, shape) for s in r["samples"]), r["seconds"])
            for r in read_jsonl(path)[0]}


def predict_split(dataset: ToteDataset, model: str, weights: Path | None, samples: int,
                  seed: int, cache: Path, progress: bool = True, floor: float | None = None
                  ) -> list[Cached]:
    """Every image's outputs, from the cache where present, else from the model (its
    samples seeded as the robot's segmenter seeds them, segmentation.inference, and kept
    down to score `floor`, default MIN_SCORE)."""
    shape = (dataset.images[0]["height"], dataset.images[0]["width"])
    done = read_cache(cache, shape)
    todo = [i for i, info in enumerate(dataset.images) if info["id"] not in done]
    if todo and model != "oracle":
        network = load(weights, model)[0].eval()
    cache.parent.mkdir(parents=True, exist_ok=True)
    with open(cache, "a") as out:
        for index in tqdm(todo, desc=f"{model} on {len(todo)} images", unit="img",
                          disable=not progress):
            image_id = dataset.images[index]["id"]
            start = time.perf_counter()
            draws: tuple[SampleSet, ...] = ()
            if model == "oracle":
                masks = dataset.truth_masks(index).astype(bool)
                found = SampleSet(masks, np.ones(len(masks)))
            else:
                color, height = dataset.arrays(index)
                image = image_tensor(color, height)
                with score_floor(network, floor):
                    found = detect(network, image)
                    if model == "latent":
                        draws = draw_samples(network, image, samples,
                                             sample_generator(seed, color, height), floor=floor)
            seconds = time.perf_counter() - start
            out.write(json.dumps({"image_id": image_id, "detections": _encode(found),
                                  "samples": [_encode(s) for s in draws],
                                  "seconds": seconds}) + "\n")
            out.flush()
            done[image_id] = Cached(image_id, found, draws, seconds)
    return [done[info["id"]] for info in dataset.images]


def row_metrics(coco: COCO, truths: list[np.ndarray], image_ids: list[int],
                predictions: list[SampleSet], cup_radius_px: float, full: bool = True,
                label: str = "", progress: bool = False) -> dict[str, Any]:
    """The metrics of one way of predicting, over the split; `cup_radius_px` is the circle
    of the circle double-pick rate (the robot's cup). `full=False` skips the COCO
    metrics (the p sweep and erosion curves need only the double-pick figures)."""
    double = inside = 0
    best_iou, scores, best_iop = [], [], []
    results = []
    images = tqdm(zip(truths, predictions, image_ids, strict=True), total=len(truths),
                  desc=f"metrics: {label}", unit="img", disable=not progress, leave=False)
    for index, (gt, found, image_id) in enumerate(images):
        shape = gt.shape[1:]
        dpr = circle_double_pick_rate(found.masks, label_map(gt), cup_radius_px,
                                      samples=CIRCLES_PER_IMAGE, seed=index)
        double, inside = double + dpr.double, inside + dpr.inside_one
        iou, iop = best_overlaps(found.masks, gt)
        best_iop.extend(iop.tolist())
        if full:
            best_iou.extend(iou.tolist())
            scores.extend(found.scores.tolist())
            for rle, score in zip(_encode(found), found.scores, strict=True):
                results.append({"image_id": image_id, "category_id": 1, "score": float(score),
                                "segmentation": {"size": list(shape), "counts": rle[0]}})
    row: dict[str, Any] = {
        "circle_dpr": double / inside if inside else math.nan, "circles_inside_one": inside,
        # Pooled over the split: sums of circles and of areas, not means of per-image rates.
        "pickable_area": pickable_area([p.masks for p in predictions], truths),
        "iop_quantiles": dict(zip((str(q) for q in QUANTILES),
                                  iop_quantiles(np.array(best_iop), QUANTILES), strict=True)),
        "predictions": sum(len(p.masks) for p in predictions)}
    if full:
        row.update(AP=summarize(coco, results, "iou")["AP"] if results else 0.0,
                   AR=summarize(coco, results, "iog")["AR"] if results else 0.0,
                   MR_HP=summarize(coco, results, "iop")["MR@HP"] if results else 0.0,
                   roc_auc=roc_auc(np.array(scores), np.array(best_iou) >= CORRECT_IOU))
        row["results"] = results
        row["calibration"] = [[round(a, 4), round(b, 4)] for a, b in zip(scores, best_iou,
                                                                         strict=True)]
    return row


def _erode(found: SampleSet, px: int) -> SampleSet:
    """The erosion baseline: every mask shrunk by a disc, as `picksim run --erode` does."""
    return SampleSet(erode(found.masks, px), found.scores)


def _timed(work: Callable[[], Any]) -> tuple[Any, float]:
    start = time.perf_counter()
    out = work()
    return out, time.perf_counter() - start


def evaluate(data: Path, split: str, model: str, out: Path, weights: Path | None = None,
             modes: tuple[str, ...] = ("confidence", "union", "mean"), p: float = 0.9,
             samples: int = 16, seed: int = 0, progress: bool = True, *, cup_radius_m: float,
             rule: SampleRule = TEXT_RULE) -> dict[str, Any]:
    """Run (or reuse) the model on the split, add its rows to OUT/metrics.json, write
    predictions, tables and plots; returns the updated metrics document. `cup_radius_m`:
    the robot's suction cup (picksim.robot.gripper), the circle of the circle double-pick
    rate; `rule`: how a latent model's samples are merged."""
    dataset = ToteDataset(data, split)
    coco = COCO(str(Path(data) / "annotations" / f"{split}.json"))
    key = model if model == "oracle" else f"{model}-{weights_key(weights)}"
    if model == "latent":  # "content": samples seeded by the image's bytes (not its id)
        key += f"-K{samples}-seed{seed}-content"
        floor = min(rule.floor("confidence"), rule.floor("union"))
        key += "" if floor == TEXT_RULE.floor("confidence") else f"-floor{floor:g}"
    cached = predict_split(dataset, model, weights, samples, seed,
                           out / "cache" / f"{key}.jsonl", progress,
                           floor if model == "latent" else None)
    truths = [dataset.truth_masks(i).astype(bool) for i in range(len(dataset))]
    ids = [c.image_id for c in cached]
    rows: dict[str, dict[str, Any]] = {}
    timing = {"images": len(cached), "model_s": sum(c.seconds for c in cached)}
    start = time.perf_counter()
    sweep: dict[str, Any] = {}

    def score(label: str, found: list[SampleSet], full: bool = True) -> dict[str, Any]:
        return row_metrics(coco, truths, ids, found, cup_radius_m / dataset.pixel_size, full,
                           label, progress)

    if model == "oracle":
        rows["Oracle"] = score("oracle", [c.detections for c in cached])
    elif model == "maskrcnn":
        found = [c.detections for c in cached]
        rows["MaskRCNN"] = score("MaskRCNN", found)
        sweep["erosion"] = {str(px): score(f"MaskRCNN eroded {px} px",
                                           [_erode(f, px) for f in found], full=False)
                            for px in EROSION_PX}
    else:
        draws = [list(c.samples) for c in cached]
        post = 0.0
        if "mean" in modes:
            rows["Latent Prior Mean"] = score("prior mean", [c.detections for c in cached])
        if "union" in modes:
            merged, seconds = _timed(lambda: [combine(d, "union", p, rule) for d in draws])
            post += seconds
            rows["Latent Union NMS"] = score("Union-NMS", [SampleSet(m.masks, m.scores)
                                                           for m in merged])
        if "confidence" in modes:
            for level in sorted({*P_SWEEP, p}):
                merged, seconds = _timed(lambda level=level: [combine(d, "confidence", level,
                                                                      rule) for d in draws])
                post += seconds
                found = [SampleSet(m.masks, m.scores) for m in merged]
                row = score(f"confidence p={level:g}", found, full=level == p)
                if level == p:
                    rows["Latent Confidence Mask"] = {"p": p, **row}
                sweep.setdefault("confidence", {})[f"{level:g}"] = {
                    k: v for k, v in row.items() if k not in ("results", "calibration")}
        timing["postprocess_s"] = post
        diversity = [sample_diversity([s.masks for s in d]) for d in draws]
        # D^2_GED of the K samples against the one ground truth per image (lower: the
        # samples are right, and spread where they are wrong).
        ged = [generalized_energy_distance([s.masks for s in d], [t], diversity=v)
               for d, t, v in zip(draws, truths, diversity, strict=True)]
        rows_diversity = {"mean_sample_diversity": float(np.mean(diversity)),
                          "mean_ged": float(np.mean(ged)),
                          "count_std": float(np.mean([np.std([len(s.masks) for s in d])
                                                      for d in draws]))}
        sweep["samples"] = {"K": samples, **rows_diversity}
    timing["metrics_s"] = time.perf_counter() - start - timing.get("postprocess_s", 0.0)
    return _store(out, rows, sweep, timing, model, key, data, split)


def _store(out: Path, rows: dict[str, dict[str, Any]], sweep: dict[str, Any],
           timing: dict[str, Any], model: str, key: str, data: Path, split: str
           ) -> dict[str, Any]:
    """Merge into OUT/metrics.json (atomically), write each row's COCO results."""
    path = out / "metrics.json"
    doc = json.loads(path.read_text()) if path.exists() else {"rows": {}, "curves": {},
                                                              "timing": {}, "models": {}}
    if doc.get("data") not in (None, str(data)) or doc.get("split") not in (None, split):
        raise ValueError(f"{path} holds another data set or split ({doc.get('data')}, "
                         f"{doc.get('split')}); choose another --out")
    doc.update(data=str(data), split=split)
    for label, row in rows.items():
        results, calibration = row.pop("results"), row.pop("calibration")
        name = label.lower().replace(" ", "_")
        _write(out / f"predictions_{name}.json", json.dumps(results))
        _write(out / f"calibration_{name}.json", json.dumps(calibration))
        doc["rows"][label] = {**row, "model": key, "predictions_file": f"predictions_{name}.json",
                              "calibration_file": f"calibration_{name}.json"}
    doc["curves"].update({f"{model}:{k}": v for k, v in sweep.items()})
    doc["timing"][model] = timing
    doc["models"][model] = key
    _write(path, json.dumps(doc, indent=2, allow_nan=True))
    return doc


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text + "\n")
    tmp.replace(path)


def ordered_rows(doc: dict[str, Any]) -> Iterator[tuple[str, dict[str, Any]]]:
    for label in ROW_ORDER:
        if label in doc["rows"]:
            yield label, doc["rows"][label]
