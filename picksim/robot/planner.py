"""Grasp planning on predicted masks: where to put the 3 x 3 cup grid and which cups to open.

For each mask, the cup-centre map (pixels where a whole cup disc fits inside the mask)
is correlated with the footprint's nine cup offsets at every candidate yaw; the best
placement opens as many cups as possible. Among masks, the top-most item wins, then the
one with the most cups (docs/PROTOCOL.md, "The planner"). Everything is vectorised numpy and
deterministic: ties go to the smaller yaw index, then the first pixel in raster order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from picksim.robot.gripper import CUP_PITCH, CUP_RADIUS, TOOL_HALF_WIDTH, Grasp, cup_offsets
from picksim.sim.fusion import TopDownGrid
from picksim.sim.observation import Observation
from segmentation.metrics import disc, erode
from segmentation.prediction import Prediction

MARGIN_WEIGHT = 1e-4  # the distance-to-edge tie-break never outweighs one more cup
# Metres added to the cup radius when asking whether a cup fits inside a mask: the lip's
# own wall, and one 2.5 mm pixel (with the bare radius the seal rays, which lie on the
# 12 mm circle, fell on the neighbour's pixel: docs/PROTOCOL.md, "What changed from 1.0").
LIP_CLEARANCE = 0.0025


@dataclass(frozen=True)
class PlannerConfig:
    yaws: int = 12  # candidate yaws over [0, 90) deg: the footprint repeats every 90 deg
    erode_px: int = 0  # shrink every mask first: the naive baseline the paper argues against
    min_cups: int = 1
    height_tolerance: float = 0.03  # metres: masks this close to the highest count as top-most
    # Metres above the tote floor that a mask's median surface must rise to be an item: the
    # cell knows its floor, and the thinnest bag (15 mm) lies at least 8 mm high; depth noise
    # is 1 mm. Without it a mask of bare floor near a thin bag counts as top-most.
    min_item_height: float = 0.005
    wall_clearance: float = 0.005  # metres between the cup plate and the tote's inner walls
    # Metres below the highest open cup's top (the highest surface under its disc, in the
    # height map) that the lowest surface under another open cup's disc may lie; None: open
    # every cup inside the mask. A real planner reads depth: the highest cup touches first and
    # stops the plate, and a cup whose surface lies further down than the cell reaches
    # cannot seal. 18 mm is that reach for a thin bag: the bellows' 8 mm plus the 10 mm a
    # 20 mm bag gives (CellConfig.give_share); the planner cannot see a bag's thickness
    # (docs/PROTOCOL.md).
    height_band: float | None = 0.018


def pixel_offsets(yaw: float, pixel_size: float) -> np.ndarray:
    """(9, 2) integer (row, col) offsets of the cup centres from the footprint centre."""
    xy = cup_offsets(yaw) / pixel_size
    return np.rint(np.stack([-xy[:, 1], xy[:, 0]], axis=1)).astype(int)  # rows run along -y


def shifted(image: np.ndarray, dr: int, dc: int) -> np.ndarray:
    """out[r, c] = image[r + dr, c + dc], zero outside."""
    out = np.zeros_like(image)
    h, w = image.shape
    rs, re = max(0, -dr), min(h, h - dr)
    cs, ce = max(0, -dc), min(w, w - dc)
    if rs < re and cs < ce:
        out[rs:re, cs:ce] = image[rs + dr:re + dr, cs + dc:ce + dc]
    return out


def best_placement(mask: np.ndarray, grid: TopDownGrid, config: PlannerConfig,
                   height: np.ndarray | None = None
                   ) -> tuple[int, int, int, float, np.ndarray] | None:
    """(cups, row, col, yaw, open) of the best footprint on one mask, or None if none fits.
    With a height map (metres) and `config.height_band`, only the cups whose surface lies
    within the band below the highest open cup's are opened.

    Works on the mask's bounding box grown by the footprint's reach (same answer, a
    fraction of the pixels).
    """
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return None
    reach = int(math.ceil(math.sqrt(2) * CUP_PITCH / grid.pixel_size)) + 2
    r0, c0 = max(rows.min() - reach, 0), max(cols.min() - reach, 0)
    r1 = min(rows.max() + reach + 1, mask.shape[0])
    c1 = min(cols.max() + reach + 1, mask.shape[1])
    cx, cy = grid.pixel_to_tote(*np.mgrid[r0:r1, c0:c1])  # tote coordinates of the window only
    window = None if height is None else height[r0:r1, c0:c1]
    found = _best_in(mask[r0:r1, c0:c1], cx, cy, grid, config, window)
    if found is None:
        return None
    cups, row, col, yaw, open_cups = found
    return cups, row + r0, col + c0, yaw, open_cups


def plate_inside(cx: np.ndarray, cy: np.ndarray, yaw: float, grid: TopDownGrid,
                 clearance: float) -> np.ndarray:
    """Where a tool centred at (cx, cy) and turned by yaw keeps its plate off the walls."""
    reach = TOOL_HALF_WIDTH * (abs(math.cos(yaw)) + abs(math.sin(yaw))) + clearance
    half_x = grid.cols * grid.pixel_size / 2
    half_y = grid.rows * grid.pixel_size / 2
    x_mid = grid.x_min + half_x
    y_mid = grid.y_max - half_y
    return (np.abs(cx - x_mid) <= half_x - reach) & (np.abs(cy - y_mid) <= half_y - reach)


def _best_in(mask: np.ndarray, cx: np.ndarray, cy: np.ndarray, grid: TopDownGrid,
             config: PlannerConfig, height: np.ndarray | None
             ) -> tuple[int, int, int, float, np.ndarray] | None:
    radius = (CUP_RADIUS + LIP_CLEARANCE) / grid.pixel_size
    stencil = disc(radius)
    allowed = erode(mask[None], radius)[0]
    if not allowed.any():
        return None
    depth = np.minimum(ndimage.distance_transform_edt(mask), 50.0)
    fit, margin = allowed.astype(np.float64), np.where(allowed, depth, 0.0)
    cup_top = cup_low = None
    if height is not None and config.height_band is not None:
        # The highest and lowest surface under each cup's disc, after a 3 x 3 median that
        # takes out the height map's per-pixel noise.
        smooth = cv2.medianBlur(np.ascontiguousarray(height, dtype=np.float32), 3)
        cup_top = cv2.dilate(smooth, stencil.astype(np.uint8), borderType=cv2.BORDER_REPLICATE)
        cup_low = cv2.erode(smooth, stencil.astype(np.uint8), borderType=cv2.BORDER_REPLICATE)
    best = None
    for k in range(config.yaws):
        yaw = k * (math.pi / 2) / config.yaws
        offsets = pixel_offsets(yaw, grid.pixel_size)
        fits = [shifted(fit, dr, dc) for dr, dc in offsets]
        margins = [shifted(margin, dr, dc) for dr, dc in offsets]
        inside = plate_inside(cx, cy, yaw, grid, config.wall_clearance)
        anchor = None
        if cup_top is None:
            score = sum(fits) + MARGIN_WEIGHT * sum(margins)
        else:
            # Only a placement that could beat the best of the earlier yaws is searched:
            # the later yaws of a roomy mask search a few pixels, not the whole window.
            score, anchor = _best_anchor(fits, margins,
                                         [shifted(cup_top, dr, dc) for dr, dc in offsets],
                                         [shifted(cup_low, dr, dc) for dr, dc in offsets],
                                         config.height_band, inside,
                                         -np.inf if best is None else best[0])
        score = np.where(inside, score, -1.0)
        flat = int(np.argmax(score))
        if best is None or score.flat[flat] > best[0]:
            best = (float(score.flat[flat]), flat, yaw, offsets,
                    None if anchor is None else int(anchor.flat[flat]))
    if best[0] < 1.0:  # no placement opens a cup with the plate off the walls
        return None
    _, flat, yaw, offsets, top_cup = best
    row, col = divmod(flat, mask.shape[1])
    h, w = allowed.shape
    inside = [0 <= row + dr < h and 0 <= col + dc < w for dr, dc in offsets]
    cups = np.array([ok and allowed[row + dr, col + dc]  # read 9 pixels, not 9 shifted copies
                     for ok, (dr, dc) in zip(inside, offsets, strict=True)], dtype=bool)
    if cup_top is not None:
        tops, lows = (np.array([m[row + dr, col + dc] if ok else -np.inf
                                for ok, (dr, dc) in zip(inside, offsets, strict=True)])
                      for m in (cup_top, cup_low))
        cups &= (tops <= tops[top_cup]) & (lows >= tops[top_cup] - config.height_band)
    return int(cups.sum()), row, col, yaw, cups


def _best_anchor(fits: list[np.ndarray], margins: list[np.ndarray], tops: list[np.ndarray],
                 lows: list[np.ndarray], band: float, inside: np.ndarray, floor: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Per placement, the best score over the choice of the cup that touches first (the
    anchor, the highest top): the cups that fit, rise no higher than the anchor's top and
    reach no lower than the band below it, plus the margin tie-break; and the anchor's
    index. Every cup is tried as the anchor, because opening a cup on a bump can cost the
    others their reach; a cup over a step deeper than the band never qualifies.

    Searched only where the plate is `inside` and the score with every fitting cup open (a
    bound: each anchor's score sums a subset of the same terms in the same order, and
    rounding is monotonic) reaches `floor`; elsewhere the score is -inf, which cannot
    change a choice that needs more than `floor`."""
    weight = np.stack([(fit > 0) * (1.0 + MARGIN_WEIGHT * margin)
                       for fit, margin in zip(fits, margins, strict=True)])  # (9, H, W)
    best = np.full(fits[0].shape, -np.inf)
    anchor = np.zeros(fits[0].shape, dtype=np.int64)
    where = np.flatnonzero(inside & (weight.sum(axis=0) >= floor))
    if where.size == 0:
        return best, anchor
    weight = weight.reshape(len(fits), -1)[:, where]
    high = np.stack(tops).reshape(len(tops), -1)[:, where]
    low = np.stack(lows).reshape(len(lows), -1)[:, where]
    found = np.full(where.size, -np.inf)
    chosen = np.zeros(where.size, dtype=np.int64)
    for a, top in enumerate(high):
        terms = weight * ((high <= top) & (low >= top - band))
        score = terms[0].copy()
        for term in terms[1:]:  # cup by cup, as a sum over the first axis of a window adds
            score += term  # them: a (9, N) sum adds in another order and moves float ties
        better = score > found
        found, chosen = np.where(better, score, found), np.where(better, a, chosen)
    best.flat[where], anchor.flat[where] = found, chosen
    return best, anchor


class GraspPlanner:
    """Picks one grasp per observation from a segmenter's prediction."""

    def __init__(self, config: PlannerConfig = PlannerConfig()) -> None:
        self.config = config

    def plan(self, observation: Observation, prediction: Prediction,
             avoid: tuple[tuple[float, float], ...] = ()) -> Grasp | None:
        """The grasp to try next; masks holding a point of `avoid` (tote-frame centres of
        grasps that just failed on this unchanged tote) are skipped."""
        grid, cfg = observation.grid, self.config
        avoid_px = [grid.tote_to_pixel(np.array(x), np.array(y)) for x, y in avoid]
        surfaces = []  # (median height, index, mask) of every mask that can be an item
        for index, mask in enumerate(prediction.masks):
            if any(0 <= r < grid.rows and 0 <= c < grid.cols and mask[r, c] for r, c in avoid_px):
                continue
            if cfg.erode_px > 0:
                mask = erode(mask[None], cfg.erode_px)[0]
            if not mask.any():
                continue
            height = float(np.median(observation.height[mask]))
            if height >= cfg.min_item_height:
                surfaces.append((height, index, mask))
        # Highest first: the first mask with a placement sets the top, and no mask lower than
        # the top's tolerance can win, so their placements (most of the planning time on a
        # full tote) are never searched. The choice is the one over every mask's placement.
        surfaces.sort(key=lambda s: (-s[0], s[1]))
        top, eligible = None, []
        for height, index, mask in surfaces:
            if top is not None and height < top - cfg.height_tolerance:
                break
            placement = best_placement(mask, grid, cfg, observation.height)
            if placement is None or placement[0] < cfg.min_cups:
                continue
            top = height if top is None else top
            eligible.append((index, height, placement))
        if not eligible:
            return None
        index, height, (_, row, col, yaw, cups) = max(
            eligible, key=lambda c: (c[2][0], c[1], -c[0]))
        x, y = grid.pixel_to_tote(np.array(row), np.array(col))
        return Grasp(x=float(x), y=float(y), yaw=yaw, cups=tuple(bool(c) for c in cups),
                     mask=index, height=height)
