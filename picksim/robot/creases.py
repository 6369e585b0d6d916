"""Film creases: where a polybag's film has slack and folds over itself.

A bag is cut larger than the folded garment it holds, and the slack lies in creases: a
doubled ridge of film with an open channel along each side. A cup lip laid across a
crease leaks through the channel, whatever the bellows takes up (docs/ROBOT.md, "The robot":
sealed cups). The film and its creases do not show in the cameras' geometry (the mesh is
1.5 cm coarse and a crease is a fraction of a millimetre high), so they are drawn here,
where the seal is decided, from their own stream: a scene is the same with or without
them.

`density` d is creases crossing a metre of straight line drawn across the bag (the count
along a ruler laid on it). Creases of mean length L, uniform in place and orientation at
N per square metre, cross a unit line 2 N L / pi times (Buffon), and come within r of a
point N (pi r^2 + 2 r L) times (the kinematic formula), so a lip of radius r lies across
mu = pi d r (1 + pi r / (2 L)) creases on average and leaks with probability 1 - exp(-mu)
(`leak_probability`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from picksim.sim.polybag import BagShape

CREASE_LENGTH = (0.03, 0.08)  # metres: creases run a few centimetres before they flatten
MEAN_LENGTH = sum(CREASE_LENGTH) / 2


@dataclass(frozen=True)
class Creases:
    """Straight creases of one bag, as segments in its bag frame."""

    starts: np.ndarray  # (n, 2)
    ends: np.ndarray  # (n, 2)


def leak_probability(density: float, radius: float) -> float:
    """The chance that a lip of `radius` laid anywhere on a bag lies across a crease."""
    mu = math.pi * density * radius * (1 + math.pi * radius / (2 * MEAN_LENGTH))
    return 1.0 - math.exp(-mu)


def draw_creases(shape: BagShape, density: float, rng: np.random.Generator) -> Creases:
    """A bag's creases: a Poisson count over its footprint, uniform centres, orientations
    and lengths in CREASE_LENGTH."""
    per_area = math.pi * density / (2 * MEAN_LENGTH)
    n = int(rng.poisson(per_area * shape.length * shape.width))
    centres = rng.uniform([-shape.length / 2, -shape.width / 2],
                          [shape.length / 2, shape.width / 2], (n, 2))
    angles = rng.uniform(0, math.pi, n)
    half = rng.uniform(*CREASE_LENGTH, n)[:, None] / 2
    direction = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    return Creases(starts=centres - half * direction, ends=centres + half * direction)


def under_lip(creases: Creases, centre: np.ndarray, radius: float) -> bool:
    """Whether some crease passes within `radius` of a lip's centre (bag-frame xy): a
    crease longer than the lip's diameter that comes this near crosses the lip."""
    if not len(creases.starts):
        return False
    along = creases.ends - creases.starts
    t = np.clip(np.einsum("ij,ij->i", centre - creases.starts, along)
                / np.maximum(np.einsum("ij,ij->i", along, along), 1e-12), 0.0, 1.0)
    nearest = creases.starts + t[:, None] * along
    return bool((np.linalg.norm(nearest - centre, axis=1) < radius).any())
