"""A control, not the paper's model: the reference's 1 x 1 injection with two coordinate
channels beside the tiled z (CoordConv, Liu et al. 2018), so that the layers after it can
tell places apart and one global code can address them through them.

A 1 x 1 conv over [features, z, x, y] is the conv of the features plus a shift from z plus
a ramp over the map from the coordinates: each output channel gains a x + b y, the same for
every image. What z does then depends on place only through the nonlinear layers after the
injection (the RPN's and heads' convolutions), which see z's shift beside the ramp. The
coordinate weights start small as z's do (`injection_init_std`): the features pass as
they are at the start. `CoordsConfig` names the form, `coords_parts` builds the model.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from segmentation.latent import LatentConfig, LatentEncoder, LatentPrior

COORDS = 2  # x and y, each in [-1, 1] across a feature map


@dataclass(frozen=True)
class CoordsConfig(LatentConfig):
    """The text's prior and encoder with the coordinate injection."""

    injection: str = "bias-coords"

    @property
    def form(self) -> str:
        return "coords"


def check_coords(config: CoordsConfig) -> None:
    if (config.injection, config.prior, config.encoder) != ("bias-coords", "pooled", "graph"):
        raise ValueError("the coords control is the bias-coords injection on the text's "
                         "pooled prior and graph encoder")


def coords_parts(config: CoordsConfig) -> tuple[nn.Module, nn.Module, nn.Module]:
    """(prior, encoder, injection) of the coords control, made in that order."""
    c, levels = config.fpn_channels, config.body_layers + 1
    return (LatentPrior(c, levels, config), LatentEncoder(c, config),
            CoordInjection(c, config))


def coordinate_maps(h: int, w: int, like: Tensor) -> Tensor:
    """(2, h, w): x across the columns, y down the rows, each from -1 to 1."""
    ys = torch.linspace(-1.0, 1.0, h, dtype=like.dtype, device=like.device)
    xs = torch.linspace(-1.0, 1.0, w, dtype=like.dtype, device=like.device)
    grid_y, grid_x = torch.meshgrid(ys, xs, indexing="ij")
    return torch.stack([grid_x, grid_y])


class CoordInjection(nn.Module):
    """A 1 x 1 conv over [features, tiled z, x, y] replacing the features, started as the
    identity on the features."""

    def __init__(self, channels: int, config: LatentConfig) -> None:
        super().__init__()
        self.z_dim = config.latent_dim
        self.conv = nn.Conv2d(channels + config.latent_dim + COORDS, channels, 1)
        with torch.no_grad():
            self.conv.weight.zero_()
            self.conv.weight[:, :channels, 0, 0] = torch.eye(channels)
            nn.init.normal_(self.conv.weight[:, channels:], std=config.injection_init_std)
            self.conv.bias.zero_()

    def zero_z(self) -> None:
        with torch.no_grad():
            c = self.conv.out_channels
            self.conv.weight[:, c:c + self.z_dim] = 0

    def forward(self, features: OrderedDict[str, Tensor], z: Tensor) -> OrderedDict[str, Tensor]:
        """(B, d) latents on (B or 1, C, h, w) maps: the features' conv, z's shift and the
        coordinates' ramp, with z never tiled."""
        weight = self.conv.weight[:, :, 0, 0]
        c = self.conv.out_channels
        shift = (z @ weight[:, c:c + self.z_dim].T + self.conv.bias)[:, :, None, None]
        out = OrderedDict()
        for name, f in features.items():
            coords = coordinate_maps(f.shape[-2], f.shape[-1], f)
            ramp = torch.einsum("ok,khw->ohw", weight[:, c + self.z_dim:], coords)
            out[name] = F.conv2d(f, self.conv.weight[:, :c]) + shift + ramp
        return out
