"""The truth one level below items: which compartment of a joined pack each pixel shows.

A joined pack is one item, so the data set gives it one mask; its seam looks as the gap
between two flush bags does. To measure what a model does at such seams (split a pack,
or merge two bags), the pixels of each pack are given to the compartment nearest them.
"""

from __future__ import annotations

import numpy as np

from picksim.sim.fusion import TopDownGrid
from picksim.sim.scene import Bag, Scene


def compartment_centres(scene: Scene, bag: Bag) -> list[tuple[float, float]]:
    """Tote-plane centres of a bag's compartments (one for a plain bag): each rigid part's
    centre of mass, the base's first."""
    client = scene.sim.client
    centres = [client.getBasePositionAndOrientation(bag.body)[0][:2]]
    centres += [client.getLinkState(bag.body, link)[0][:2]
                for link in range(len(bag.plan.shape.compartments) - 1)]
    return [(float(x), float(y)) for x, y in centres]


def compartment_labels(scene: Scene, instances: np.ndarray, grid: TopDownGrid
                       ) -> tuple[np.ndarray, dict[int, int]]:
    """The instance map with every compartment after a pack's first given a label of its
    own (above every instance id), and {label: instance} for those labels.

    Each of a pack's pixels goes to the compartment whose centre (its rigid part's centre
    of mass, in the tote plane) lies nearest.
    """
    labels = instances.copy()
    pack_of: dict[int, int] = {}
    next_label = int(max(instances.max(initial=0), max((b.instance for b in scene.bags),
                                                         default=0))) + 1
    for bag in scene.bags:
        parts = len(bag.plan.shape.compartments)
        if parts < 2:
            continue
        rows, cols = np.nonzero(instances == bag.instance)
        if rows.size == 0:
            continue
        x, y = grid.pixel_to_tote(rows, cols)
        distance = np.stack([np.hypot(x - cx, y - cy)
                             for cx, cy in compartment_centres(scene, bag)])
        nearest = np.argmin(distance, axis=0)
        for part in range(1, parts):
            labels[rows[nearest == part], cols[nearest == part]] = next_label
            pack_of[next_label] = bag.instance
            next_label += 1
    return labels, pack_of
