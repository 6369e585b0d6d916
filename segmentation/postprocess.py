"""From K sample sets of a latent model to one set of masks: confidence masks (paper,
Algorithm 1 and section IV-B) for high precision, Union-NMS (Algorithm 2) for high recall.

Matching works on masks average-pooled by `POOL` (8 x 8 cells), which makes the pairwise
overlaps of a few hundred masks a pair of small matrix products; the masks returned are
built at full resolution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from segmentation.modes import check_confidence
from segmentation.prediction import Prediction, SampleSet

POOL = 8  # one packed byte is 8 pixels of a row; a cell is 8 such bytes stacked
EVALUATED = 4  # candidates checked exactly per step before a pooled bound may stop the search


def packed(masks: np.ndarray) -> np.ndarray:
    """(N, H, W) bool -> (N, H padded to 8 rows, ceil(W / 8)) bytes, 8 pixels per byte.
    Counting set bits (np.bitwise_count) gives exact areas and overlaps at an eighth of
    the memory traffic of bool arrays."""
    n, h, _ = masks.shape
    bits = np.packbits(masks, axis=2)
    rows = -h % POOL
    return np.pad(bits, ((0, 0), (0, rows), (0, 0))) if rows else bits


def pooled(bits: np.ndarray) -> np.ndarray:
    """Packed masks -> (N, cells): the share of each 8 x 8 cell that a mask covers. The
    8 row counts of a cell are added as uint8 (at most 64): 3x faster than in float."""
    n, h, wb = bits.shape
    counts = np.bitwise_count(bits).reshape(n, h // POOL, POOL, wb)
    total = counts[:, :, 0].copy()
    for row in range(1, POOL):
        total += counts[:, :, row]
    return total.reshape(n, -1).astype(np.float32) / (POOL * POOL)


def _gram(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b.T through torch, whose thread count the caller configures. (numpy's BLAS
    starts threads of its own, which fight torch's still-spinning ones: 2-6x slower;
    keeping the small updates in numpy or einsum measured slower too.)"""
    return (torch.from_numpy(a) @ torch.from_numpy(b).T).numpy()


def _shape(samples: list[SampleSet]) -> tuple[int, ...]:
    """The image size of a list of samples: a sample with masks tells it; failing that, an
    empty (0, H, W) stack still carries it."""
    fallback = tuple(samples[0].masks.shape[1:]) if samples else (0, 0)
    return next((tuple(s.masks.shape[1:]) for s in samples if len(s.masks)), fallback)


def _stack(samples: list[SampleSet], pack: bool = False
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All masks of all samples in one stack (`pack`: packed per sample, which spares
    copying the full-size masks), with their scores and sample index."""
    shape = _shape(samples)
    parts = [s.masks.reshape(-1, *shape).astype(bool, copy=False) for s in samples]
    masks = np.concatenate([packed(m) for m in parts] if pack else parts)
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


def confidence_masks(samples: list[SampleSet], p: float, min_score: float = 0.1,
                     need: int | None = None) -> ConfidenceMasks:
    """Greedy p-confidence masks over k samples.

    A candidate starts from one sample mask m_h; from each other sample it takes the mask
    that overlaps m_h most outside the masks chosen so far, keeps the need - 1 best of
    those samples (need: ceil(k p) by default; the reference implementation takes
    int(k p)), and intersects them with m_h minus the chosen masks. Its score is the mean
    over those masks m_j of s_j IoU(candidate, m_j). The best candidate joins the output
    while its score exceeds `min_score`; outputs are disjoint and each lies inside every
    mask it was intersected from, which come from `need` samples.
    """
    check_confidence(p)
    k = len(samples)
    need = math.ceil(k * p - 1e-9) if need is None else need
    if not 1 <= need <= max(k, 1):
        raise ValueError(f"a confidence mask needs 1 to {k} samples, got {need}")
    shape = _shape(samples)
    if not any(len(s.masks) for s in samples):
        return ConfidenceMasks(np.zeros((0, *shape), bool), np.zeros(0), ())
    bits, scores, owner = _stack(samples, pack=True)
    n = len(bits)
    small = pooled(bits)
    areas = small.sum(axis=1, dtype=np.float64) * (POOL * POOL)  # exact: counts / 64 in float32
    # Entry n stands for "no mask" (a padded slot below): score 0, area 1.
    scores_n, areas_n = np.append(scores, 0.0), np.append(np.maximum(areas, 1.0), 1.0)
    # overlap[h, j] ~ |m_h n m_j \ M| in cells, kept up to date as M (the chosen masks)
    # grows; column n is -1, the value of a padded slot below.
    overlap = np.full((n, n + 1), -1.0, np.float32)
    overlap[:, :n] = _gram(small, small)
    # Each sample's mask indices in one row, padded with n.
    groups = [np.flatnonzero(owner == g) for g in range(k)]
    index = np.full((k, max(len(g) for g in groups)), n)
    for g, members in enumerate(groups):
        index[g, :len(members)] = members
    samples_k = np.arange(k)
    taken = np.zeros(bits.shape[1:], bits.dtype)
    rejected = np.zeros(n, bool)  # candidates whose intersection proved empty or too weak
    plans = np.zeros((n, need), int)
    guess = np.full(n, -np.inf)
    weight = np.zeros(n)  # mean over a plan's masks of s_j / |m_j|: score = weight |c|
    stale = np.arange(n)  # candidates whose overlaps changed since their plan was made
    # Exact (score, size, intersection) of checked candidates. A candidate whose mask misses
    # the cells of a newly chosen mask keeps its plan, and its intersection (inside its
    # mask) misses the chosen pixels, so its entry stays true until it turns stale.
    exact: dict[int, tuple[float, float, np.ndarray]] = {}

    def replan(rows: np.ndarray) -> None:
        """For candidates `rows`: from each other sample the mask overlapping most, the
        need - 1 samples overlapping most, and the pooled estimate of the score."""
        r = np.arange(len(rows))[:, None]
        # numpy's reductions over a short last axis are slow; torch's max takes a third of
        # the time and, like argmax, returns the first of equal values.
        values, arg = torch.from_numpy(overlap[rows][:, index]).max(dim=2)  # over (rows, k, w)
        best_val, best_idx = values.numpy(), index[samples_k, arg.numpy()]
        best_val[r[:, 0], owner[rows]] = -1.0  # its own sample is itself
        top = np.argsort(-best_val, axis=1, kind="stable")[:, : need - 1]
        top_val = best_val[r, top]
        free = overlap[rows, rows]
        estimate = np.minimum(free, top_val.min(axis=1)) if need > 1 else free
        plan = np.concatenate([rows[:, None], best_idx[r, top]], 1)
        plans[rows] = plan
        valid = (top_val > 0).all(axis=1) & (free > 0) & ~rejected[rows]
        # The intersection lies inside every member, so IoU with m_j is |c| / |m_j|.
        weight[rows] = (scores_n[plan] / areas_n[plan]).mean(axis=1)
        guess[rows] = np.where(valid, weight[rows] * estimate * (POOL * POOL), -np.inf)

    chosen_bits, chosen_scores, chosen_members = [], [], []
    while True:
        if len(stale):
            replan(stale)
        best: tuple[float, int, np.ndarray] | None = None
        checked = 0
        for h in np.argsort(-guess, kind="stable"):  # best pooled estimate first
            if guess[h] <= min_score or (checked >= EVALUATED and guess[h] <= best[0]):
                break  # the rest cannot beat the best exact score (pooled bounds)
            if h not in exact:
                inter = np.bitwise_and.reduce(bits[plans[h]], axis=0) & ~taken
                size = float(np.bitwise_count(inter).sum())
                exact[h] = (float(weight[h] * size), size, inter)
            score, size, inter = exact[h]
            if size == 0 or score <= min_score:  # pooled cells overlapped, the pixels do not
                rejected[h], guess[h] = True, -np.inf
                continue
            checked += 1
            if best is None or score > best[0]:
                best = (score, int(h), inter)
        stale = np.zeros(0, int)
        if best is None:
            if guess.max() > min_score:
                continue  # all checked ones were rejected: try the next ones
            break
        score, h, inter = best
        chosen_bits.append(inter)
        chosen_scores.append(score)
        chosen_members.append(tuple(int(j) for j in plans[h]))
        taken |= inter
        gained = pooled(inter[None])[0]
        cells = np.flatnonzero(gained)
        part = small[:, cells]
        stale = np.flatnonzero(part.any(axis=1))
        rejected[stale] = False  # a new plan may intersect where the old one did not
        for h in stale.tolist():
            exact.pop(h, None)
        # Whole rows (a mask missing the cells adds 0), cheaper than a stale x stale block.
        overlap[stale, :n] -= _gram(part[stale] * gained[cells], part)
    if not chosen_bits:
        return ConfidenceMasks(np.zeros((0, *shape), bool), np.zeros(0), ())
    out = np.unpackbits(np.stack(chosen_bits), axis=2, count=shape[1])[:, :shape[0]].astype(bool)
    return ConfidenceMasks(out, np.array(chosen_scores), tuple(chosen_members))


def union_nms(samples: list[SampleSet], iou: float = 0.3, threshold: float = 0.1,
              keep_top: bool = True, area_share: float = 0.0
              ) -> tuple[Prediction, tuple[tuple[int, ...], ...]]:
    """Union-NMS over all sample masks: greedy NMS by score at mask IoU >= iou; each kept
    mask gathers what it suppressed, and the cluster's mask is the pixels covered by more
    than `threshold` of its members (with `keep_top`, plus the top member itself), scored
    as the top member. A cluster whose mask is smaller than `area_share` of its members'
    mean area is dropped (the reference implementation: 0.1, without `keep_top`).

    Returns the prediction and each cluster's members (indices into the stacked masks,
    top member first).
    """
    shape = _shape(samples)
    if not any(len(s.masks) for s in samples):
        return Prediction(np.zeros((0, *shape), bool), np.zeros(0)), ()
    masks, scores, _ = _stack(samples)
    order = np.argsort(-scores, kind="stable")
    small = pooled(packed(masks))
    inter = _gram(small, small)
    areas = small.sum(axis=1)
    overlap = inter / np.maximum(areas[:, None] + areas[None, :] - inter, 1e-9)
    suppressed = np.zeros(len(masks), bool)
    clusters = []
    for i in order:
        if suppressed[i]:
            continue
        joins = order[~suppressed[order] & (overlap[i, order] >= iou) & (order != i)]
        members = [int(i), *(int(j) for j in joins)]
        suppressed[members] = True
        clusters.append(tuple(members))
    # The top member is kept whole: with more than 1 / threshold members a pixel of it alone
    # would fall below the share, and Union-NMS must never return less than NMS keeps.
    out = np.zeros((len(clusters), *shape), bool)
    cells_per_row = math.ceil(shape[1] / POOL)
    for c, members in enumerate(clusters):
        # Only the rows and columns of 8 x 8 cells that some member touches.
        cells = np.flatnonzero(small[list(members)].any(axis=0))
        if not cells.size:  # members without a pixel (a mask can be empty)
            continue
        r0, r1 = cells.min() // cells_per_row * POOL, (cells.max() // cells_per_row + 1) * POOL
        columns = cells % cells_per_row
        c0, c1 = columns.min() * POOL, (columns.max() + 1) * POOL
        window = masks[list(members), r0:r1, c0:c1]
        covered = window.sum(axis=0) > threshold * len(members)
        out[c, r0:r1, c0:c1] = covered | window[0] if keep_top else covered
    if area_share > 0:
        member_area = np.array([masks[list(m)].sum() / len(m) for m in clusters])
        kept = out.sum(axis=(1, 2)) >= area_share * member_area
        out, clusters = out[kept], [c for c, k in zip(clusters, kept, strict=True) if k]
    return Prediction(out, scores[[c[0] for c in clusters]]), tuple(clusters)
