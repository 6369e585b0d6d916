"""A user's own segmenter entering the benchmark as a plug-in: no learning, bags are the
regions of the height map bounded by height steps and colour edges.

    picksim run --model examples.height_edges:make_segmenter --grasps 100
    picksim regress --baseline my_dpr.json --update \
        --models oracle,examples.height_edges:make_segmenter

It separates bags that lie at different heights and bags whose rims show in colour, and
merges flush bags of one product whose rims are faint: the case the protocol's totes hold
often and a learned model must resolve (docs/USAGE.md, "Regression-test your own model").
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from segmentation.prediction import Prediction

FLOOR = 0.005  # metres above the tote floor below which a pixel is floor, not a bag


@dataclass(frozen=True)
class HeightEdgeSegmenter:
    """Connected regions between edges; each region one bag, scored 1."""

    step: float = 0.006  # metres of height between neighbouring pixels that make an edge
    colour_low: int = 40  # Canny thresholds on the grey image
    colour_high: int = 90
    min_pixels: int = 200  # regions smaller than this are fragments, not bags

    def predict(self, observation) -> Prediction:
        height = observation.height.astype(np.float32)
        grey = cv2.cvtColor(observation.color, cv2.COLOR_RGB2GRAY)
        steps = np.maximum(np.abs(np.diff(height, axis=0, append=height[-1:])),
                           np.abs(np.diff(height, axis=1, append=height[:, -1:]))) > self.step
        edges = steps | (cv2.Canny(grey, self.colour_low, self.colour_high) > 0)
        labels, count = ndimage.label((height > FLOOR) & ~edges)
        sizes = np.bincount(labels.ravel(), minlength=count + 1)
        keep = [k for k in range(1, count + 1) if sizes[k] >= self.min_pixels]
        if not keep:
            return Prediction.empty(height.shape)
        labels = np.where(np.isin(labels, keep), labels, 0)
        labels = _give_back_edges(labels, edges & (height > FLOOR), height)
        masks = np.stack([labels == k for k in keep])
        return Prediction(masks=masks, scores=np.ones(len(keep)))


def _give_back_edges(labels: np.ndarray, edges: np.ndarray, height: np.ndarray) -> np.ndarray:
    """Each edge pixel joins the 4-neighbour region whose pixel lies nearest in height, so
    that masks meet as the bags do and a step's pixel stays with the bag it belongs to;
    three passes reach the corners of edge lines."""
    for _ in range(3):
        labels = _give_back_once(labels, edges, height)
    return labels


def _give_back_once(labels: np.ndarray, edges: np.ndarray, height: np.ndarray) -> np.ndarray:
    best_label, best_gap = np.zeros_like(labels), np.full(height.shape, np.inf)
    for axis, shift in ((0, 1), (0, -1), (1, 1), (1, -1)):
        label = np.roll(labels, shift, axis)
        gap = np.abs(np.roll(height, shift, axis) - height)
        edge = (np.arange(labels.shape[axis]) == (0 if shift == 1 else labels.shape[axis] - 1))
        gap = np.where(np.expand_dims(edge, 1 - axis), np.inf, gap)  # no wrap-around
        better = (label > 0) & (gap < best_gap)
        best_label, best_gap = np.where(better, label, best_label), np.where(better, gap, best_gap)
    return np.where(edges & (labels == 0), best_label, labels)


def make_segmenter(spec) -> HeightEdgeSegmenter:
    """The factory `--model examples.height_edges:make_segmenter` calls with the RunSpec;
    this segmenter draws nothing at random, so it needs neither spec.seed nor weights."""
    return HeightEdgeSegmenter()
