"""What the ground truth says of each attempt: the record's `truth`, and the summary's
account of how masks became double picks (docs/PROTOCOL.md, "Calibration: perturbed oracles").

Diagnosis only: nothing here decides an outcome.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from picksim.robot.gripper import Grasp, cup_offsets, cup_radius_px
from picksim.sim.observation import Observation
from segmentation.metrics import circle_double_pick_rate, disc
from segmentation.prediction import Prediction

CIRCLE_SAMPLES = 2000  # circles per observation for the data-set double-pick rate beside it
MERGE_COVER = 0.3  # a mask covering this share of two bags' visible area is a merge


def grasp_truth(observation: Observation, mask: np.ndarray, grasp: Grasp) -> dict[str, Any]:
    """What the ground truth says of a planned grasp, for diagnosis: the bags whose visible
    area its mask covers by at least MERGE_COVER (two or more: planned on a merge), and
    the bag under each open cup's whole disc (0: closed or the floor, -1: a seam)."""
    truth = observation.instances
    ids, areas = np.unique(truth[truth > 0], return_counts=True)
    inside = np.bincount(truth[mask], minlength=int(truth.max()) + 1)
    mask_bags = [int(i) for i, a in zip(ids, areas, strict=True) if inside[i] >= MERGE_COVER * a]
    grid = observation.grid
    centres = np.array([grasp.x, grasp.y]) + cup_offsets(grasp.yaw)
    radius = cup_radius_px(grid.pixel_size)
    stencil = np.argwhere(disc(radius)) - int(radius)
    cup_bags = []
    for (x, y), is_open in zip(centres, grasp.cups, strict=True):
        r, c = grid.tote_to_pixel(np.array(x), np.array(y))
        rows, cols = stencil[:, 0] + int(r), stencil[:, 1] + int(c)
        ok = (rows >= 0) & (rows < grid.rows) & (cols >= 0) & (cols < grid.cols)
        under = np.unique(truth[rows[ok], cols[ok]])
        cup_bags.append(0 if not is_open or (under == 0).all() else
                        int(under[0]) if len(under) == 1 else -1)
    return {"mask_bags": mask_bags, "cup_bags": cup_bags}


def attempt_truth(observation: Observation, prediction: Prediction, grasp: Grasp | None
                  ) -> dict[str, Any]:
    """The record's `truth`: circle counts (N, D) of the observation's masks, and for a
    planned grasp what its mask and cups covered (grasp_truth)."""
    circle = circle_double_pick_rate(prediction.masks, observation.instances,
                                     cup_radius_px(observation.grid.pixel_size), CIRCLE_SAMPLES)
    truth: dict[str, Any] = {"circle": [circle.inside_one, circle.double]}
    if grasp is not None:
        truth.update(grasp_truth(observation, prediction.masks[grasp.mask], grasp))
    return truth


def conversion(records: list[dict[str, Any]]) -> dict[str, Any]:
    """How masks became double picks: grasps planned on a merged mask, how many of those
    opened cups wholly on two bags, how many of those lifted both; and the circle
    double-pick rate (D / N) of the same masks, observation by observation."""
    truths = [r.get("truth") or {} for r in records]
    merged = [(r, t) for r, t in zip(records, truths, strict=True)
              if len(t.get("mask_bags", ())) >= 2]
    on_two = [r for r, t in merged if len({b for b in t["cup_bags"] if b > 0}) >= 2]
    inside, double = (sum(t["circle"][k] for t in truths if "circle" in t) for k in (0, 1))
    return {"planned_on_merge": len(merged), "merge_cups_on_two_bags": len(on_two),
            "merge_cups_on_two_bags_double": sum(r["outcome"] == "double" for r in on_two),
            "circle_dpr": double / inside if inside else math.nan,
            "circle_counts": [inside, double]}
