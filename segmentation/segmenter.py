"""A trained MaskRCNN as a segmenter: observation arrays in, a `Prediction` out."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from segmentation.maskrcnn import image_tensor
from segmentation.prediction import Prediction

MASK_THRESHOLD = 0.5  # torchvision's eval masks are soft (N, 1, H, W)


class MaskRCNNSegmenter:
    """Wraps an eval-mode torchvision Mask R-CNN; keeps detections above `min_score`."""

    name = "maskrcnn"

    def __init__(self, model: torch.nn.Module, min_score: float = 0.5) -> None:
        self.model, self.min_score = model.eval(), min_score

    @torch.no_grad()
    def predict(self, observation: Any) -> Prediction:
        """`observation` needs `color` (H, W, 3) uint8 and `height` (H, W) metres."""
        x = image_tensor(torch.from_numpy(np.ascontiguousarray(observation.color)),
                         torch.from_numpy(np.ascontiguousarray(observation.height)))
        out = self.model([x])[0]
        keep = out["scores"] >= self.min_score
        masks = (out["masks"][keep, 0] > MASK_THRESHOLD).numpy()
        return Prediction(masks=masks.astype(bool), scores=out["scores"][keep].numpy())
