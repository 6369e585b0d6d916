"""The top-down grid over the tote interior and the fusion of camera points into it.

Pure numpy. Pixel (row, col) of the observation covers a square of `pixel_size` metres;
column 0 is at the tote's -x wall and row 0 at its +y wall, so the image reads as the
tote seen from above with x to the right and y up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from picksim.config import SceneConfig


@dataclass(frozen=True)
class TopDownGrid:
    """The fixed pixel <-> tote-metre map of every observation."""

    x_min: float
    y_max: float
    pixel_size: float
    rows: int
    cols: int

    @classmethod
    def from_config(cls, config: SceneConfig) -> TopDownGrid:
        rows, cols = config.grid_shape
        return cls(x_min=-config.tote_length / 2, y_max=config.tote_width / 2,
                   pixel_size=config.pixel_size, rows=rows, cols=cols)

    def pixel_to_tote(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tote-frame (x, y) in metres of pixel centres; rows and cols may be fractional."""
        x = self.x_min + (np.asarray(cols, dtype=np.float64) + 0.5) * self.pixel_size
        y = self.y_max - (np.asarray(rows, dtype=np.float64) + 0.5) * self.pixel_size
        return x, y

    def tote_to_pixel(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Integer (row, col) of the pixels holding tote-frame points (may fall off the grid)."""
        cols = np.floor((np.asarray(x, dtype=np.float64) - self.x_min) / self.pixel_size)
        rows = np.floor((self.y_max - np.asarray(y, dtype=np.float64)) / self.pixel_size)
        return rows.astype(np.int64), cols.astype(np.int64)


@dataclass(frozen=True)
class Heightmap:
    """One camera's points binned on the grid: the top-most point of each cell wins."""

    height: np.ndarray  # (rows, cols) float64, -inf where no point fell
    color: np.ndarray  # (rows, cols, 3) float64
    labels: np.ndarray  # (rows, cols) int64, -1 where no point fell

    @property
    def valid(self) -> np.ndarray:
        return np.isfinite(self.height)


def heightmap(points: np.ndarray, colors: np.ndarray, labels: np.ndarray,
              grid: TopDownGrid) -> Heightmap:
    """Bin tote-frame points (N, 3) with colours (N, 3) and labels (N,) into the grid."""
    rows, cols = grid.tote_to_pixel(points[:, 0], points[:, 1])
    inside = (rows >= 0) & (rows < grid.rows) & (cols >= 0) & (cols < grid.cols)
    rows, cols, z = rows[inside], cols[inside], points[inside, 2]
    order = np.argsort(z, kind="stable")  # ascending: the highest point is written last
    rows, cols, z = rows[order], cols[order], z[order]
    height = np.full((grid.rows, grid.cols), -np.inf)
    color = np.zeros((grid.rows, grid.cols, 3))
    label = np.full((grid.rows, grid.cols), -1, dtype=np.int64)
    height[rows, cols] = z
    color[rows, cols] = colors[inside][order]
    label[rows, cols] = labels[inside][order]
    return Heightmap(height=height, color=color, labels=label)


@dataclass(frozen=True)
class FusedView:
    """Several cameras' heightmaps in one: max height, mean colour, label of the top point."""

    height: np.ndarray  # (rows, cols) float64
    color: np.ndarray  # (rows, cols, 3) float64
    labels: np.ndarray  # (rows, cols) int64
    observed: np.ndarray  # (rows, cols) bool: False where no camera saw the cell (filled)


def fuse(maps: list[Heightmap]) -> FusedView:
    """Fuse heightmaps; cells no camera saw take the values of the nearest cell one did."""
    heights = np.stack([m.height for m in maps])
    valid = np.stack([m.valid for m in maps])
    top = np.argmax(heights, axis=0)
    height = np.take_along_axis(heights, top[None], axis=0)[0]
    labels = np.take_along_axis(np.stack([m.labels for m in maps]), top[None], axis=0)[0]
    weights = valid[..., None].astype(np.float64)
    color_sum = (np.stack([m.color for m in maps]) * weights).sum(axis=0)
    count = weights.sum(axis=0)
    color = np.divide(color_sum, count, out=np.zeros_like(color_sum), where=count > 0)
    observed = valid.any(axis=0)
    if not observed.any():
        raise ValueError("no camera point fell on the grid")
    if not observed.all():
        _, (near_r, near_c) = ndimage.distance_transform_edt(~observed, return_indices=True)
        height, color = height[near_r, near_c], color[near_r, near_c]
        labels = labels[near_r, near_c]
    return FusedView(height=height, color=color, labels=labels, observed=observed)
