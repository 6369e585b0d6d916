"""The one prediction path: a model and an image in, hard instance masks out.

The robot's segmenters, the data-set evaluation, training's validation check and the
experiments all predict through these functions, so they keep the same detections and
draw the same samples:

- Score cut-off: a detection counts when its score is at least MIN_SCORE; the box head
  drops the rest itself (`score_floor`, while it predicts), so the mask head never runs
  on them. A latent model's samples follow its `SampleRule`: the text's (MIN_SCORE,
  ceil(p K)) or the reference implementation's (0.1 and int(p K) for confidence masks,
  0.01 for Union-NMS).
- Seeding: a latent model's K samples of an image come from a generator seeded by (run
  seed, a checksum of the image's colour and height arrays), `image_seed`. The same image
  gets the same samples whichever worker segments it, in whatever order, in a robot run
  or an evaluation.
"""

from __future__ import annotations

import contextlib
import math
import zlib
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import torch

from segmentation.modes import check_mode
from segmentation.postprocess import confidence_masks, union_nms
from segmentation.prediction import Prediction, SampleSet

MIN_SCORE = 0.5  # the score a detection needs to be kept, everywhere
MASK_THRESHOLD = 0.5  # torchvision's eval masks are soft (N, 1, H, W)


@dataclass(frozen=True)
class SampleRule:
    """How a latent model's K samples become one set of masks: the score a sample's
    detection needs to enter each merge, how many samples a confidence mask needs, and
    Union-NMS's cluster rule. The defaults are this project's reading of the paper's text;
    `REFERENCE_RULE` holds the constants of the authors' public implementation."""

    confidence_floor: float = MIN_SCORE
    union_floor: float = MIN_SCORE
    count: str = "ceil"  # samples a p-confidence mask needs: "ceil" ceil(p K), "floor" int(p K)
    union_keep_top: bool = True  # a cluster keeps its top member whole (never less than NMS)
    union_area_share: float = 0.0  # a cluster is dropped below this share of its members' area

    def __post_init__(self) -> None:
        if self.count not in ("ceil", "floor"):
            raise ValueError(f"count must be 'ceil' or 'floor', got {self.count!r}")

    def floor(self, mode: str) -> float:
        """The score a detection needs in `mode` (the prior mean keeps MIN_SCORE)."""
        return {"confidence": self.confidence_floor, "union": self.union_floor}.get(mode,
                                                                                    MIN_SCORE)

    def needed(self, k: int, p: float) -> int:
        """Of k samples, how many a p-confidence mask is intersected from (at least 1)."""
        count = math.ceil(k * p - 1e-9) if self.count == "ceil" else int(k * p + 1e-9)
        return max(count, 1)


TEXT_RULE = SampleRule()
# The reference's polybag benchmark: 14 of 16 samples at p = 0.9, detections above 0.1 in
# the confidence masks and 0.01 in Union-NMS (whose clusters are the members' mean above
# 0.1, kept at 0.1 of their mean area).
REFERENCE_RULE = SampleRule(confidence_floor=0.1, union_floor=0.01, count="floor",
                            union_keep_top=False, union_area_share=0.1)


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


@contextlib.contextmanager
def score_floor(model: torch.nn.Module, floor: float | None = None) -> Iterator[None]:
    """Inside, the box head drops detections below `floor` (default MIN_SCORE) itself (for
    K samples, K times the saving), never below the model's own threshold; the threshold
    is restored on leaving, so one model can serve segmenters of different floors."""
    heads = model.roi_heads
    own = heads.score_thresh
    heads.score_thresh = max(own, MIN_SCORE if floor is None else floor)
    try:
        yield
    finally:
        heads.score_thresh = own


def detection_set(detections: dict[str, torch.Tensor], floor: float | None = None
                  ) -> SampleSet:
    """torchvision's detections of one image as hard masks scoring at least `floor`
    (default MIN_SCORE)."""
    keep = detections["scores"] >= (MIN_SCORE if floor is None else floor)
    masks = (detections["masks"][keep, 0] > MASK_THRESHOLD).cpu().numpy()
    return SampleSet(masks=masks.astype(bool), scores=detections["scores"][keep].cpu().numpy())


@torch.inference_mode()  # no autograd bookkeeping at all: the same numbers, less overhead
def detect(model: torch.nn.Module, image: torch.Tensor) -> SampleSet:
    """MaskRCNN's detections, or a latent model's prior mean, of one (4, H, W) image."""
    return detection_set(model([image])[0])


@torch.inference_mode()
def draw_samples(model: torch.nn.Module, image: torch.Tensor, k: int,
                 generator: torch.Generator, temperature: float = 1.0,
                 floor: float | None = None) -> tuple[SampleSet, ...]:
    """K prior samples of a latent model for one image, each a full set of masks scoring
    at least `floor` (default MIN_SCORE)."""
    return tuple(detection_set(d, floor) for d in model.sample([image], k, generator,
                                                               temperature=temperature)[0])


def _above(sample: SampleSet, floor: float) -> SampleSet:
    keep = sample.scores >= floor
    return SampleSet(masks=sample.masks[keep], scores=sample.scores[keep])


def combine(samples: tuple[SampleSet, ...], mode: str, p: float,
            rule: SampleRule = TEXT_RULE) -> SampleSet:
    """K samples as one set of masks: p-confidence masks (high precision) or Union-NMS
    (high recall), each from the detections scoring at least the rule's floor."""
    kept = [_above(s, rule.floor(mode)) for s in samples]
    if mode == "confidence":
        merged = confidence_masks(kept, p, need=rule.needed(len(kept), p))
    elif mode == "union":
        merged = union_nms(kept, keep_top=rule.union_keep_top,
                           area_share=rule.union_area_share)[0]
    else:
        raise ValueError(f"K samples combine by confidence or union, not {mode!r}")
    return SampleSet(masks=merged.masks, scores=merged.scores)


def predict(model: torch.nn.Module, image: torch.Tensor, mode: str = "mean", p: float = 0.9,
            k: int = 16, generator: torch.Generator | None = None,
            rule: SampleRule = TEXT_RULE) -> Prediction:
    """One image's prediction: `mode` "mean" is a single pass (MaskRCNN, or the latent
    prior mean); "confidence" and "union" draw k samples from `generator` and combine them
    by `rule`."""
    check_mode(mode)
    if mode == "mean":
        found = detect(model, image)
        return Prediction(masks=found.masks, scores=found.scores)
    if generator is None:
        raise ValueError(f"mode {mode!r} draws samples: it needs a generator")
    samples = draw_samples(model, image, k, generator, floor=rule.floor(mode))
    merged = combine(samples, mode, p, rule)
    return Prediction(masks=merged.masks, scores=merged.scores, samples=samples)
