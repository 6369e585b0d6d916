"""Data-set metrics of the paper (Table II, Table III, the double-pick figure) and sample
diversity, on top of pycocotools (COCO matching is not re-implemented).

- `summarize(coco_gt, results, overlap)`: AP (COCO segm, IoU 0.50:0.05:0.95, 101-point),
  AR (recall averaged over the same thresholds) and MR@HP, with the overlap between a
  prediction P and a ground truth G taken as IoU, IoP = |P n G| / |P| or IoG = |P n G| / |G|.
- `circle_double_pick_rate`: circles of the gripper's cup radius inside exactly one
  predicted mask (N), of which D touch more than one ground-truth instance; DPR = D / N.
- `pickable_area`, `best_overlaps` (with IoU >= CORRECT_IOU a prediction is correct, for
  `roc_auc`), `iop_quantiles`, `set_distance`, `sample_diversity`,
  `generalized_energy_distance`.
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import cv2
import numpy as np
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval
from scipy import stats
from scipy.optimize import linear_sum_assignment

OVERLAPS = ("iou", "iop", "iog")
HIGH_PRECISION = (0.75, 0.80, 0.85, 0.90, 0.95)  # MR@HP's precision levels and thresholds
CORRECT_IOU = 0.5  # a prediction is correct when its best IoU reaches this (score ROC)


class OverlapEval(COCOeval):
    """COCOeval whose overlap is IoU, IoP or IoG; matching and accumulation are COCO's."""

    def __init__(self, coco_gt: COCO, coco_dt: COCO, overlap: str) -> None:
        if overlap not in OVERLAPS:
            raise ValueError(f"overlap must be one of {OVERLAPS}, got {overlap!r}")
        super().__init__(coco_gt, coco_dt, iouType="segm")
        self.overlap = overlap

    def computeIoU(self, imgId: int, catId: int) -> np.ndarray | list:  # noqa: N802 (COCO API)
        if self.overlap == "iou":
            return super().computeIoU(imgId, catId)
        gts = self._gts[imgId, catId] if self.params.useCats else [
            g for c in self.params.catIds for g in self._gts[imgId, c]]
        dts = self._dts[imgId, catId] if self.params.useCats else [
            d for c in self.params.catIds for d in self._dts[imgId, c]]
        if not gts or not dts:
            return []
        # Best score first and at most maxDets, as COCOeval's own computeIoU orders them.
        order = np.argsort([-d["score"] for d in dts], kind="mergesort")
        dts = [dts[i] for i in order][: self.params.maxDets[-1]]
        d = [x["segmentation"] for x in dts]
        g = [x["segmentation"] for x in gts]
        if self.overlap == "iop":  # the crowd overlap of pycocotools is |d n g| / |d|
            return mask_utils.iou(d, g, [1] * len(g))
        return np.asarray(mask_utils.iou(g, d, [1] * len(d))).T  # |d n g| / |g|


def summarize(coco_gt: COCO, results: list[dict[str, Any]], overlap: str = "iou"
              ) -> dict[str, float]:
    """AP, AR and MR@HP (fractions in [0, 1]) of COCO result dicts; `results` is not changed."""
    if not results:
        return {"AP": 0.0, "AR": 0.0, "MR@HP": 0.0}
    with contextlib.redirect_stdout(io.StringIO()):  # pycocotools prints its progress
        coco_dt = coco_gt.loadRes(copy.deepcopy(results))
        evaluation = OverlapEval(coco_gt, coco_dt, overlap)
        evaluation.evaluate()
        evaluation.accumulate()
    precision = evaluation.eval["precision"][:, :, 0, 0, -1]  # (T, R): one class, all areas
    recall = evaluation.eval["recall"][:, 0, 0, -1]  # (T,)
    valid = precision[precision > -1]
    thresholds = evaluation.params.iouThrs
    rec_points = evaluation.params.recThrs
    best = []
    for tau in HIGH_PRECISION:
        t = int(np.argmin(np.abs(thresholds - tau)))
        for p in HIGH_PRECISION:
            reached = rec_points[precision[t] >= p]
            best.append(float(reached.max()) if reached.size else 0.0)
    return {"AP": float(valid.mean()) if valid.size else 0.0,
            "AR": float(recall[recall > -1].mean()) if (recall > -1).any() else 0.0,
            "MR@HP": float(np.mean(best))}


def disc(radius_px: float) -> np.ndarray:
    """The pixels within `radius_px` of a centre pixel, as a bool stencil."""
    r = int(math.floor(radius_px))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    return xx * xx + yy * yy <= radius_px * radius_px


def erode(masks: np.ndarray, radius_px: float) -> np.ndarray:
    """(N, H, W) bool masks eroded by a disc; outside the image counts as background.
    (OpenCV: about 30x faster than scipy.ndimage here, same result.)"""
    stencil = disc(radius_px).astype(np.uint8)
    return np.stack([cv2.erode(m.view(np.uint8), stencil, borderType=cv2.BORDER_CONSTANT,
                               borderValue=0).astype(bool) for m in masks]
                    ) if len(masks) else masks.copy()


def dilate(masks: np.ndarray, radius_px: float) -> np.ndarray:
    """(N, H, W) bool masks dilated by a disc."""
    stencil = disc(radius_px).astype(np.uint8)
    return np.stack([cv2.dilate(m.view(np.uint8), stencil, borderType=cv2.BORDER_CONSTANT,
                                borderValue=0).astype(bool) for m in masks]
                    ) if len(masks) else masks.copy()


def label_map(masks: np.ndarray) -> np.ndarray:
    """(N, H, W) masks as one (H, W) id map 1..N, 0 where none is; where masks overlap the
    earlier one keeps the pixel (give predictions best first)."""
    labels = np.zeros(masks.shape[1:], np.int32)
    for k, mask in enumerate(masks):
        labels[mask & (labels == 0)] = k + 1
    return labels


@dataclass(frozen=True)
class CircleDPR:
    inside_one: int  # N: sampled circles inside exactly one predicted mask
    double: int  # D: of those, circles touching more than one ground-truth instance

    @property
    def rate(self) -> float:
        """D / N; nan when no circle fits inside any single prediction."""
        return self.double / self.inside_one if self.inside_one else math.nan


def double_pick_sites(pred_masks: np.ndarray, gt_instances: np.ndarray, radius_px: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel, for a cup of `radius_px` centred there: (H, W) bool maps of "the cup lies
    inside exactly one predicted mask" and "... and touches more than one ground-truth
    instance" (a double pick).

    pred_masks: (N, H, W) bool; gt_instances: (H, W) int, 0 background.
    """
    h, w = gt_instances.shape
    inside = erode(np.ascontiguousarray(pred_masks, dtype=bool), radius_px).sum(axis=0)
    ids = [i for i in np.unique(gt_instances) if i != 0]
    touched = dilate(np.stack([gt_instances == i for i in ids]) if ids else
                     np.zeros((0, h, w), bool), radius_px).sum(axis=0)
    one = inside == 1
    return one, one & (touched > 1)


def circle_double_pick_rate(pred_masks: np.ndarray, gt_instances: np.ndarray,
                            radius_px: float, samples: int = 5000, seed: int = 0
                            ) -> CircleDPR:
    """Simulated double picks by circle sampling (the paper's Section IV; docs/SEGMENTATION.md,
    "Data-set evaluation").

    pred_masks: (N, H, W) bool; gt_instances: (H, W) int, 0 background.
    """
    h, w = gt_instances.shape
    one, double = double_pick_sites(pred_masks, gt_instances, radius_px)
    rng = np.random.default_rng(seed)
    rows, cols = rng.integers(0, h, samples), rng.integers(0, w, samples)
    return CircleDPR(inside_one=int(one[rows, cols].sum()), double=int(double[rows, cols].sum()))


def pickable_area(pred_masks: list[np.ndarray], gt_masks: list[np.ndarray]) -> float:
    """Predicted area over ground-truth area, pooled over images (sums, not a mean of
    ratios): each image's (N, H, W) predictions, overlaps counted twice, against the union
    of its (G, H, W) truths."""
    gt = sum(int(g.any(axis=0).sum()) for g in gt_masks if len(g))
    return sum(float(p.sum()) for p in pred_masks) / gt if gt else math.nan


def _intersections(pred: np.ndarray, gt: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(P, G) pixel counts of |p n g|, with each prediction's and each truth's area."""
    p = pred.reshape(len(pred), -1).astype(np.float64)
    g = gt.reshape(len(gt), -1).astype(np.float64)
    return p @ g.T, p.sum(1), g.sum(1)


def _ratio(inter: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    denominator = np.broadcast_to(denominator, inter.shape)
    return np.divide(inter, denominator, out=np.zeros_like(inter), where=denominator > 0)


def _overlap_matrix(pred: np.ndarray, gt: np.ndarray, kind: str) -> np.ndarray:
    """(P, G) IoU, IoP or IoG between boolean mask stacks."""
    inter, size_p, size_g = _intersections(pred, gt)
    if kind == "iop":
        return _ratio(inter, size_p[:, None])
    if kind == "iog":
        return _ratio(inter, size_g[None, :])
    return _ratio(inter, size_p[:, None] + size_g[None, :] - inter)


def best_overlaps(pred_masks: np.ndarray, gt_masks: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Each prediction's IoU and IoP with the ground truth that maximises each, from one
    intersection count (0 where there is no ground truth)."""
    if len(pred_masks) == 0 or len(gt_masks) == 0:
        return np.zeros(len(pred_masks)), np.zeros(len(pred_masks))
    inter, size_p, size_g = _intersections(pred_masks, gt_masks)
    iou = _ratio(inter, size_p[:, None] + size_g[None, :] - inter)
    return iou.max(axis=1), _ratio(inter, size_p[:, None]).max(axis=1)


def truths_found(pred_masks: np.ndarray, gt_masks: np.ndarray, iou: float = CORRECT_IOU
                 ) -> np.ndarray:
    """(G,) bool: whether some prediction overlaps each ground-truth mask by at least `iou`."""
    if len(pred_masks) == 0 or len(gt_masks) == 0:
        return np.zeros(len(gt_masks), bool)
    return (_overlap_matrix(pred_masks, gt_masks, "iou") >= iou).any(axis=0)


def roc_auc(scores: np.ndarray, correct: np.ndarray) -> float:
    """Area under the ROC curve of scores predicting `correct` (nan without both classes)."""
    scores, correct = np.asarray(scores, float), np.asarray(correct, bool)
    n_pos, n_neg = int(correct.sum()), int((~correct).sum())
    if n_pos == 0 or n_neg == 0:
        return math.nan
    ranks = stats.rankdata(scores)
    return float((ranks[correct].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def iop_quantiles(best_iop: np.ndarray, quantiles: tuple[float, ...] = (0.05, 0.25, 0.5)
                  ) -> list[float]:
    """Quantiles of the predictions' IoP with the ground truth each lies most inside (the
    second output of `best_overlaps`, pooled over images); nan without predictions."""
    if len(best_iop) == 0:
        return [math.nan] * len(quantiles)
    return [float(q) for q in np.quantile(best_iop, quantiles)]


def _matched_distance(iou: np.ndarray) -> float:
    """1 - (sum of Hungarian-matched IoUs) / max(|A|, |B|) from the (|A|, |B|) IoU matrix."""
    rows, cols = iou.shape
    if rows == 0 and cols == 0:
        return 0.0
    if rows == 0 or cols == 0:
        return 1.0
    matched_rows, matched_cols = linear_sum_assignment(-iou)
    return 1.0 - float(iou[matched_rows, matched_cols].sum()) / max(rows, cols)


def set_distance(a: np.ndarray, b: np.ndarray) -> float:
    """1 - (sum of Hungarian-matched IoUs) / max(|A|, |B|) between two instance sets."""
    if len(a) == 0 or len(b) == 0:
        return _matched_distance(np.zeros((len(a), len(b))))
    return _matched_distance(_overlap_matrix(a, b, "iou"))


def _pairwise_distances(sets: list[np.ndarray]) -> list[float]:
    """`set_distance` of every pair i < j of the sets (in `combinations` order), from one
    intersection count of all their masks together: K samples of 20 masks each are 120
    pairs, and the masks are flattened once, not once per pair. The same numbers as pair by
    pair: the counts are whole numbers below 2^24, exact in float32 whatever the order of
    the sums."""
    sizes = [len(s) for s in sets]
    if not sum(sizes):
        return [0.0 for _ in combinations(range(len(sets)), 2)]
    flat = np.concatenate([s.reshape(len(s), -1) for s in sets if len(s)]).astype(np.float32)
    inter = (flat @ flat.T).astype(np.float64)
    area = np.diag(inter)
    iou = _ratio(inter, area[:, None] + area[None, :] - inter)
    starts = np.concatenate([[0], np.cumsum(sizes)])
    return [_matched_distance(iou[starts[i]:starts[i + 1], starts[j]:starts[j + 1]])
            for i, j in combinations(range(len(sets)), 2)]


def sample_diversity(samples: list[np.ndarray]) -> float:
    """Mean set distance between pairs of samples: 0 when every sample is the same."""
    distances = _pairwise_distances(samples)
    return float(np.mean(distances)) if distances else 0.0


def generalized_energy_distance(samples: list[np.ndarray], truths: list[np.ndarray],
                                diversity: float | None = None) -> float:
    """D^2_GED = 2 E d(S, Y) - E d(S, S') - E d(Y, Y') with the instance-set distance;
    `diversity`: E d(S, S') where the caller has it already (`sample_diversity`)."""
    cross = np.mean([set_distance(s, y) for s in samples for y in truths])
    diversity = sample_diversity(samples) if diversity is None else diversity
    return float(2 * cross - diversity - sample_diversity(truths))
