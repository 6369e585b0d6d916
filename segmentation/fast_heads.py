"""Exact stand-ins for two torchvision pieces that are slow on CPU, same weights, same sums.

Measured on 2 cores with the latent model's 16 samples (263 detections), see
experiments/bench/bench_inference.py:
- `MaskPredictor`: the mask predictor run on chunks of RoIs (120 ms -> 70 ms).
- `NativeTransform`: torchvision's transform whose postprocess pastes the 28 x 28 masks
  into the image with one cv2.resize per mask instead of a torch interpolate call per mask
  (106 -> 19 ms). Same expanded box, same bilinear weights (half-pixel centres).
"""

from __future__ import annotations

import cv2
import torch
import torch.nn.functional as F
from torch import Tensor
from torchvision.models.detection.mask_rcnn import MaskRCNNPredictor
from torchvision.models.detection.roi_heads import expand_boxes
from torchvision.models.detection.transform import GeneralizedRCNNTransform

PASTE_PADDING = 1  # torchvision pads each mask by one cell before pasting


class MaskPredictor(MaskRCNNPredictor):
    """torchvision's `MaskRCNNPredictor` (same parameters and state-dict keys), run on
    chunks of RoIs: its 64-channel 28 x 28 map is 53 MB for 263 RoIs and the ReLU and the
    logits conv over it are memory-bound; chunks of 32 RoIs stay in cache. (A 1 x 1 conv
    plus pixel shuffle in place of the transposed conv was slower: 140 ms.)"""

    CHUNK = 32

    def forward(self, x: Tensor) -> Tensor:
        return torch.cat([super(MaskPredictor, self).forward(c) for c in x.split(self.CHUNK)])


def paste_masks(masks: Tensor, boxes: Tensor, size: tuple[int, int]) -> Tensor:
    """(N, 1, M, M) soft masks in their (N, 4) boxes -> (N, 1, H, W), as torchvision's
    `paste_masks_in_image`: pad by one cell, widen the box by (M + 2) / M, truncate it to
    integers, bilinear resize to its size, clip to the image."""
    rows, cols = size
    out = torch.zeros((len(masks), 1, rows, cols), dtype=masks.dtype)
    if not len(masks):
        return out.to(masks.device)
    m = masks.shape[-1]
    padded = F.pad(masks[:, 0], (PASTE_PADDING,) * 4).detach().cpu().numpy()
    expanded = expand_boxes(boxes, (m + 2 * PASTE_PADDING) / m).to(torch.int64).tolist()
    canvas = out.numpy()
    for i, (x0, y0, x1, y1) in enumerate(expanded):
        width, height = max(x1 - x0 + 1, 1), max(y1 - y0 + 1, 1)
        resized = cv2.resize(padded[i], (width, height), interpolation=cv2.INTER_LINEAR)
        c0, c1, r0, r1 = max(x0, 0), min(x1 + 1, cols), max(y0, 0), min(y1 + 1, rows)
        if c1 > c0 and r1 > r0:
            canvas[i, 0, r0:r1, c0:c1] = resized[r0 - y0:r1 - y0, c0 - x0:c1 - x0]
    return out.to(masks.device)


class NativeTransform(GeneralizedRCNNTransform):
    """torchvision's transform with `paste_masks` in its postprocess."""

    def postprocess(self, result: list[dict[str, Tensor]], image_shapes: list[tuple[int, int]],
                    original_image_sizes: list[tuple[int, int]]) -> list[dict[str, Tensor]]:
        if self.training:
            return result
        masks = [r.pop("masks", None) for r in result]
        result = super().postprocess(result, image_shapes, original_image_sizes)
        for r, m, size in zip(result, masks, original_image_sizes, strict=True):
            if m is not None:
                r["masks"] = paste_masks(m, r["boxes"], size)
        return result


def as_native(transform: GeneralizedRCNNTransform) -> NativeTransform:
    """The same transform (sizes, normalisation) with the fast paste."""
    return NativeTransform(transform.min_size, transform.max_size, transform.image_mean,
                           transform.image_std, size_divisible=transform.size_divisible,
                           fixed_size=transform.fixed_size)

