"""Loose film at a bag's outline: the edge leak.

A polybag is cut larger than its garment and welded shut at its outline. The slack film
gathers there: between the weld and the garment lies a border where nothing under the
film holds it flat, and the weld itself is uneven. Under vacuum that film lifts off the
lip, so a lip that reaches into the border leaks. How wide the border is changes along
the outline, with how the garment lies and how the weld ran: here each side of each
compartment is cut into pieces of BORDER_PIECE, and each piece's border width is drawn
from an exponential distribution of mean `length` (`Leaks.edge_leak_length`, fitted to
the real cell's sealed cups: docs/PROTOCOL.md). A lip whose nearest point lies d from the
outline leaks when d is below the width of the piece nearest to it: over bags and places
with probability exp(-d / length), and always the same at one place on one bag (a second
look at a grasp gives its verdict again; no bag is made unpickable, its middle seals).
Unlike creases, the leak follows the outline a mask is meant to find: a cup planned on a
mask that ends short of a bag's edge, or on the seam of two bags a mask merged, lands
nearer an outline than one planned on a true mask.
"""

from __future__ import annotations

import math

import numpy as np

from picksim.sim.polybag import BagShape

BORDER_PIECE = 0.03  # metres of outline over which the film lies one way (a crease's length)
SIDES = 4  # of a compartment: y = -w/2, y = +w/2 (along x); x = lo, x = hi (along y)

Borders = list[list[np.ndarray]]  # [compartment][side] -> width of each piece, metres


def draw_borders(shape: BagShape, length: float, rng: np.random.Generator) -> Borders:
    """The loose border's width along every side of every compartment of a bag."""
    borders = []
    for lo, hi in shape.compartment_bounds:
        sides = []
        for side in range(SIDES):
            extent = (hi - lo) if side < 2 else shape.width
            sides.append(rng.exponential(length, max(1, math.ceil(extent / BORDER_PIECE))))
        borders.append(sides)
    return borders


def nearest_side(shape: BagShape, centre: np.ndarray, radius: float
                 ) -> tuple[int, int, float, float]:
    """(compartment, side, position along that side from its start, distance from the
    lip's nearest point to it) of a lip centred at `centre` (bag frame); compartment -1
    where the centre lies on the film between compartments (distance 0)."""
    x, y = float(centre[0]), float(centre[1])
    half = shape.width / 2
    for index, (lo, hi) in enumerate(shape.compartment_bounds):
        if lo <= x <= hi:
            gaps = (y + half, half - y, x - lo, hi - x)
            side = int(np.argmin(gaps))
            along = x - lo if side < 2 else y + half
            return index, side, along, max(gaps[side] - radius, 0.0)
    return -1, 0, 0.0, 0.0


def in_border(shape: BagShape, borders: Borders, centre: np.ndarray, radius: float) -> bool:
    """Whether a lip reaches into the loose border of the outline nearest to it."""
    index, side, along, distance = nearest_side(shape, centre, radius)
    if index < 0:
        return True
    pieces = borders[index][side]
    piece = min(int(max(along, 0.0) // BORDER_PIECE), len(pieces) - 1)
    return distance < pieces[piece]


def edge_leak_probability(distance: float, length: float) -> float:
    """The chance over bags and places that a lip `distance` from the outline leaks."""
    return math.exp(-distance / length) if length > 0 else 0.0
