"""A fully convolutional grasp-quality network: colour and height in, for every placement
(a pixel of the coarse grid, one of the planner's yaws) and every cup, the logit that the
cup opens on the bag the planner would choose there (`grasp_labels.cup_labels`).

Yaws are output channels, as FC-GQ-CNN's angles are: one forward pass scores every
placement. The encoder halves the image three times and widens its reach with dilated
convolutions, so a placement's output sees the 12 x 12 cm cup plate, the bags around it and
their heights (265 pixels of receptive field, 66 cm at 2.5 mm: the whole tote); one skip
at the coarse grid's own resolution keeps the seams sharp.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

HEIGHT_SCALE = 0.3  # metres: the tote's depth, so the height channel lies in about [0, 1]


def block(c_in: int, c_out: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=stride, padding=dilation, dilation=dilation,
                  bias=False),
        nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))


class GraspQualityNet(nn.Module):
    """(B, 4, H, W) image -> (B, yaws, cups, ceil(H / 2), ceil(W / 2)) logits."""

    def __init__(self, yaws: int = 12, cups: int = 9, width: int = 32) -> None:
        super().__init__()
        self.yaws, self.cups, self.width = yaws, cups, width
        self.stem = nn.Sequential(block(4, width // 2), block(width // 2, width, stride=2))
        self.down = nn.Sequential(block(width, 2 * width, stride=2),
                                  block(2 * width, 2 * width, stride=2))
        self.context = nn.Sequential(*(block(2 * width, 2 * width, dilation=d)
                                       for d in (1, 2, 4, 8)))
        self.up = nn.Sequential(block(2 * width + width, width), block(width, width))
        self.head = nn.Conv2d(width, yaws * cups, 1)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        fine = self.stem(image)
        coarse = self.context(self.down(fine))
        coarse = nn.functional.interpolate(coarse, size=fine.shape[-2:], mode="bilinear",
                                           align_corners=False)
        logits = self.head(self.up(torch.cat([fine, coarse], dim=1)))
        return logits.view(image.shape[0], self.yaws, self.cups, *logits.shape[-2:])


def image_tensor(color: np.ndarray, height: np.ndarray) -> torch.Tensor:
    """(rows, cols, 3) uint8 colour and (rows, cols) metres -> (4, rows, cols) float."""
    rgb = torch.from_numpy(np.ascontiguousarray(color)).permute(2, 0, 1).float() / 255.0
    depth = torch.from_numpy(np.ascontiguousarray(height, np.float32))[None] / HEIGHT_SCALE
    return torch.cat([rgb, depth], dim=0)
