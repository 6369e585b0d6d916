"""Does a suction cup seal? The per-cup test of docs/PROTOCOL.md ("Terms": sealed cup), on
ray-cast surface points.

Points are given in a frame whose z axis points back along the approach (for the
top-down grasps of this benchmark: world z). Anchors: Dex-Net 3.0's ring of springs
with a strain limit (rim spread), SuctionNet-1Billion's 5 mm protrusion rule (bump), and
MetaGraspNet's compensable height (the bellows' 8 mm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

RIM_RAYS = 16  # rays around a cup's rim
INTERIOR_RAYS = 9  # the centre and a ring at half the radius


@dataclass(frozen=True)
class SealLimits:
    """The calibrated thresholds (docs/PROTOCOL.md, "Terms": sealed cup)."""

    # Metres the rim may depart from its best-fit plane: the bellows takes up a tilt (up
    # to tilt_deg) by bending its folds, which is what bellows cups are for, and 8 mm of
    # warp on top of it. The spread of the raw rim heights failed a flat bag tilted 30 deg
    # (13.9 mm across a 24 mm cup) although its tilt was allowed.
    rim_spread: float = 0.008
    bump: float = 0.005  # metres an interior point may stand above the rim plane
    tilt_deg: float = 30.0  # surface tilt from the approach axis


@dataclass(frozen=True)
class SealResult:
    sealed: bool
    body: int  # the body under the whole rim, -1 where rays disagree or missed
    reason: str  # "sealed" or the first test that failed


def cup_ray_pattern(radius: float) -> tuple[np.ndarray, np.ndarray]:
    """xy offsets of the rim rays (16, 2) and interior rays (9, 2) of one cup."""
    angles = np.arange(RIM_RAYS) * 2 * math.pi / RIM_RAYS
    rim = radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    inner = np.arange(INTERIOR_RAYS - 1) * 2 * math.pi / (INTERIOR_RAYS - 1)
    interior = np.concatenate([np.zeros((1, 2)),
                               0.5 * radius * np.stack([np.cos(inner), np.sin(inner)], axis=1)])
    return rim, interior


def fit_plane(points: np.ndarray) -> np.ndarray:
    """Least-squares plane z = a x + b y + c through points (N, 3); returns (a, b, c)."""
    design = np.column_stack([points[:, 0], points[:, 1], np.ones(len(points))])
    coefficients, *_ = np.linalg.lstsq(design, points[:, 2], rcond=None)
    return coefficients


def seal_test(rim: np.ndarray, rim_bodies: np.ndarray, interior: np.ndarray,
              lip_height: float, limits: SealLimits = SealLimits()) -> SealResult:
    """Seal of one cup whose lip reaches down to `lip_height` (the bellows fully pressed).

    rim: (16, 3) hit points under the rim, rim_bodies: (16,) body ids (-1: no hit),
    interior: (M, 3) hit points inside the rim. A cup seals when every rim ray hits the
    same body, the whole rim is within reach, the rim's departure from its plane and the
    plane's tilt are within the limits and nothing inside the rim stands proud of the rim plane.
    """
    if np.any(rim_bodies < 0):
        return SealResult(False, -1, "no_surface")
    if np.any(rim_bodies != rim_bodies[0]):
        return SealResult(False, -1, "two_bodies")
    body = int(rim_bodies[0])
    if rim[:, 2].min() < lip_height:
        return SealResult(False, body, "out_of_reach")
    a, b, c = fit_plane(rim)
    warp = rim[:, 2] - (a * rim[:, 0] + b * rim[:, 1] + c)
    if warp.max() - warp.min() > limits.rim_spread:
        return SealResult(False, body, "rim_spread")
    if math.degrees(math.atan(math.hypot(a, b))) > limits.tilt_deg:
        return SealResult(False, body, "tilt")
    above = interior[:, 2] - (a * interior[:, 0] + b * interior[:, 1] + c)
    if above.size and above.max() > limits.bump:
        return SealResult(False, body, "bump")
    return SealResult(True, body, "sealed")
