"""Dense grasp labels from a tote's ground truth: for every placement of the cup grid (a
pixel of a coarse grid, one of the planner's yaws) and every cup, whether that cup would
open on the bag the planner would choose there.

This is the planner on the oracle's masks written out at every placement instead of only
at its best one: a cup opens where its whole lip fits inside one of the top-most bags (the
planner's cup-centre map, `planner.LIP_CLEARANCE` included), and a placement holds the
cups of the one bag on which most of them open. A fully convolutional net trained on
these labels learns to score every placement from colour and height alone, as FC-GQ-CNN
scores every pixel and angle; it never needs a mask at run time.
"""

from __future__ import annotations

import math

import numpy as np

from picksim.robot.gripper import CUP_RADIUS, CUPS
from picksim.robot.planner import LIP_CLEARANCE, PlannerConfig, pixel_offsets, plate_inside
from picksim.sim.fusion import TopDownGrid
from segmentation.metrics import erode

PLANNER = PlannerConfig()  # the benchmark's planner: its yaws, tolerances and clearances
STRIDE = 2  # pixels of the observation per placement: 5 mm steps, finer than a lip's 12 mm


def placement_yaws(yaws: int) -> np.ndarray:
    """The planner's candidate yaws over [0, 90) degrees, in radians."""
    return np.arange(yaws) * (math.pi / 2) / yaws


def strided(image: np.ndarray, dr: int, dc: int, shape: tuple[int, int],
            stride: int = STRIDE) -> np.ndarray:
    """out[r, c] = image[stride r + dr, stride c + dc], zero outside the image; `shape` is
    (ceil(rows / stride), ceil(cols / stride))."""
    rows, cols = shape
    pad = max(abs(dr), abs(dc))
    padded = np.pad(image, pad)
    r0, c0 = pad + dr, pad + dc
    return padded[r0:r0 + stride * rows:stride, c0:c0 + stride * cols:stride]


def coarse_shape(grid: TopDownGrid, stride: int = STRIDE) -> tuple[int, int]:
    return -(-grid.rows // stride), -(-grid.cols // stride)


def top_items(instances: np.ndarray, height: np.ndarray,
              config: PlannerConfig = PLANNER) -> list[int]:
    """The ids of the bags the planner may pick first: a median height at least
    `min_item_height`, within `height_tolerance` of the highest such bag."""
    ids = [int(i) for i in np.unique(instances) if i > 0]
    medians = {i: float(np.median(height[instances == i])) for i in ids}
    items = [i for i in ids if medians[i] >= config.min_item_height]
    if not items:
        return []
    top = max(medians[i] for i in items)
    return [i for i in items if medians[i] >= top - config.height_tolerance]


def cup_labels(instances: np.ndarray, height: np.ndarray, grid: TopDownGrid,
               config: PlannerConfig = PLANNER, stride: int = STRIDE) -> np.ndarray:
    """(yaws, 9, rows / stride, cols / stride) bool: cup i of the placement at (r, c) with
    yaw k opens on the top-most bag that takes most of that placement's cups."""
    shape = coarse_shape(grid, stride)
    labels = np.zeros((config.yaws, CUPS, *shape), bool)
    radius = (CUP_RADIUS + LIP_CLEARANCE) / grid.pixel_size
    best = np.zeros((config.yaws, *shape), np.int64)
    for item in top_items(instances, height, config):
        allowed = erode((instances == item)[None], radius)[0]
        if not allowed.any():
            continue
        for k, yaw in enumerate(placement_yaws(config.yaws)):
            fits = np.stack([strided(allowed, dr, dc, shape, stride)
                             for dr, dc in pixel_offsets(float(yaw), grid.pixel_size)])
            count = fits.sum(axis=0)
            better = count > best[k]
            labels[k][:, better] = fits[:, better]
            best[k] = np.maximum(best[k], count)
    return labels


def plate_masks(grid: TopDownGrid, config: PlannerConfig = PLANNER,
                stride: int = STRIDE) -> np.ndarray:
    """(yaws, rows / stride, cols / stride) bool: where the cup plate keeps off the walls."""
    rows, cols = coarse_shape(grid, stride)
    cx, cy = grid.pixel_to_tote(*np.mgrid[0:rows * stride:stride, 0:cols * stride:stride])
    return np.stack([plate_inside(cx, cy, float(yaw), grid, config.wall_clearance)
                     for yaw in placement_yaws(config.yaws)])
