"""From K sample sets of a latent model to one set of masks: confidence masks (paper,
Algorithm 1 and section IV-B) for high precision, Union-NMS (Algorithm 2) for high recall.

Matching works on masks average-pooled by `POOL` (DESIGN: 8x), which makes the pairwise
overlaps of a few hundred masks a pair of small matrix products; the masks returned are
built at full resolution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from segmentation.prediction import Prediction, SampleSet

POOL = 8


def pooled(masks: np.ndarray, factor: int = POOL) -> np.ndarray:
    """(N, H, W) bool -> (N, ceil(H / f) * ceil(W / f)) share of each cell the mask covers."""
    n, h, w = masks.shape
    ph, pw = math.ceil(h / factor), math.ceil(w / factor)
    padded = np.zeros((n, ph * factor, pw * factor), np.float32)
    padded[:, :h, :w] = masks
    return padded.reshape(n, ph, factor, pw, factor).mean(axis=(2, 4)).reshape(n, -1)


def _stack(samples: list[SampleSet]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All masks of all samples in one stack, with their scores and sample index."""
    shapes = [s.masks.shape[1:] for s in samples if len(s.masks)]
    shape = shapes[0] if shapes else (0, 0)
    masks = np.concatenate([s.masks.reshape(-1, *shape) for s in samples]).astype(bool)
    scores = np.concatenate([s.scores for s in samples]).astype(np.float64)
    owner = np.concatenate([np.full(len(s.masks), k) for k, s in enumerate(samples)])
    return masks, scores, owner


@dataclass(frozen=True)
class ConfidenceMasks:
    """Disjoint confidence masks, their scores, and the sample masks each intersects."""

    masks: np.ndarray  # (M, H, W) bool
    scores: np.ndarray  # (M,)
    members: tuple[tuple[int, ...], ...]  # indices into the stacked sample masks

    def prediction(self, samples: tuple[SampleSet, ...] = ()) -> Prediction:
        return Prediction(masks=self.masks, scores=self.scores, samples=samples)


def confidence_masks(samples: list[SampleSet], p: float, min_score: float = 0.1
                     ) -> ConfidenceMasks:
    """Greedy p-confidence masks over k samples.

    A candidate starts from one sample mask m_h; from each other sample it takes the mask
    that overlaps m_h most outside the masks chosen so far, keeps the ceil(k p) - 1 best
    of those samples, and intersects them with m_h minus the chosen masks. Its score is
    the mean over those masks m_j of s_j IoU(candidate, m_j). The best candidate joins
    the output while its score exceeds `min_score`; outputs are disjoint and each lies
    inside every mask it was intersected from, which come from ceil(k p) samples.
    """
    if not 0.0 < p <= 1.0:
        raise ValueError(f"p must lie in (0, 1], got {p}")
    k = len(samples)
    shape = next((s.masks.shape[1:] for s in samples if len(s.masks)), None)
    if shape is None:
        return ConfidenceMasks(np.zeros((0, 0, 0), bool), np.zeros(0), ())
    masks, scores, owner = _stack(samples)
    need = math.ceil(k * p - 1e-9)
    small = pooled(masks)
    areas = np.maximum(small.sum(axis=1), 1e-9)
    groups = [np.flatnonzero(owner == g) for g in range(k)]
    taken = np.zeros(shape, bool)
    rejected = np.zeros(len(masks), bool)  # candidates whose intersection vanished at full size
    chosen_masks, chosen_scores, chosen_members = [], [], []
    while True:
        free = small * (1.0 - pooled(taken[None])[0])
        overlap = free @ small.T  # overlap[h, j] ~ |m_h n m_j \ M|
        # For every candidate h and sample g: the mask of g overlapping h most.
        best_val = np.full((len(masks), k), -1.0)
        best_idx = np.zeros((len(masks), k), int)
        for g, members_g in enumerate(groups):
            if members_g.size:
                arg = np.argmax(overlap[:, members_g], axis=1)
                best_idx[:, g] = members_g[arg]
                best_val[:, g] = overlap[np.arange(len(masks)), members_g[arg]]
        best_val[np.arange(len(masks)), owner] = -1.0  # a candidate's own sample is itself
        top = np.argsort(-best_val, axis=1, kind="stable")[:, : need - 1]
        others = np.take_along_axis(best_idx, top, axis=1)
        valid = (np.take_along_axis(best_val, top, axis=1) > 0).all(axis=1) & ~rejected
        plans = np.concatenate([np.arange(len(masks))[:, None], others], axis=1)
        inter = np.minimum(free, np.min(small[plans[:, 1:]], axis=1)) if need > 1 else free
        size = inter.sum(axis=1)
        # The intersection lies inside every member, so IoU with m_j is |c| / |m_j|.
        candidate_scores = np.where(valid & (size > 0),
                                    np.mean(scores[plans] * size[:, None] / areas[plans], axis=1),
                                    -np.inf)
        accepted = False
        for h in np.argsort(-candidate_scores, kind="stable"):  # best first, until one holds
            if candidate_scores[h] <= min_score:
                break
            plan = plans[h]
            mask = np.logical_and.reduce(masks[plan]) & ~taken
            if not mask.any():  # the pooled cells overlapped, the pixels do not
                rejected[h] = True
                continue
            union = np.logical_or(masks[plan], mask).sum(axis=(1, 2))
            score = float(np.mean(scores[plan] * mask.sum() / union))
            if score <= min_score:  # the pooled estimate was too kind
                rejected[h] = True
                continue
            chosen_masks.append(mask)
            chosen_scores.append(score)
            chosen_members.append(tuple(int(j) for j in plan))
            taken |= mask
            accepted = True
            break
        if not accepted:
            break
    out = np.stack(chosen_masks) if chosen_masks else np.zeros((0, *shape), bool)
    return ConfidenceMasks(out, np.array(chosen_scores), tuple(chosen_members))


def union_nms(samples: list[SampleSet], iou: float = 0.3, threshold: float = 0.1
              ) -> tuple[Prediction, tuple[tuple[int, ...], ...]]:
    """Union-NMS over all sample masks: greedy NMS by score at mask IoU >= iou; each kept
    mask gathers what it suppressed, and the cluster's mask is the pixels covered by more
    than `threshold` of its members (DESIGN) plus the top member itself, scored as the
    top member.

    Returns the prediction and each cluster's members (indices into the stacked masks,
    top member first).
    """
    shape = next((s.masks.shape[1:] for s in samples if len(s.masks)), None)
    if shape is None:
        return Prediction(np.zeros((0, 0, 0), bool), np.zeros(0)), ()
    masks, scores, _ = _stack(samples)
    order = np.argsort(-scores, kind="stable")
    small = pooled(masks)
    inter = small @ small.T
    areas = small.sum(axis=1)
    overlap = inter / np.maximum(areas[:, None] + areas[None, :] - inter, 1e-9)
    suppressed = np.zeros(len(masks), bool)
    clusters = []
    for i in order:
        if suppressed[i]:
            continue
        members = [int(i)] + [int(j) for j in order
                              if j != i and not suppressed[j] and overlap[i, j] >= iou]
        suppressed[members] = True
        clusters.append(tuple(members))
    # The top member is kept whole: with more than 1 / threshold members a pixel of it alone
    # would fall below the share, and Union-NMS must never return less than NMS keeps.
    out = np.stack([(masks[list(c)].mean(axis=0) > threshold) | masks[c[0]] for c in clusters])
    return Prediction(out, scores[[c[0] for c in clusters]]), tuple(clusters)
