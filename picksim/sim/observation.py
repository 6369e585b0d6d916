"""The top-down observation that every segmenter and planner sees."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from picksim.sim.bullet import BulletSim
from picksim.sim.camera import (
    Camera,
    CameraImage,
    back_project,
    body_of_segmentation,
    camera_rig,
    render,
)
from picksim.sim.fusion import TopDownGrid, fuse, heightmap

if TYPE_CHECKING:
    from picksim.config import SceneConfig
    from picksim.sim.scene import Scene

# Points this close to a wall's inner face are dropped: a camera sees the faces edge-on, and
# their points, at any height up to the rim, would otherwise fill the grid's outer ring.
# The cell knows where its tote is, so this crop uses geometry only, not ground truth.
WALL_BAND = 0.004  # metres


@dataclass(frozen=True)
class Observation:
    """Fused colour and height over the tote interior, with ground-truth instances."""

    color: np.ndarray  # (rows, cols, 3) uint8
    height: np.ndarray  # (rows, cols) float32, metres above the tote floor
    instances: np.ndarray  # (rows, cols) int32: 0 tote, k > 0 the bag with instance id k
    observed: np.ndarray  # (rows, cols) bool: a camera saw the cell (else filled from a neighbour)
    cameras: tuple[CameraImage, ...]
    grid: TopDownGrid


def away_from_walls(points: np.ndarray, grid: TopDownGrid, band: float) -> np.ndarray:
    """Which points (N, 3) lie more than `band` inside the grid's outer edges."""
    x_max = grid.x_min + grid.cols * grid.pixel_size
    y_min = grid.y_max - grid.rows * grid.pixel_size
    return ((points[:, 0] > grid.x_min + band) & (points[:, 0] < x_max - band)
            & (points[:, 1] > y_min + band) & (points[:, 1] < grid.y_max - band))


def observe(sim: BulletSim, cameras: Sequence[Camera], grid: TopDownGrid,
            instance_of_body: dict[int, int], rng: np.random.Generator) -> Observation:
    """Render every camera, back-project, and fuse into the top-down grid."""
    lut = np.zeros(max(instance_of_body, default=0) + 2, dtype=np.int64)
    for body, instance in instance_of_body.items():
        lut[body] = instance
    images, maps = [], []
    for camera in cameras:
        image = render(sim, camera, rng)
        bodies = body_of_segmentation(image.segmentation)
        labels = np.where((bodies >= 0) & (bodies < len(lut)),
                          lut[np.clip(bodies, 0, len(lut) - 1)], 0)
        points = back_project(image.depth.astype(np.float64), camera).reshape(-1, 3)
        keep = away_from_walls(points, grid, WALL_BAND)
        maps.append(heightmap(points[keep], image.color.reshape(-1, 3)[keep].astype(np.float64),
                              labels.reshape(-1)[keep], grid))
        images.append(image)
    view = fuse(maps)
    return Observation(color=np.clip(np.rint(view.color), 0, 255).astype(np.uint8),
                       height=np.clip(view.height, 0.0, None).astype(np.float32),
                       instances=np.maximum(view.labels, 0).astype(np.int32),
                       observed=view.observed, cameras=tuple(images), grid=grid)


@dataclass(frozen=True)
class Viewer:
    """What observes a tote: the two overhead cameras and the top-down grid they are fused
    into (the data set and the pick cell both look through one)."""

    cameras: tuple[Camera, ...]
    grid: TopDownGrid

    @classmethod
    def from_config(cls, config: SceneConfig) -> Viewer:
        return cls(tuple(camera_rig(config)), TopDownGrid.from_config(config))

    def observe(self, scene: Scene, rng: np.random.Generator) -> Observation:
        """Render the scene's simulation from both cameras and fuse, `rng` drawing noise."""
        return observe(scene.sim, self.cameras, self.grid, scene.instance_of_body, rng)
