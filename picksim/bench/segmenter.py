"""The one interface between the simulator and any segmentation model."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from picksim.sim.observation import Observation
from segmentation.prediction import Prediction


class Segmenter(Protocol):
    """Anything that turns an observation into instance masks."""

    def predict(self, observation: Observation) -> Prediction: ...


class OracleSegmenter:
    """Ground-truth masks of the visible surface: the harness's floor (physics alone)."""

    name = "oracle"

    def predict(self, observation: Observation) -> Prediction:
        ids = [int(i) for i in np.unique(observation.instances) if i > 0]
        if not ids:
            return Prediction.empty(observation.instances.shape)
        masks = np.stack([observation.instances == i for i in ids])
        return Prediction(masks=masks, scores=np.ones(len(ids)))
