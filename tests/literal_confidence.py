"""The paper's Algorithm 1 (p-confidence masks) written out literally and slowly, loop
for loop, to check `segmentation.postprocess.confidence_masks` against."""

from __future__ import annotations

import math

import numpy as np

from segmentation.prediction import SampleSet


def candidates(samples: list[SampleSet], p: float, taken: np.ndarray, need: int | None = None
               ) -> list[tuple[float, np.ndarray]]:
    """One step of Algorithm 1: every candidate (score, mask) with M = `taken` chosen.

    For every mask m_h of every sample, take from each other sample the mask m_j with the
    largest |m_h n m_j \\ M| (the first such mask on a tie), keep the need - 1 samples
    (need: ceil(k p) unless given) whose overlap is largest (the first samples on a tie),
    and intersect m_h with their masks, less M; its score is the mean over those masks
    (m_h too) of s_j |c| / |m_j|, which is s_j IoU(c, m_j) as c lies inside m_j. A
    candidate with an empty part, or whose chosen overlaps include an empty one, is no
    candidate.
    """
    k = len(samples)
    need = math.ceil(k * p - 1e-9) if need is None else need
    masks = [(g, samples[g].masks[j].astype(bool), float(samples[g].scores[j]))
             for g in range(k) for j in range(len(samples[g].masks))]
    found = []
    for g_h, m_h, s_h in masks:
        free = m_h & ~taken
        if not free.any():
            continue
        per_sample = []
        for g in range(k):
            if g == g_h:
                continue
            options = [(int((free & m).sum()), m, s) for gg, m, s in masks if gg == g]
            per_sample.append(max(options, key=lambda o: o[0]) if options else (0, None, 0.0))
        order = sorted(range(len(per_sample)), key=lambda i: -per_sample[i][0])
        picked = [per_sample[i] for i in order[:need - 1]]
        if any(v == 0 for v, _, _ in picked):
            continue
        inter = free.copy()
        for _, m, _ in picked:
            inter &= m
        size = int(inter.sum())
        if size == 0:
            continue
        members = [(m_h, s_h)] + [(m, s) for _, m, s in picked]
        found.append((float(np.mean([s * size / m.sum() for m, s in members])), inter))
    return found


def literal_confidence_masks(samples: list[SampleSet], p: float, min_score: float = 0.1
                             ) -> list[tuple[np.ndarray, float]]:
    """[(mask, score)] in the order chosen: while the best candidate scores above
    `min_score`, it is chosen (the first on a tie) and M grows by it."""
    if not any(len(s.masks) for s in samples):
        return []
    taken = np.zeros(samples[0].masks.shape[1:] if len(samples[0].masks)
                     else next(s.masks.shape[1:] for s in samples if len(s.masks)), bool)
    chosen: list[tuple[np.ndarray, float]] = []
    while True:
        found = candidates(samples, p, taken)
        if not found:
            return chosen
        score, inter = max(found, key=lambda c: c[0])
        if score <= min_score:
            return chosen
        chosen.append((inter, score))
        taken |= inter
