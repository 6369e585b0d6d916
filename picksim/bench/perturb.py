"""Perturbed oracles: the true masks, wrong on purpose, to calibrate the robot as a sensor.

A benchmark's double-pick rate means something only if it moves when the masks go wrong
(docs/PROTOCOL.md, "Calibration: perturbed oracles"). These segmenters make the three errors a real
model makes, by a known amount, on the ground truth of the visible surface:

- merge: touching bags joined into one mask (each touching pair with probability q),
- bleed: every mask grown by n pixels over its neighbours,
- split: a bag cut in two across its length at its middle (where a garment folded in
  half has its fold, the look that makes a model see two bags).

Each draw is seeded by (run seed, the observation's bytes), like the latent segmenter's
samples, so records do not depend on worker count or order.
"""

from __future__ import annotations

import numpy as np

from picksim.sim.observation import Observation
from segmentation.inference import image_seed
from segmentation.metrics import dilate
from segmentation.prediction import Prediction

# Pixel steps that make two labels touch: 8-connectivity, each unordered direction once.
NEIGHBOUR_STEPS = ((0, 1), (1, 0), (1, 1), (1, -1))
SEAM_CLOSING_PX = 2  # a merged mask is closed by this radius: the floor seen between two bags
MIN_SPLIT_PX = 200  # bags with fewer visible pixels are not cut (halves too small to grasp)


def touching_pairs(instances: np.ndarray) -> list[tuple[int, int]]:
    """Sorted pairs (a < b) of instance ids whose visible pixels are 8-neighbours."""
    pairs: set[tuple[int, int]] = set()
    h, w = instances.shape
    for dr, dc in NEIGHBOUR_STEPS:
        r0, r1 = max(0, -dr), min(h, h - dr)
        c0, c1 = max(0, -dc), min(w, w - dc)
        a = instances[r0:r1, c0:c1]
        b = instances[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
        keep = (a > 0) & (b > 0) & (a != b)
        lo, hi = np.minimum(a[keep], b[keep]), np.maximum(a[keep], b[keep])
        pairs.update(zip(lo.tolist(), hi.tolist(), strict=True))
    return sorted(pairs)


def _groups(ids: list[int], joined: list[tuple[int, int]]) -> list[list[int]]:
    """Connected components of the ids under the joined pairs (union-find), sorted."""
    parent = {i: i for i in ids}

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in joined:
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    groups: dict[int, list[int]] = {}
    for i in ids:
        groups.setdefault(root(i), []).append(i)
    return sorted(groups.values())


def merged_masks(instances: np.ndarray, q: float, rng: np.random.Generator) -> np.ndarray:
    """(N, H, W) masks: each touching pair joined with probability q, joined groups as one
    mask with the seam between them closed; untouched bags keep their true mask."""
    ids = [int(i) for i in np.unique(instances) if i > 0]
    pairs = touching_pairs(instances)
    draws = rng.random(len(pairs))
    joined = [pair for pair, u in zip(pairs, draws, strict=True) if u < q]
    masks = []
    for group in _groups(ids, joined):
        mask = np.isin(instances, group)
        if len(group) > 1:
            # A closing (dilate, then erode as the complement's dilation) in which the
            # image's outside counts as mask, so a seam that runs to the border closes too.
            closed = ~dilate((~dilate(mask[None], SEAM_CLOSING_PX)[0])[None], SEAM_CLOSING_PX)[0]
            mask = mask | (closed & (instances == 0))  # fill the gap, never take a third bag
        masks.append(mask)
    return np.stack(masks) if masks else np.zeros((0, *instances.shape), bool)


def bled_masks(instances: np.ndarray, px: int) -> np.ndarray:
    """(N, H, W) true masks grown by a disc of px pixels over the neighbouring bags."""
    ids = [int(i) for i in np.unique(instances) if i > 0]
    if not ids:
        return np.zeros((0, *instances.shape), bool)
    truth = np.stack([instances == i for i in ids])
    return truth | (dilate(truth, px) & (instances > 0)[None])


def split_masks(instances: np.ndarray) -> np.ndarray:
    """(N', H, W) true masks with every bag of at least MIN_SPLIT_PX pixels cut in two by
    the line through its centroid across its long (principal) axis."""
    masks = []
    for i in (int(i) for i in np.unique(instances) if i > 0):
        mask = instances == i
        rows, cols = np.nonzero(mask)
        if rows.size < MIN_SPLIT_PX:
            masks.append(mask)
            continue
        points = np.stack([rows, cols], axis=1).astype(np.float64)
        centred = points - points.mean(axis=0)
        _, vectors = np.linalg.eigh(centred.T @ centred)
        along = centred @ vectors[:, -1]  # coordinate along the long axis
        for side in (along < 0, along >= 0):
            half = np.zeros_like(mask)
            half[rows[side], cols[side]] = True
            masks.append(half)
    return np.stack(masks) if masks else np.zeros((0, *instances.shape), bool)


class PerturbedOracle:
    """A segmenter returning the ground truth merged, bled or split on purpose."""

    def __init__(self, kind: str, merge: float = 1.0, bleed: int = 2, seed: int = 0) -> None:
        if kind not in ("merge", "bleed", "split"):
            raise ValueError(f"unknown perturbation {kind!r}")
        if not 0.0 <= merge <= 1.0:
            raise ValueError(f"merge probability must lie in [0, 1], got {merge}")
        if bleed < 1:
            raise ValueError(f"bleed must be at least 1 px, got {bleed}")
        self.kind, self.merge, self.bleed, self.seed = kind, merge, bleed, seed
        self.name = f"oracle-{kind}"

    def predict(self, observation: Observation) -> Prediction:
        instances = observation.instances
        if self.kind == "merge":
            rng = np.random.default_rng(image_seed(self.seed, observation.color,
                                                   observation.height))
            masks = merged_masks(instances, self.merge, rng)
        elif self.kind == "bleed":
            masks = bled_masks(instances, self.bleed)
        else:
            masks = split_masks(instances)
        return Prediction(masks=masks, scores=np.ones(len(masks)))

