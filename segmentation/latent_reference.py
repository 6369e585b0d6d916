"""The three latent parts as the paper's public reference implementation builds them (its
facts, read from its files; none of its code): what `--model latent` is made of.

- `LevelInjection`: for each FPN level its own 1 x 1 conv over [features, tiled z] (C + d
  -> C), whose output replaces the level's features before the RPN; no residual. It starts
  at torch's default initialisation (`start="default"`, the reference's: the features
  randomly mixed, z a loud input from the first step), or as the identity on the features
  with z's weights at that default scale (`start="identity"`, an arm of the training
  curve: the features kept, z as loud).
- `AttentionEncoder` q(z|x, y): per ground-truth instance an RoIAlign crop of the levels
  the mask head reads, two in-box coordinate channels and the instance's mask in its box;
  three gated-residual conv blocks, each followed by a 2 x 2 max-pool; the map flattened
  (not averaged, so where the mask lies in its box is kept) and an MLP to one node per
  instance; layers of single-head attention over the image's nodes with gated node
  updates; a linear layer to mean and log-variance, averaged over the nodes.
- `LevelPrior` p(z|x): per level its own small conv stack (a conv block, a 2 x 2
  max-pool, a conv to 2 d channels), the spatial mean, summed over the levels; no MLP.

The crop size, node width and number of attention layers are config fields: the
reference's 64 px crops cost this 2-core CPU more than the rest of a training step
(docs/LATENT.md, "The reference form's costs").
"""

from __future__ import annotations

import math
from collections import OrderedDict

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torchvision.ops import MultiScaleRoIAlign, roi_align

from segmentation.latent import LatentConfig, split_gaussian

INJECTION_STARTS = ("default", "identity")
MASK_LEVELS = ["0", "1", "2", "3"]  # the levels torchvision's mask head pools from
POOLS = 3  # max-pools in the encoder's CNN: a crop of R px ends as an (R / 8)^2 map


class LevelInjection(nn.Module):
    """[f, tiled z] -> a 1 x 1 conv of its own per level, replacing f."""

    def __init__(self, channels: int, levels: int, config: LatentConfig) -> None:
        super().__init__()
        if config.injection_start not in INJECTION_STARTS:
            raise ValueError(f"injection_start must be one of {', '.join(INJECTION_STARTS)}, "
                             f"got {config.injection_start!r}")
        self.channels = channels
        self.convs = nn.ModuleList(nn.Conv2d(channels + config.latent_dim, channels, 1)
                                   for _ in range(levels))
        if config.injection_start == "identity":
            with torch.no_grad():
                for conv in self.convs:  # z's columns keep torch's default draw
                    conv.weight[:, :channels] = torch.eye(channels)[:, :, None, None]
                    conv.bias.zero_()

    def zero_z(self) -> None:
        """Make the maps independent of z (tests start from a model that ignores it)."""
        with torch.no_grad():
            for conv in self.convs:
                conv.weight[:, self.channels:] = 0

    def forward(self, features: OrderedDict[str, Tensor], z: Tensor) -> OrderedDict[str, Tensor]:
        """(B, d) latents on (B or 1, C, h, w) maps. A 1 x 1 conv of [f, tiled z] is the conv
        of f plus a per-channel shift from z, so one image's maps are convolved once for
        all of its k samples (`LatentMaskRCNN.sample`) and z is never tiled."""
        if len(features) != len(self.convs):
            raise ValueError(f"{len(self.convs)} injection convs for {len(features)} levels")
        c = self.channels
        out = OrderedDict()
        for conv, (name, f) in zip(self.convs, features.items(), strict=True):
            shift = (z @ conv.weight[:, c:, 0, 0].T + conv.bias)[:, :, None, None]
            out[name] = F.conv2d(f, conv.weight[:, :c]) + shift
        return out


class GatedResidualBlock(nn.Module):
    """x -> skip(x) + a * sigmoid(g), then ReLU, where (a, g) are the two halves of a
    GroupNorm'd 3 x 3 conv: the gate lets a block pass its input on where its own
    response is not wanted. `skip` is a 1 x 1 conv where the width changes."""

    def __init__(self, inputs: int, width: int, groups: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(inputs, 2 * width, 3, padding=1)
        self.norm = nn.GroupNorm(2 * groups, 2 * width)
        self.skip = nn.Identity() if inputs == width else nn.Conv2d(inputs, width, 1)

    def forward(self, x: Tensor) -> Tensor:
        a, g = self.norm(self.conv(x)).chunk(2, dim=1)
        return F.relu(self.skip(x) + a * torch.sigmoid(g))


class AttentionLayer(nn.Module):
    """Single-head attention over one image's nodes (key width `key`, value width
    `value`), each node updated by a gated residual: n + sigmoid(W_g [n, m]) * W_o m."""

    def __init__(self, width: int, key: int, value: int) -> None:
        super().__init__()
        self.query, self.key = nn.Linear(width, key), nn.Linear(width, key)
        self.value = nn.Linear(width, value)
        self.out = nn.Linear(value, width)
        self.gate = nn.Linear(width + value, width)
        self.scale = 1.0 / math.sqrt(key)

    def forward(self, nodes: Tensor) -> Tensor:
        weights = torch.softmax(self.query(nodes) @ self.key(nodes).T * self.scale, dim=1)
        message = weights @ self.value(nodes)  # (n, value)
        gate = torch.sigmoid(self.gate(torch.cat([nodes, message], dim=1)))
        return nodes + gate * self.out(message)


def box_coordinates(count: int, size: int, like: Tensor) -> Tensor:
    """(count, 2, size, size): x across and y down each crop, from -1 to 1 (where in its
    box a crop's pixel lies)."""
    ramp = torch.linspace(-1.0, 1.0, size, dtype=like.dtype, device=like.device)
    grid_y, grid_x = torch.meshgrid(ramp, ramp, indexing="ij")
    return torch.stack([grid_x, grid_y])[None].expand(count, -1, -1, -1)


class AttentionEncoder(nn.Module):
    """q(z|x, y): a crop per ground-truth instance -> CNN -> node; attention over the
    image's nodes; mean and log-variance averaged over them."""

    WIDTHS = (32, 64, 64)  # the three gated-residual blocks'

    def __init__(self, channels: int, config: LatentConfig) -> None:
        super().__init__()
        roi = config.encoder_roi
        if roi % 2 ** POOLS or roi < 2 ** POOLS:
            raise ValueError(f"encoder_roi must be a multiple of {2 ** POOLS}, got {roi}")
        self.roi = roi
        self.roi_pool = MultiScaleRoIAlign(MASK_LEVELS, roi, sampling_ratio=2)
        blocks, inputs = [], channels + 3  # features, x, y, mask
        for width in self.WIDTHS:
            blocks += [GatedResidualBlock(inputs, width, config.groups), nn.MaxPool2d(2)]
            inputs = width
        self.cnn = nn.Sequential(*blocks)
        cells = (roi // 2 ** POOLS) ** 2
        node = config.encoder_node
        self.embed = nn.Sequential(nn.Linear(inputs * cells, node), nn.ReLU(),
                                   nn.Linear(node, node))
        self.attention = nn.ModuleList(AttentionLayer(node, 16, 64)
                                       for _ in range(config.attention_layers))
        self.head = nn.Linear(node, 2 * config.latent_dim)  # torch's default init

    def crops(self, features: OrderedDict[str, Tensor], targets: list[dict[str, Tensor]],
              image_sizes: list[tuple[int, int]]) -> Tensor:
        """(sum N, C + 3, R, R): each instance's features, in-box coordinates and mask."""
        boxes = [t["boxes"] for t in targets]
        pooled = self.roi_pool(features, boxes, image_sizes)
        masks = []
        for t, b in zip(targets, boxes, strict=True):  # mask i cropped by box i
            rois = torch.cat([torch.arange(len(b), dtype=b.dtype, device=b.device)[:, None], b], 1)
            masks.append(roi_align(t["masks"][:, None].float(), rois, self.roi, aligned=True))
        return torch.cat([pooled, box_coordinates(len(pooled), self.roi, pooled),
                          torch.cat(masks)], dim=1)

    def forward(self, features: OrderedDict[str, Tensor], targets: list[dict[str, Tensor]],
                image_sizes: list[tuple[int, int]]) -> tuple[Tensor, Tensor]:
        nodes_all = self.embed(self.cnn(self.crops(features, targets, image_sizes)).flatten(1))
        out, start = [], 0
        for t in targets:
            nodes = nodes_all[start:start + len(t["boxes"])]
            start += len(nodes)
            if not len(nodes):  # an empty tote: the head's bias alone
                out.append(self.head.bias)
                continue
            for layer in self.attention:
                nodes = layer(nodes)
            out.append(self.head(nodes).mean(dim=0))  # mean and log-variance, node-averaged
        return split_gaussian(torch.stack(out))


class LevelPrior(nn.Module):
    """p(z|x): per level its own conv block, 2 x 2 max-pool and conv to (mu, logvar);
    spatial means summed over the levels."""

    def __init__(self, channels: int, levels: int, config: LatentConfig) -> None:
        super().__init__()
        self.stacks = nn.ModuleList(
            nn.Sequential(nn.Conv2d(channels, channels, 3, padding=1),
                          nn.GroupNorm(config.groups, channels), nn.ReLU(),
                          nn.MaxPool2d(2, ceil_mode=True),
                          nn.Conv2d(channels, 2 * config.latent_dim, 3, padding=1))
            for _ in range(levels))

    def forward(self, features: OrderedDict[str, Tensor]) -> tuple[Tensor, Tensor]:
        if len(features) != len(self.stacks):
            raise ValueError(f"{len(self.stacks)} prior stacks for {len(features)} levels")
        total = sum(stack(f).mean(dim=(2, 3))
                    for stack, f in zip(self.stacks, features.values(), strict=True))
        return split_gaussian(total)
