"""Loose film at a bag's outline: the edge leak.

A polybag is cut larger than its garment and welded shut at its outline. The slack film
gathers there: between the weld and the garment lies a border where the film is not held
flat by anything under it, curls, and is welded unevenly. Under vacuum it lifts off the
lip, and a lip that reaches into the border leaks. How wide that border is varies from bag
to bag (how much larger the bag was cut, how the garment lies in it): here each bag's
compartments draw their border widths from an exponential distribution of mean `length`
(`Leaks.edge_leak_length`, fitted to the real cell's sealed cups: docs/PROTOCOL.md), so a
lip whose nearest point lies d from the outline leaks with probability exp(-d / length)
over bags, and always the same on one bag (a second look at a grasp gives its verdict
again). Unlike creases, the leak follows the outline a mask is meant to find: a cup
planned on a mask that ends short of a bag's edge, or on the seam of two bags a mask
merged, lands nearer an outline than one planned on a true mask.
"""

from __future__ import annotations

import math

import numpy as np

from picksim.sim.polybag import BagShape


def draw_borders(shape: BagShape, length: float, rng: np.random.Generator) -> np.ndarray:
    """The loose border's width (metres) of each compartment of a bag."""
    return rng.exponential(length, len(shape.compartment_bounds))


def lip_to_outline(shape: BagShape, centre: np.ndarray, radius: float) -> tuple[int, float]:
    """The compartment under a lip centred at `centre` (bag frame) and the distance from
    the lip's nearest point to that compartment's outline (0 where the lip reaches over
    it; compartment -1 where the centre lies on the film between compartments)."""
    x, y = float(centre[0]), float(centre[1])
    for index, (lo, hi) in enumerate(shape.compartment_bounds):
        if lo <= x <= hi:
            inside = min(x - lo, hi - x, shape.width / 2 - abs(y))
            return index, max(inside - radius, 0.0)
    return -1, 0.0


def in_border(shape: BagShape, borders: np.ndarray, centre: np.ndarray, radius: float) -> bool:
    """Whether a lip reaches into the loose border of the compartment it lies on."""
    index, distance = lip_to_outline(shape, centre, radius)
    return index < 0 or distance < borders[index]


def edge_leak_probability(distance: float, length: float) -> float:
    """The chance over bags that a lip `distance` from the outline leaks."""
    return math.exp(-distance / length) if length > 0 else 0.0
