"""The spatial extension (not the paper's): z is a map, one code of `latent_dim` per cell
of the stride-16 FPN level, which `SpatialInjection` (the paper's two 3 x 3 convs) resizes
to each level. One image-wide z must carry every seam's seal-or-gap choice at once; a code
per cell lets each seam choose on its own. `SpatialConfig` names the form,
`spatial_parts` builds the model."""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from segmentation.latent import (
    ConvInjection,
    gaussian_head,
    prior_convs,
    resized_conv,
    split_gaussian,
)
from segmentation.latent_cells import SPATIAL_LEVEL
from segmentation.latent_truth import TruthConfig, cell_truth, check_truth, truth_path


@dataclass(frozen=True)
class SpatialConfig(TruthConfig):
    """A z per cell read by the convs injection, with a prior per cell; the truth path, if
    on, reads each cell's meeting map."""

    encoder_truth_gain: float = 0.0  # no truth path unless set

    @property
    def form(self) -> str:
        return "spatial"


def check_spatial(config: SpatialConfig) -> None:
    """A spatial z is a map read by the convs injection, with a prior per cell."""
    if config.injection != "convs":
        raise ValueError("a spatial z needs the convs injection (a bias is one shift "
                         "everywhere; placing is for a global z)")
    if config.encoder_truth_statistic != "meeting":
        raise ValueError("a spatial truth path reads each cell's meeting map; the area "
                         "and grid statistics are one code per image (global layout)")
    if config.prior != "pooled" or config.encoder != "graph":
        raise ValueError("a spatial z has a prior and an encoder per cell of its own")
    check_truth(config)


def spatial_parts(config: SpatialConfig) -> tuple[nn.Module, nn.Module, nn.Module]:
    """(prior, encoder, injection) of the spatial form, made in that order."""
    c = config.fpn_channels
    return SpatialPrior(c, config), SpatialEncoder(c, config), SpatialInjection(c, config)


class SpatialInjection(ConvInjection):
    """The paper's two 3 x 3 convs, reading a z map (k, d, rows, cols) resized to each
    level bilinearly in place of a tiled code."""

    def code_part(self, z: Tensor, shape: tuple[int, int]) -> Tensor:
        if z.dim() != 4:
            raise ValueError("the spatial injection reads a z map (k, d, rows, cols)")
        return resized_conv(z, self.first.weight[:, -self.z_dim:], shape)


class SpatialPrior(nn.Module):
    """p(z|x) per cell of the stride-16 level: two 3 x 3 convs, a 1 x 1 conv to (mu, logvar)."""

    def __init__(self, channels: int, config: SpatialConfig) -> None:
        super().__init__()
        self.conv = prior_convs(channels, channels, 3, config.groups)
        self.head = gaussian_head(channels, config.latent_dim, 0.0, spread_means=False,
                                   per_cell=True)

    def forward(self, features: OrderedDict[str, Tensor]) -> tuple[Tensor, Tensor]:
        return split_gaussian(self.head(self.conv(features[SPATIAL_LEVEL])), dim=1)


class SpatialEncoder(nn.Module):
    """q(z|x, y) per cell: the stride-16 level beside the ground truth's cover and meeting
    maps pooled to it (`meeting_map`), three 3 x 3 convs, a 1 x 1 conv to (mu, logvar)."""

    def __init__(self, channels: int, config: SpatialConfig) -> None:
        super().__init__()
        w = config.encoder_width
        self.conv = nn.Sequential(
            nn.Conv2d(channels + 2, w, 3, padding=1), nn.GroupNorm(config.groups, w), nn.ReLU(),
            nn.Conv2d(w, w, 3, padding=1), nn.GroupNorm(config.groups, w), nn.ReLU(),
            nn.Conv2d(w, w, 3, padding=1), nn.ReLU())
        self.head = gaussian_head(w, config.latent_dim, config.posterior_logvar_init,
                                   spread_means=True, per_cell=True)
        self.truth = truth_path(nn.Conv2d(2, config.latent_dim, 1), config.encoder_truth_gain)

    def forward(self, features: OrderedDict[str, Tensor], targets: list[dict[str, Tensor]],
                image_sizes: list[tuple[int, int]]) -> tuple[Tensor, Tensor]:
        level = features[SPATIAL_LEVEL]
        pooled = cell_truth(level, targets)
        mu, logvar = split_gaussian(self.head(self.conv(torch.cat([level, pooled], dim=1))), dim=1)
        if self.truth is not None:
            mu = mu + self.truth(pooled)
        return mu, logvar

