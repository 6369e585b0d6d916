"""A data set's image rebuilt from its seed, to label its joined packs' compartments: the
data set gives a pack one mask, the measurements of what a model does at a pack's seal
need the two halves."""

from __future__ import annotations

import numpy as np

from picksim.config import SceneConfig
from picksim.errors import UsageError
from picksim.sim.bullet import BulletSim
from picksim.sim.compartments import compartment_labels
from picksim.sim.observation import Viewer
from picksim.sim.scene import build_scene
from segmentation.data import ToteDataset
from segmentation.metrics import label_map

MIN_BAG_PX = 200  # visible pixels a bag needs to be counted (a cup's disc is about 100)


class CompartmentTruth:
    """Rebuilds each image's tote from its seed to label a joined pack's compartments;
    for a data set without packs the items are the compartments."""

    def __init__(self, dataset: ToteDataset) -> None:
        recorded = dataset.info["scene_config"]  # made before joined pairs existed: none
        self.config = SceneConfig.from_dict({"joined_pair_share": 0.0, **recorded})
        self.sim = BulletSim(self.config.time_step) if self.config.joined_pair_share else None
        self.viewer = Viewer.from_config(self.config)

    def labels(self, dataset: ToteDataset, index: int, truths: np.ndarray
               ) -> tuple[np.ndarray, dict[int, int]]:
        """(compartment label map numbered as `label_map(truths)` for items, packs' second
        compartments after them; {label: item label}). A UsageError where the rebuilt tote
        is not the data set's (made by another version of the scene code)."""
        items = label_map(truths)
        if self.sim is None:
            return items, {int(i): int(i) for i in np.unique(items) if i > 0}
        scene = build_scene(self.sim, self.config, int(dataset.images[index]["scene_seed"]))
        observed = self.viewer.observe(scene, scene.noise_rng()).instances
        ids = [int(i) for i in np.unique(observed) if i > 0]
        if len(ids) != len(truths) or not all(
                np.array_equal(observed == i, t) for i, t in zip(ids, truths, strict=True)):
            raise UsageError(f"image {index} of {dataset.root} rebuilt from its seed differs "
                             "from the data set: made by another version of the scene code?")
        labels, pack_of = compartment_labels(scene, observed, self.viewer.grid)
        number = {old: k + 1 for k, old in enumerate(ids)}
        parts = np.zeros_like(items)
        item_of = {}
        for old, new in number.items():
            parts[labels == old] = new
            item_of[new] = new
        for k, (label, instance) in enumerate(pack_of.items()):
            parts[labels == label] = len(ids) + 1 + k
            item_of[len(ids) + 1 + k] = number[instance]
        return parts, item_of

    def compartments(self, dataset: ToteDataset, index: int, truths: np.ndarray) -> int:
        """How many compartments image `index`'s visible items have: more than its items
        where some item is a joined pack (on two-pack totes, `joined_pair_scope` "tote":
        where the tote's product is a two-pack)."""
        return len(self.labels(dataset, index, truths)[1])
