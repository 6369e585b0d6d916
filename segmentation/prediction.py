"""What every segmenter returns: instance masks with scores, and optionally its samples."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class SampleSet:
    """One sample of a latent model: a full set of instance masks for the image."""

    masks: np.ndarray  # (N, H, W) bool
    scores: np.ndarray  # (N,) float


@dataclass(frozen=True)
class Prediction:
    """Instance masks for one image, best first is not required; scores in [0, 1]."""

    masks: np.ndarray  # (N, H, W) bool
    scores: np.ndarray  # (N,) float
    samples: tuple[SampleSet, ...] = field(default=())  # the K sample sets of a latent model

    def __post_init__(self) -> None:
        if self.masks.ndim != 3 or self.masks.dtype != bool:
            raise ValueError(f"masks must be (N, H, W) bool, got {self.masks.shape} "
                             f"{self.masks.dtype}")
        if self.scores.shape != (len(self.masks),):
            raise ValueError(f"{len(self.masks)} masks but scores of shape {self.scores.shape}")

    @classmethod
    def empty(cls, shape: tuple[int, int]) -> Prediction:
        return cls(masks=np.zeros((0, *shape), dtype=bool), scores=np.zeros(0))
