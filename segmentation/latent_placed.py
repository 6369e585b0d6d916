"""The placed extension (not the paper's): one global z, given a place. A tiled z tells
every pixel the same code and nothing tells a pixel which part of the code is about it;
`PlacedInjection` also spreads z over a grid of 32 px cells, and `PlacedPrior` keeps the
cells apart so that a draw can say where (the paper's prior averages the image).
`PlacedConfig` holds its fields, `placed_parts` builds the model."""

from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from segmentation.latent import (
    BiasInjection,
    ConvInjection,
    LatentConfig,
    LatentPrior,
    gaussian_head,
    prior_convs,
    resized_conv,
    split_gaussian,
)
from segmentation.latent_cells import (
    GRID_STRIDE,
    SPATIAL_LEVEL,
    SPATIAL_STRIDE,
    grid_shape,
    oriented,
)
from segmentation.latent_truth import TruthConfig, check_truth, truth_encoder

PLACE_STARTS = ("random", "grid")


@dataclass(frozen=True)
class PlacedConfig(TruthConfig):
    """A global z with a place: the placed injection, the placed prior or both (the other
    part the paper's text's), with or without the truth path."""

    injection: str = "placed"  # "placed", or the paper's "convs" or "bias" beside a placed prior
    prior: str = "pooled"  # "placed" or the paper's "pooled"
    place_channels: int = 8  # maps z is spread into, or the prior's maps per cell
    place_start: str = "random"  # how the injection's spreading map starts: PLACE_STARTS
    encoder_truth_gain: float = 0.0  # no truth path unless set

    @property
    def form(self) -> str:
        return "placed"


def with_placed_prior(config: LatentConfig) -> PlacedConfig:
    """A global z's config with the placed prior swapped in (a prior-fitting stage)."""
    return PlacedConfig(**{**dataclasses.asdict(config), "prior": "placed"})


def check_placed(config: PlacedConfig) -> None:
    """ValueError naming the first broken rule of the placed parts."""
    if config.injection not in ("placed", "convs", "bias") or config.prior not in (
            "placed", "pooled") or config.encoder != "graph":
        raise ValueError("the placed form is the placed injection (or convs, bias) and the "
                         "placed prior (or pooled) on the text's graph encoder")
    if "placed" not in (config.injection, config.prior):
        raise ValueError("the placed form places the injection, the prior or both")
    if config.place_channels < 1:
        raise ValueError(f"place_channels must be at least 1, got {config.place_channels}")
    if config.place_start not in PLACE_STARTS:
        raise ValueError(f"place_start must be random or grid, got {config.place_start!r}")
    check_truth(config)


def placed_parts(config: PlacedConfig) -> tuple[nn.Module, nn.Module, nn.Module]:
    """(prior, encoder, injection) of the placed form, made in that order."""
    c, levels = config.fpn_channels, config.body_layers + 1
    prior = (PlacedPrior(c, config) if config.prior == "placed"
             else LatentPrior(c, levels, config))
    encoder = truth_encoder(c, config)
    injection = {"placed": PlacedInjection, "convs": ConvInjection,
                 "bias": BiasInjection}[config.injection]
    return prior, encoder, injection(c, config)


class PlacedPrior(nn.Module):
    """An ablation: p(z|x) from the maps kept cell by cell. The paper's prior averages its
    maps over the image, so it can tell how much of a tote is in doubt but not where; where
    the decoder reads z by place (the placed injection's cells), a draw from it marks its
    seams in cells picked without looking. Here the stride-16 level's conv features are
    squeezed to `place_channels` per pixel, pooled to GRID_STRIDE cells and the MLP reads
    every cell's own values, numbered row by row on the batch's canvas as `grid_truth`
    numbers them."""

    def __init__(self, channels: int, config: PlacedConfig) -> None:
        super().__init__()
        self.grid = grid_shape(config.image_size)
        self.conv = prior_convs(channels, config.place_channels, 1, config.groups)
        self.mlp = nn.Sequential(
            nn.Linear(config.place_channels * math.prod(self.grid), config.prior_width),
            nn.ReLU(), gaussian_head(config.prior_width, config.latent_dim, 0.0,
                                      spread_means=False))

    def forward(self, features: OrderedDict[str, Tensor]) -> tuple[Tensor, Tensor]:
        cells = F.avg_pool2d(self.conv(features[SPATIAL_LEVEL]), GRID_STRIDE // SPATIAL_STRIDE)
        if tuple(cells.shape[-2:]) not in (self.grid, self.grid[::-1]):
            raise ValueError(f"a placed prior reads a grid of {self.grid} cells; this batch's "
                             f"canvas gives {tuple(cells.shape[-2:])}")
        return split_gaussian(self.mlp(cells.flatten(1)))


class PlacedInjection(ConvInjection):
    """An ablation: the paper's injection, plus a place for its global z. A tiled z tells
    every pixel the same code and nothing tells a pixel which part of the code is about it;
    the grid truth path's code, one dimension per 32 px cell, went unread through it
    (experiments/results/README.md, "Every seam's answer in one global code"). Here a
    learned linear map also spreads z over `place_channels` maps of GRID_STRIDE cells,
    resized to each level and read by the first conv beside the tiled z: z stays one
    global code, and a cell can take its own share of it."""

    @staticmethod
    def first_inputs(channels: int, config: PlacedConfig) -> int:
        """The level's maps, the placed maps, then the tiled z."""
        return channels + config.place_channels + config.latent_dim

    def __init__(self, channels: int, config: PlacedConfig) -> None:
        super().__init__(channels, config)
        self.grid = grid_shape(config.image_size)
        cells = math.prod(self.grid)
        self.place = nn.Linear(config.latent_dim, config.place_channels * cells)
        with torch.no_grad():
            self.place.bias.zero_()
            if config.place_start == "random":
                nn.init.normal_(self.place.weight, std=config.latent_dim ** -0.5)
            else:  # "grid"
                if cells > config.latent_dim:
                    raise ValueError(f"a grid place start needs latent_dim >= {cells} "
                                     "(its cells)")
                self.place.weight.zero_()
                self.place.weight[:cells].fill_diagonal_(1.0)

    def code_part(self, z: Tensor, shape: tuple[int, int]) -> Tensor:
        return self.tiled_part(z, shape) + self.placed_part(z, shape)

    def placed_part(self, z: Tensor, shape: tuple[int, int]) -> Tensor:
        """The first conv's part from the placed maps, (k, width, h, w)."""
        if z.dim() != 2:
            raise ValueError("the placed injection spreads a global z (k, d); got a map")
        placed = self.place(z).view(len(z), -1, *oriented(self.grid, shape))
        weight = self.first.weight[:, self.channels:self.channels + placed.shape[1]]
        return resized_conv(placed, weight, shape)

