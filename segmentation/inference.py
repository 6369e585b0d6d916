"""The one prediction path: a model and an image in, hard instance masks out.

The robot's segmenters, the data-set evaluation, training's validation check and the
experiments all predict through these functions, so they keep the same detections and
draw the same samples:

- Score cut-off: a detection counts when its score is at least MIN_SCORE; the box head
  drops the rest itself (`prepare`), so the mask head never runs on them.
- Seeding: a latent model's K samples of an image come from a generator seeded by (run
  seed, a checksum of the image's colour and height arrays), `image_seed`. The same image
  gets the same samples whichever worker segments it, in whatever order, in a robot run
  or an evaluation.
"""

from __future__ import annotations

import zlib

import numpy as np
import torch

from segmentation.modes import check_mode
from segmentation.postprocess import confidence_masks, union_nms
from segmentation.prediction import Prediction, SampleSet

MIN_SCORE = 0.5  # the score a detection needs to be kept, everywhere
MASK_THRESHOLD = 0.5  # torchvision's eval masks are soft (N, 1, H, W)


def image_seed(seed: int, color: np.ndarray, height: np.ndarray) -> int:
    """One 63-bit seed from (run seed, the image's colour and height bytes): the one
    seeding rule of everything that draws at random per image."""
    content = [zlib.crc32(np.ascontiguousarray(a).tobytes()) for a in (color, height)]
    state = np.random.SeedSequence([seed, *content]).generate_state(1, np.uint64)[0]
    return int(state) & (2**63 - 1)


def sample_generator(seed: int, color: np.ndarray, height: np.ndarray,
                     device: torch.device | str = "cpu") -> torch.Generator:
    """The generator of an image's latent samples (`image_seed`), on the model's device."""
    return torch.Generator(device=device).manual_seed(image_seed(seed, color, height))


def prepare(model: torch.nn.Module) -> torch.nn.Module:
    """Eval mode, and the box head drops detections below MIN_SCORE itself (for K
    samples, K times the saving)."""
    model.roi_heads.score_thresh = max(model.roi_heads.score_thresh, MIN_SCORE)
    return model.eval()


def detection_set(detections: dict[str, torch.Tensor]) -> SampleSet:
    """torchvision's detections of one image as hard masks scoring at least MIN_SCORE."""
    keep = detections["scores"] >= MIN_SCORE
    masks = (detections["masks"][keep, 0] > MASK_THRESHOLD).cpu().numpy()
    return SampleSet(masks=masks.astype(bool), scores=detections["scores"][keep].cpu().numpy())


@torch.no_grad()
def detect(model: torch.nn.Module, image: torch.Tensor) -> SampleSet:
    """MaskRCNN's detections, or a latent model's prior mean, of one (4, H, W) image."""
    return detection_set(model([image])[0])


@torch.no_grad()
def draw_samples(model: torch.nn.Module, image: torch.Tensor, k: int,
                 generator: torch.Generator, temperature: float = 1.0
                 ) -> tuple[SampleSet, ...]:
    """K prior samples of a latent model for one image, each a full set of masks."""
    return tuple(detection_set(d) for d in model.sample([image], k, generator,
                                                         temperature=temperature)[0])


def combine(samples: tuple[SampleSet, ...], mode: str, p: float) -> SampleSet:
    """K samples as one set of masks: p-confidence masks (high precision) or Union-NMS
    (high recall)."""
    if mode == "confidence":
        merged = confidence_masks(list(samples), p)
    elif mode == "union":
        merged = union_nms(list(samples))[0]
    else:
        raise ValueError(f"K samples combine by confidence or union, not {mode!r}")
    return SampleSet(masks=merged.masks, scores=merged.scores)


def predict(model: torch.nn.Module, image: torch.Tensor, mode: str = "mean", p: float = 0.9,
            k: int = 16, generator: torch.Generator | None = None) -> Prediction:
    """One image's prediction: `mode` "mean" is a single pass (MaskRCNN, or the latent
    prior mean); "confidence" and "union" draw k samples from `generator` and combine them."""
    check_mode(mode)
    if mode == "mean":
        found = detect(model, image)
        return Prediction(masks=found.masks, scores=found.scores)
    if generator is None:
        raise ValueError(f"mode {mode!r} draws samples: it needs a generator")
    samples = draw_samples(model, image, k, generator)
    merged = combine(samples, mode, p)
    return Prediction(masks=merged.masks, scores=merged.scores, samples=samples)
