"""The MaskRCNN baseline: torchvision's Mask R-CNN, small, trained from scratch.

ResNet-18 with GroupNorm (no downloadable weights exist here, and frozen random
BatchNorm trains badly on batches of 4), a narrow FPN, narrow heads, a 4-channel input
(RGB + height) at its native size (no resize to 800 px), and anchors sized for bags at
2.5 mm per pixel (48-144 px long). Sizes follow the first budget probe (64 FPN channels,
heads of 64/256), with fewer training proposals than torchvision's defaults (see below).

The body stops after ResNet-18's third stage (`body_layers = 3`; the FPN adds the stride-32
level by max-pooling). The fourth stage holds 8.4 M of the full model's 12.5 M weights: 50 MB
in fp32, over the 25 MB a shipped weight file may hold, while at 240 x 160 px its 8 x 5 cell
map adds little that the pooled level lacks. Without it the model has 4.0 M weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torchvision.models import resnet18
from torchvision.models.detection import MaskRCNN
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.models.detection.backbone_utils import BackboneWithFPN
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor, TwoMLPHead
from torchvision.models.detection.mask_rcnn import MaskRCNNHeads
from torchvision.models.detection.rpn import RPNHead
from torchvision.ops.feature_pyramid_network import LastLevelMaxPool

from segmentation.fast_heads import MaskPredictor, as_native

# Input normalisation: colour in [0, 1], height in metres (tote floor 0, rim 0.3).
CHANNEL_MEAN = (0.5, 0.5, 0.5, 0.10)
CHANNEL_STD = (0.25, 0.25, 0.25, 0.08)


@dataclass(frozen=True)
class ModelConfig:
    image_size: tuple[int, int] = (160, 240)  # rows, cols of the observation
    fpn_channels: int = 64
    groups: int = 8  # GroupNorm groups
    box_head: int = 256
    mask_head: int = 64
    body_layers: int = 3  # ResNet-18 stages feeding the FPN (4 = the whole body)
    anchor_sizes: tuple[int, ...] = (16, 32, 64, 128)  # one per FPN level (+ pool), pixels
    aspect_ratios: tuple[float, ...] = (0.5, 1.0, 2.0)
    detections: int = 50
    score_threshold: float = 0.05
    # Proposals kept in training and RoIs sampled per image. torchvision's 2000 / 2000 / 512
    # cost 3.3 s per batch of 4 default totes on 2 cores; 1000 / 500 / 128 cost 1.6 s.
    rpn_pre_nms_train: int = 1000
    rpn_post_nms_train: int = 500
    roi_batch: int = 128
    # Proposals kept at test time: a tote holds at most 20 bags, torchvision keeps 1000.
    rpn_pre_nms_test: int = 300
    rpn_post_nms_test: int = 300


def _group_norm(groups: int):
    return lambda channels: nn.GroupNorm(groups, channels)


def build_backbone(config: ModelConfig) -> BackboneWithFPN:
    """ResNet-18 body on 4 channels with GroupNorm, all layers trainable, FPN on top."""
    if not 1 <= config.body_layers <= 4:
        raise ValueError(f"body_layers must be 1-4, got {config.body_layers}")
    if len(config.anchor_sizes) != config.body_layers + 1:
        raise ValueError(f"{config.body_layers} body stages and the pooled level need "
                         f"{config.body_layers + 1} anchor sizes, got {config.anchor_sizes}")
    body = resnet18(weights=None, norm_layer=_group_norm(config.groups))
    body.conv1 = nn.Conv2d(4, 64, kernel_size=7, stride=2, padding=3, bias=False)
    stages = range(config.body_layers)
    # IntermediateLayerGetter drops every stage after the last one returned.
    return BackboneWithFPN(body, return_layers={f"layer{i + 1}": str(i) for i in stages},
                           in_channels_list=[64 * 2 ** i for i in stages],
                           out_channels=config.fpn_channels, extra_blocks=LastLevelMaxPool())


def maskrcnn_parts(config: ModelConfig) -> dict:
    """The constructor arguments of MaskRCNN that both models share."""
    backbone = build_backbone(config)
    anchors = AnchorGenerator(sizes=tuple((s,) for s in config.anchor_sizes),
                              aspect_ratios=(config.aspect_ratios,) * len(config.anchor_sizes))
    c = config.fpn_channels
    rows, cols = config.image_size
    return dict(
        backbone=backbone, num_classes=None, min_size=min(rows, cols), max_size=max(rows, cols),
        image_mean=list(CHANNEL_MEAN), image_std=list(CHANNEL_STD),
        rpn_anchor_generator=anchors,
        rpn_head=RPNHead(c, anchors.num_anchors_per_location()[0]),
        box_head=TwoMLPHead(c * 7 * 7, config.box_head),
        box_predictor=FastRCNNPredictor(config.box_head, 2),
        mask_head=MaskRCNNHeads(c, [config.mask_head] * 4, 1),
        mask_predictor=MaskPredictor(config.mask_head, config.mask_head, 2),
        box_detections_per_img=config.detections, box_score_thresh=config.score_threshold,
        rpn_pre_nms_top_n_train=config.rpn_pre_nms_train,
        rpn_post_nms_top_n_train=config.rpn_post_nms_train,
        box_batch_size_per_image=config.roi_batch,
        rpn_pre_nms_top_n_test=config.rpn_pre_nms_test,
        rpn_post_nms_top_n_test=config.rpn_post_nms_test)


def build_maskrcnn(config: ModelConfig = ModelConfig()) -> MaskRCNN:
    """The baseline model, with one foreground class (polybag)."""
    model = MaskRCNN(**maskrcnn_parts(config))
    model.transform = as_native(model.transform)
    return model


def image_tensor(color: torch.Tensor | np.ndarray, height: torch.Tensor | np.ndarray
                 ) -> torch.Tensor:
    """(H, W, 3) uint8 colour and (H, W) height in metres, as tensors or arrays (an
    observation's, a data set's) -> (4, H, W) float input."""
    color, height = (x if isinstance(x, torch.Tensor) else torch.from_numpy(np.ascontiguousarray(x))
                     for x in (color, height))
    rgb = color.permute(2, 0, 1).float() / 255.0
    return torch.cat([rgb, height[None].float()], dim=0)
