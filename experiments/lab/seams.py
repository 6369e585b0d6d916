"""The seams between touching bags of a tote, by kind, where a set of masks puts its
boundaries, and whether one of its masks joins two bags: what the measurements of where
a model splits and merges bags count on, pixel by pixel (seam_pixels, split_map) and pair
by pair (touching_pairs, seam_between, merged_by, pair_merges), and which cells of a
coarse grid a seam falls in (seam_cells).

A seam pixel is a pixel of one bag within SEAM_PX of another. A seam is *flush* when the
two bags' median heights differ by less than FLUSH (the pairs a merged mask turns into
double picks, and the ones colour and height cannot tell apart when the rims are faint),
else a *step*. A flush seam is *end to end* when the other bag lies along the first one's
length (the look a joined pack's seal has), else *side by side*. The seam between the two
compartments of a joined pack is a *seal*: one item, so merging is right there.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from picksim.bench.diagnosis import MERGE_COVER
from segmentation.metrics import label_map

FLUSH = 0.010  # metres between two bags' median heights under which their seam is flush
NEAR_PX = 1  # a boundary this close to a seam pixel splits the seam there
SEAM_PX = 2  # a bag's pixels this close to another's are its seam: the film gap (4 mm) shows
# through between flush bags in 1-2 px lines, and between a pack's compartments as well
INTERIOR_PX = 3  # pixels this far from every ground-truth boundary are interior
SEAM_KINDS = ("seal", "flush_end", "flush_side", "step")
SEAL_LOOKING = ("seal", "flush_end")  # the seams that look alike: a pack's seal, a gap end to end
END_TO_END_COS = np.cos(np.radians(30))  # the other bag within 30 deg of the long axis


def lie_end_to_end(one: np.ndarray, other: np.ndarray) -> bool:
    """Whether `other`'s pixels lie along `one`'s long axis (the principal axis of its
    pixels) rather than across it."""
    rows, cols = np.nonzero(one)
    points = np.stack([cols, rows], axis=1).astype(float)
    centre = points.mean(axis=0)
    if len(points) < 3:
        return False
    axis = np.linalg.eigh(np.cov((points - centre).T))[1][:, -1]
    o_rows, o_cols = np.nonzero(other)
    offset = np.array([o_cols.mean(), o_rows.mean()]) - centre
    return bool(abs(offset @ axis) >= END_TO_END_COS * np.linalg.norm(offset))


def boundaries(labels: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels with a 4-neighbour of another label (background counts)."""
    edge = np.zeros(labels.shape, bool)
    edge[:, 1:] |= labels[:, 1:] != labels[:, :-1]
    edge[:, :-1] |= labels[:, 1:] != labels[:, :-1]
    edge[1:] |= labels[1:] != labels[:-1]
    edge[:-1] |= labels[1:] != labels[:-1]
    return edge


def pair_kind(parts: np.ndarray, medians: dict[int, float], item_of: dict[int, int],
              i: int, j: int) -> str:
    """The kind of the seam between compartments i and j (labels of `parts`)."""
    if item_of[i] == item_of[j]:
        return "seal"
    if abs(medians[i] - medians[j]) >= FLUSH:
        return "step"
    return "flush_end" if lie_end_to_end(parts == i, parts == j) else "flush_side"


def _medians(parts: np.ndarray, height: np.ndarray) -> dict[int, float]:
    return {int(i): float(np.median(height[parts == i])) for i in np.unique(parts) if i > 0}


def seam_pixels(parts: np.ndarray, height: np.ndarray, item_of: dict[int, int]
                ) -> dict[str, np.ndarray]:
    """(H, W) bool maps of seal, flush (end to end, side by side) and step seam pixels, and
    of interior pixels, from a label map of compartments (`item_of`: the item each label
    belongs to)."""
    medians = _medians(parts, height)
    near = {i: ndimage.binary_dilation(parts == i, iterations=SEAM_PX) for i in medians}
    places = {kind: np.zeros(parts.shape, bool) for kind in SEAM_KINDS}
    for i in medians:
        for j in medians:
            seam = (parts == j) & near[i]
            if i != j and seam.any():
                places[pair_kind(parts, medians, item_of, i, j)] |= seam
    interior = (parts > 0) & ~ndimage.binary_dilation(boundaries(parts), iterations=INTERIOR_PX)
    return {**places, "interior": interior}


def touching_pairs(parts: np.ndarray, height: np.ndarray, item_of: dict[int, int]
                   ) -> list[tuple[int, int, str]]:
    """Every pair of compartments (i < j) within SEAM_PX of each other, with their seam's
    kind."""
    medians = _medians(parts, height)
    pairs = []
    for i in medians:
        near_i = ndimage.binary_dilation(parts == i, iterations=SEAM_PX)
        pairs += [(i, j, pair_kind(parts, medians, item_of, i, j)) for j in medians
                  if j > i and (near_i & (parts == j)).any()]
    return pairs


def pair_seam(parts: np.ndarray, i: int, j: int) -> np.ndarray:
    """(H, W) bool: the seam between compartments i and j, the pixels of each within SEAM_PX
    of the other."""
    return (((parts == j) & ndimage.binary_dilation(parts == i, iterations=SEAM_PX))
            | ((parts == i) & ndimage.binary_dilation(parts == j, iterations=SEAM_PX)))


def seam_cells(parts: np.ndarray, height: np.ndarray, item_of: dict[int, int], stride: int
               ) -> list[tuple[str, set[tuple[int, int]]]]:
    """Per touching pair of compartments, its seam's kind and the stride x stride cells
    (row, column, from the image's top left) its pixels fall in: what a code of one value
    per cell can tell apart."""
    rows = []
    for i, j, kind in touching_pairs(parts, height, item_of):
        r, c = np.nonzero(pair_seam(parts, i, j))
        rows.append((kind, set(zip((r // stride).tolist(), (c // stride).tolist(), strict=True))))
    return rows


def seam_between(parts: np.ndarray, height: np.ndarray, item_of: dict[int, int],
                 a: int, b: int) -> tuple[str, np.ndarray]:
    """The kind of the seam between items a and b (values of `item_of`) and its pixels on
    both sides: where several of their compartments touch, the kind of the longest seam;
    "apart" (and no pixels) where no compartment of one lies within SEAM_PX of the other's,
    as when one bag is hidden under the other."""
    medians = _medians(parts, height)
    seam = np.zeros(parts.shape, bool)
    kinds: dict[str, int] = {}
    for i in (c for c in medians if item_of[c] == a):
        for j in (c for c in medians if item_of[c] == b):
            pair = pair_seam(parts, i, j)
            if pair.any():
                kind = pair_kind(parts, medians, item_of, i, j)
                kinds[kind] = kinds.get(kind, 0) + int(pair.sum())
                seam |= pair
    return (max(kinds, key=kinds.__getitem__) if kinds else "apart"), seam


def pair_merges(parts: np.ndarray, height: np.ndarray, item_of: dict[int, int], min_px: int,
                mask_sets: dict[str, np.ndarray], samples: list[np.ndarray] | None = None
                ) -> list[dict[str, object]]:
    """Per touching pair of compartments with `min_px` visible pixels each: its kind,
    whether each of `mask_sets` joins it, and, given `samples` (mask arrays), which of them
    do ("joins") and their share ("samples")."""
    rows: list[dict[str, object]] = []
    for i, j, kind in touching_pairs(parts, height, item_of):
        one, other = parts == i, parts == j
        if one.sum() < min_px or other.sum() < min_px:
            continue
        row: dict[str, object] = {"kind": kind, **{name: merged_by(m, one, other)
                                                   for name, m in mask_sets.items()}}
        if samples:
            joins = [merged_by(m, one, other) for m in samples]
            row.update(joins=joins, samples=float(np.mean(joins)))
        rows.append(row)
    return rows


def split_map(masks: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels within NEAR_PX of a boundary of the instances `masks` make
    (best-scored first where they overlap), where a seam counts as split."""
    return ndimage.binary_dilation(boundaries(label_map(masks[np.argsort(-scores)])),
                                   iterations=NEAR_PX)


def merged_by(masks: np.ndarray, one: np.ndarray, other: np.ndarray) -> bool:
    """Whether one of `masks` covers MERGE_COVER of each of two regions' pixels: a mask
    joining two bags (a merge), or both compartments of a pack (the whole item)."""
    if len(masks) == 0:
        return False
    cover_one = (masks & one).sum(axis=(1, 2)) / max(one.sum(), 1)
    cover_other = (masks & other).sum(axis=(1, 2)) / max(other.sum(), 1)
    return bool(((cover_one >= MERGE_COVER) & (cover_other >= MERGE_COVER)).any())
