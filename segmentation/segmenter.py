"""Trained models as segmenters: observation arrays in, a `Prediction` out (through the
one prediction path, segmentation.inference)."""

from __future__ import annotations

from typing import Any

import torch

from segmentation.inference import TEXT_RULE, SampleRule, predict, sample_generator, score_floor
from segmentation.maskrcnn import image_tensor
from segmentation.modes import check_confidence, check_mode
from segmentation.prediction import Prediction


def observation_tensor(observation: Any, model: torch.nn.Module) -> torch.Tensor:
    """`observation` needs `color` (H, W, 3) uint8 and `height` (H, W) metres; the tensor
    lands on the model's device."""
    x = image_tensor(observation.color, observation.height)
    return x.to(next(model.parameters()).device)


class MaskRCNNSegmenter:
    """Wraps a torchvision Mask R-CNN (put in eval mode; its box head's threshold is
    raised to the prediction path's floor only while it predicts)."""

    name = "maskrcnn"

    def __init__(self, model: torch.nn.Module) -> None:
        self.model = model.eval()

    def predict(self, observation: Any) -> Prediction:
        with score_floor(self.model):
            return predict(self.model, observation_tensor(observation, self.model))


class LatentSegmenter:
    """Latent-MaskRCNN as a segmenter: the prior mean, or K prior samples merged into
    p-confidence masks (high precision) or by Union-NMS (high recall) as `rule` says,
    drawn as segmentation.inference seeds them (run seed, the observation's bytes)."""

    name = "latent"

    def __init__(self, model: torch.nn.Module, mode: str = "confidence", p: float = 0.9,
                 samples: int = 16, seed: int = 0, rule: SampleRule = TEXT_RULE) -> None:
        check_mode(mode)
        check_confidence(p)
        self.model, self.mode, self.p, self.k = model.eval(), mode, p, samples
        self.seed, self.rule = seed, rule

    def predict(self, observation: Any) -> Prediction:
        device = next(self.model.parameters()).device
        generator = sample_generator(self.seed, observation.color, observation.height, device)
        with score_floor(self.model, self.rule.floor(self.mode)):
            return predict(self.model, observation_tensor(observation, self.model), self.mode,
                           self.p, self.k, generator, self.rule)
