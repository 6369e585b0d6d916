"""Does a suction cup seal? The per-cup verdict of docs/PROTOCOL.md ("Terms": sealed cup):
the geometry of ray-cast surface points, then what the geometry cannot see (the tote is no
bag; the film's creases and loose border leak), decided in one place, `cup_verdict`.

Points are given in a frame whose z axis points back along the approach (for the
top-down grasps of this benchmark: world z). Anchors: Dex-Net 3.0's ring of springs
with a strain limit (rim spread), SuctionNet-1Billion's 5 mm protrusion rule (bump), and
MetaGraspNet's compensable height (the bellows' 8 mm).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from picksim.errors import UsageError
from picksim.robot.creases import Creases, under_lip
from picksim.robot.outline import Borders, in_border
from picksim.sim.polybag import BagShape

RIM_RAYS = 16  # rays around a cup's rim
INTERIOR_RAYS = 9  # the centre and a ring at half the radius


EDGE_LEAK_MAX = 0.05  # metres: a border wider than a bag's half width is no edge effect


@dataclass(frozen=True)
class Leaks:
    """Where sealed film still leaks (docs/PROTOCOL.md, "The cell": leaks). Both are
    invisible to the cameras, drawn from streams of their own."""

    # Creases crossing a metre of line drawn across a bag (picksim.robot.creases): a lip
    # across one leaks through the channel beside it. Protocol 2.4's 9 per metre is fitted
    # to the paper's cell (4.76 sealed cups per lift under MaskRCNN), not measured.
    film_crease_density: float = 9.0
    # Metres: the mean width of a bag's border of loose film (picksim.robot.outline): a lip
    # reaching into it leaks; 0, no border.
    edge_leak_length: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.film_crease_density) and self.film_crease_density >= 0):
            raise UsageError("invalid cell: film_crease_density must be a non-negative "
                             f"number of creases per metre, got {self.film_crease_density}")
        if not 0.0 <= self.edge_leak_length <= EDGE_LEAK_MAX:
            raise UsageError(f"invalid cell: edge_leak_length must lie in [0, {EDGE_LEAK_MAX}]"
                             f" metres, got {self.edge_leak_length}")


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


@dataclass(frozen=True)
class LipPlace:
    """Where a lip lies on a bag, in the bag's own frame, with the film facts of that bag
    (picksim.robot.creases, picksim.robot.outline)."""

    centre: np.ndarray  # (2,) bag-frame xy of the lip's centre
    shape: BagShape
    creases: Creases
    borders: Borders  # loose border widths along each compartment's sides


def cup_verdict(rim: np.ndarray, rim_bodies: np.ndarray, interior: np.ndarray,
                lip_height: float, radius: float, limits: SealLimits, leaks: Leaks,
                place_of: Callable[[int], LipPlace | None]) -> SealResult:
    """The one verdict on a cup: the geometry (`seal_test`), then a rim on something that is
    no bag ("on_tote"), across a crease ("crease"), or into the loose border ("edge").
    `place_of(body)` says where the lip lies on that body, None for anything but a bag; it
    is asked only of a geometric seal."""
    geometry = seal_test(rim, rim_bodies, interior, lip_height, limits)
    if not geometry.sealed:
        return geometry
    place = place_of(geometry.body)
    if place is None:
        return SealResult(False, geometry.body, "on_tote")
    if leaks.film_crease_density > 0 and under_lip(place.creases, place.centre, radius):
        return SealResult(False, geometry.body, "crease")
    if leaks.edge_leak_length > 0 and in_border(place.shape, place.borders, place.centre,
                                                radius):
        return SealResult(False, geometry.body, "edge")
    return geometry
