"""The suction tool as data, and the grasp sent to it.

Nine cups on a 3 x 3 grid under a square plate, each with its own valve (docs/ROBOT.md, "The
robot"). The arm, the planner, picking, the env, the
harness, diagnosis and the figures read the tool from here; the data-set evaluation gets
the cup's radius in pixels from `cup_radius_px`, passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CUP_GRID = 3  # cups per side of the square grid
CUPS = CUP_GRID * CUP_GRID
CUP_PITCH = 0.040  # metres between neighbouring cups
CUP_RADIUS = 0.012  # metres: the lip's radius; the seal rays lie on this circle
BELLOWS_COMPLIANCE = 0.008  # metres a cup's bellows can compress
TOOL_HALF_WIDTH = 0.06  # metres: half the side of the square cup plate (2 pitches + 4 cm)


def cup_offsets(yaw: float) -> np.ndarray:
    """(9, 2) xy offsets of the cups from the tool centre for a tool turned by `yaw`.

    Cup k = 3 i + j sits at ((i - 1), (j - 1)) pitches along the tool's x and y axes.
    """
    i, j = np.divmod(np.arange(CUPS), CUP_GRID)
    middle = (CUP_GRID - 1) / 2
    local = np.stack([(i - middle) * CUP_PITCH, (j - middle) * CUP_PITCH], axis=1)
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, s], [-s, c]])


def cup_radius_px(pixel_size: float) -> float:
    """The cup's radius in pixels of a top-down view (the circle double-pick rate's circle)."""
    return CUP_RADIUS / pixel_size


@dataclass(frozen=True)
class Grasp:
    """A top-down suction grasp in the tote frame."""

    x: float
    y: float
    yaw: float
    cups: tuple[bool, ...]  # the 9 valves, cup k = 3 i + j (see cup_offsets)
    mask: int = -1  # index of the predicted mask it was planned on
    height: float = 0.0  # median observed height of that mask (metres)

    @property
    def open_cups(self) -> int:
        return sum(self.cups)
