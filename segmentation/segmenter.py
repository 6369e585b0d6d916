"""Trained models as segmenters: observation arrays in, a `Prediction` out."""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np
import torch

from segmentation.maskrcnn import image_tensor
from segmentation.postprocess import confidence_masks, union_nms
from segmentation.prediction import Prediction, SampleSet

MASK_THRESHOLD = 0.5  # torchvision's eval masks are soft (N, 1, H, W)
LATENT_MODES = ("confidence", "mean", "union")


def observation_seed(seed: int, observation: Any) -> int:
    """One 63-bit seed from (run seed, the observation's colour and height bytes): the one
    seeding rule of every segmenter that draws at random, so a record does not depend on
    which worker, or in which order, the observation was segmented."""
    content = [zlib.crc32(np.ascontiguousarray(a).tobytes())
               for a in (observation.color, observation.height)]
    state = np.random.SeedSequence([seed, *content]).generate_state(1, np.uint64)[0]
    return int(state) & (2**63 - 1)


def observation_tensor(observation: Any, model: torch.nn.Module) -> torch.Tensor:
    """`observation` needs `color` (H, W, 3) uint8 and `height` (H, W) metres; the tensor
    lands on the model's device."""
    x = image_tensor(torch.from_numpy(np.ascontiguousarray(observation.color)),
                     torch.from_numpy(np.ascontiguousarray(observation.height)))
    return x.to(next(model.parameters()).device)


def detection_set(detections: dict[str, torch.Tensor], min_score: float) -> SampleSet:
    """torchvision's detections of one image as hard masks above `min_score`."""
    keep = detections["scores"] >= min_score
    masks = (detections["masks"][keep, 0] > MASK_THRESHOLD).cpu().numpy()
    return SampleSet(masks=masks.astype(bool), scores=detections["scores"][keep].cpu().numpy())


def keep_above(model: torch.nn.Module, min_score: float) -> torch.nn.Module:
    """Make the box head drop detections below `min_score` itself, so the mask head never
    runs on what a segmenter would throw away (for K samples, K times the saving)."""
    model.roi_heads.score_thresh = max(model.roi_heads.score_thresh, min_score)
    return model.eval()


class MaskRCNNSegmenter:
    """Wraps an eval-mode torchvision Mask R-CNN; keeps detections above `min_score`."""

    name = "maskrcnn"

    def __init__(self, model: torch.nn.Module, min_score: float = 0.5) -> None:
        self.model, self.min_score = keep_above(model, min_score), min_score

    @torch.no_grad()
    def predict(self, observation: Any) -> Prediction:
        found = detection_set(self.model([observation_tensor(observation, self.model)])[0],
                              self.min_score)
        return Prediction(masks=found.masks, scores=found.scores)


class LatentSegmenter:
    """Latent-MaskRCNN as a segmenter: the prior mean, or K prior samples merged into
    p-confidence masks (high precision) or by Union-NMS (high recall).

    The samples of an observation are drawn from a generator seeded by (seed, the
    observation's bytes), so a run's records do not depend on which worker, or in which
    order, an observation was segmented.
    """

    name = "latent"

    def __init__(self, model: torch.nn.Module, mode: str = "confidence", p: float = 0.9,
                 samples: int = 16, seed: int = 0, min_score: float = 0.5) -> None:
        if mode not in LATENT_MODES:
            raise ValueError(f"unknown mode {mode!r}; choose from {', '.join(LATENT_MODES)}")
        if not 0.0 < p <= 1.0:
            raise ValueError(f"p must lie in (0, 1], got {p}")
        self.model, self.mode, self.p, self.k = keep_above(model, min_score), mode, p, samples
        self.seed, self.min_score = seed, min_score

    def generator(self, observation: Any) -> torch.Generator:
        device = next(self.model.parameters()).device
        return torch.Generator(device=device).manual_seed(observation_seed(self.seed, observation))

    @torch.no_grad()
    def sample_sets(self, observation: Any) -> tuple[SampleSet, ...]:
        found = self.model.sample([observation_tensor(observation, self.model)], self.k,
                                  self.generator(observation))[0]
        return tuple(detection_set(d, self.min_score) for d in found)

    @torch.no_grad()
    def predict(self, observation: Any) -> Prediction:
        if self.mode == "mean":
            found = detection_set(self.model([observation_tensor(observation, self.model)])[0],
                                  self.min_score)
            return Prediction(masks=found.masks, scores=found.scores)
        samples = self.sample_sets(observation)
        if self.mode == "confidence":
            merged = confidence_masks(list(samples), self.p)
            masks, scores = merged.masks, merged.scores
        else:
            union, _ = union_nms(list(samples))
            masks, scores = union.masks, union.scores
        return Prediction(masks=masks, scores=scores, samples=samples)
