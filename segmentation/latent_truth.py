"""The truth path, an extension (not the paper's): the posterior mean also starts from a
statistic of the ground truth, where two bags meet, so that a decoder has a code that
answers a tote's seal-or-gap question to learn from (the learned encoder alone never
passed it on). `TruthConfig` holds the path's two fields, `TruthPathEncoder` is the
paper's encoder plus that path (its weights `encoder.truth.*`), `truth_parts` builds the
model. The placed and spatial extensions carry the same fields (a gain of 0: no path)."""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from segmentation.latent import (
    BiasInjection,
    ConvInjection,
    LatentConfig,
    LatentEncoder,
    LatentPrior,
)
from segmentation.latent_cells import GRID_STRIDE, SPATIAL_LEVEL, SPATIAL_STRIDE, grid_cells

TOUCH_PX = 3  # pixels within which two instances count as meeting (the film gap is ~2 px)
TRUTH_STATISTICS = ("meeting", "area", "grid")


@dataclass(frozen=True)
class TruthConfig(LatentConfig):
    """The paper's model with the truth path in its encoder (the form "truth", where the
    gain must be > 0); the base of the placed and spatial configs, where 0 means no path."""

    encoder_truth_gain: float = 3.0  # the path's start: gain x the statistic in z's dim 0
    encoder_truth_statistic: str = "meeting"  # one of TRUTH_STATISTICS

    @property
    def form(self) -> str:
        return "truth"


def check_truth(config: TruthConfig) -> None:
    """The truth path's fields; ValueError names the first bad one."""
    if config.encoder_truth_statistic not in TRUTH_STATISTICS:
        raise ValueError(f"encoder_truth_statistic must be one of {', '.join(TRUTH_STATISTICS)}"
                         f", got {config.encoder_truth_statistic!r}")
    if config.encoder_truth_gain < 0:
        raise ValueError(f"encoder_truth_gain must be >= 0, got {config.encoder_truth_gain}")
    if type(config) is TruthConfig:
        if config.encoder_truth_gain == 0:
            raise ValueError("the truth form needs encoder_truth_gain > 0 (at 0 it is the "
                             "paper's model)")
        if config.injection not in ("convs", "bias") or config.prior != "pooled" \
                or config.encoder != "graph":
            raise ValueError("the truth path goes on the text's encoder and prior, with the "
                             "convs or bias injection")


def truth_encoder(channels: int, config: TruthConfig) -> LatentEncoder:
    """The paper's encoder with the path, or without one where the gain is 0."""
    if config.encoder_truth_gain > 0:
        return TruthPathEncoder(channels, config)
    return LatentEncoder(channels, config)


def truth_parts(config: TruthConfig) -> tuple[nn.Module, nn.Module, nn.Module]:
    """(prior, encoder, injection) of the truth form, made in that order."""
    c, levels = config.fpn_channels, config.body_layers + 1
    injection = {"convs": ConvInjection, "bias": BiasInjection}[config.injection]
    return LatentPrior(c, levels, config), truth_encoder(c, config), injection(c, config)

def truth_path(path: nn.Linear | nn.Conv2d, gain: float) -> nn.Linear | nn.Conv2d | None:
    """`path` started as gain x (input 1: the share on a meeting line, or the global area
    statistic) in dimension 0 and nothing elsewhere; None where the gain is 0 (no path, as
    checkpoints made before)."""
    if gain <= 0:
        return None
    with torch.no_grad():
        path.weight.zero_()
        path.bias.zero_()
        path.weight.view(path.weight.shape[0], -1)[0, 1] = gain
    return path


def _grid_path(cells: int, latent_dim: int, gain: float) -> nn.Linear | None:
    """A linear map from `grid_truth`'s cells to the code, started as gain x cell k in
    dimension k (the rest 0); None where the gain is 0."""
    if gain <= 0:
        return None
    if cells > latent_dim:
        raise ValueError(f"a grid truth path needs latent_dim >= {cells} (its cells)")
    path = nn.Linear(cells, latent_dim)
    with torch.no_grad():
        path.weight.zero_()
        path.bias.zero_()
        path.weight[:cells].fill_diagonal_(gain)
    return path


def grid_truth(features: OrderedDict[str, Tensor], targets: list[dict[str, Tensor]]) -> Tensor:
    """(B, cells): each image's meeting share (`cell_truth`) pooled further to GRID_STRIDE
    px cells of the padded canvas, row by row, times GRID_STRIDE / SPATIAL_STRIDE (a line
    of one width covers a share of a cell inverse to its side: so a cell on a meeting line
    gets what a stride-16 cell of `cell_truth` on the same line gets)."""
    meeting = cell_truth(features[SPATIAL_LEVEL], targets)[:, 1:]
    cells = F.avg_pool2d(meeting, GRID_STRIDE // SPATIAL_STRIDE).flatten(1)
    return cells * (GRID_STRIDE / SPATIAL_STRIDE)


# The geometric mean of the two kinds' mean instance shares of the image on data/a23t's val
# totes (0.0704 for singles, 0.1262 for two-packs: 2705 and 4845 of 240 x 160 px): the
# area statistic's zero.
AREA_MIDPOINT_SHARE = 0.0943


def image_truth(targets: list[dict[str, Tensor]], statistic: str = "meeting") -> Tensor:
    """(B, 2): each image's share under a bag, then `statistic`. "meeting": the share of
    that cover on a meeting line (`meeting_map`), lower where packs join what would
    otherwise be two bags. "area": tanh(2 log2(mean instance share / AREA_MIDPOINT_SHARE)),
    about -0.7 for a tote of singles and +0.7 for a two-pack tote (a pack is two bags'
    area); 0 for an empty tote."""
    rows = []
    for t in targets:
        masks = t["masks"]
        size = masks.shape[-2:].numel()
        if statistic == "meeting":
            cover, meeting = meeting_map(masks, tuple(masks.shape[-2:])).flatten(1).sum(1)
            second = meeting / cover.clamp(min=1.0)
        elif len(masks):  # the area needs no meeting map (its dilation, every step)
            cover = masks.float().amax(dim=0).sum()
            share = masks.flatten(1).sum(1).float().mean() / size
            second = torch.tanh(2.0 * torch.log2(share / AREA_MIDPOINT_SHARE))
        else:
            cover = second = masks.new_zeros((), dtype=torch.float32)
        rows.append(torch.stack([cover / size, second]))
    return torch.stack(rows)


def meeting_map(masks: Tensor, size: tuple[int, int]) -> Tensor:
    """(N, H, W) instance masks -> (2, rows, cols) maps on a zero-padded canvas of `size`:
    bag cover, and where two different instances lie within TOUCH_PX of each other. The
    seal inside a joined pack is one instance on both sides, so it is not a meeting: this
    is what tells the encoder which seams are gaps."""
    rows, cols = size
    canvas = masks.new_zeros((2, rows, cols), dtype=torch.float32)
    if len(masks):
        m = masks.float()[:, None]
        grown = F.max_pool2d(m, 2 * TOUCH_PX + 1, stride=1, padding=TOUCH_PX)[:, 0]
        h, w = masks.shape[-2:]
        canvas[0, :h, :w] = m[:, 0].amax(dim=0)
        canvas[1, :h, :w] = (grown.sum(dim=0) >= 2).float()
    return canvas


def cell_truth(level: Tensor, targets: list[dict[str, Tensor]]) -> Tensor:
    """(B, 2, rows, cols): each image's `meeting_map` pooled to the cells of `level`, the
    share of each cell under a bag and on a meeting line."""
    padded = (level.shape[-2] * SPATIAL_STRIDE, level.shape[-1] * SPATIAL_STRIDE)
    truth = torch.stack([meeting_map(t["masks"], padded) for t in targets])
    return F.avg_pool2d(truth, SPATIAL_STRIDE)



class TruthPathEncoder(LatentEncoder):
    """q(z|x, y) of the paper plus the truth path: its mean moved by a linear map of the
    image's truth statistic (`encoder_truth_statistic`: the meeting share, the mean area,
    or the meeting map on a grid of cells, one dimension each)."""

    def __init__(self, channels: int, config: TruthConfig) -> None:
        super().__init__(channels, config)
        self.truth_statistic = config.encoder_truth_statistic
        if self.truth_statistic == "grid":
            self.truth = _grid_path(grid_cells(config.image_size), config.latent_dim,
                                    config.encoder_truth_gain)
        else:
            self.truth = truth_path(nn.Linear(2, config.latent_dim),
                                     config.encoder_truth_gain)

    def forward(self, features: OrderedDict[str, Tensor], targets: list[dict[str, Tensor]],
                image_sizes: list[tuple[int, int]]) -> tuple[Tensor, Tensor]:
        mu, logvar = super().forward(features, targets, image_sizes)
        truth = (grid_truth(features, targets) if self.truth_statistic == "grid"
                 else image_truth(targets, self.truth_statistic))
        return mu + self.truth(truth), logvar
