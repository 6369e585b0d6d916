"""Pictures of scenes, for people: camera views, fused channels, ground-truth instances."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.colors import hsv_to_rgb
from matplotlib.figure import Figure
from scipy import ndimage

from picksim.sim.observation import Observation


def instance_colors(n: int, seed: int = 0) -> np.ndarray:
    """Distinct, reproducible RGB colours (uint8) for instance ids 1..n; row 0 is black."""
    rng = np.random.default_rng(seed)
    hues = (np.arange(n) * 0.618034 + rng.uniform()) % 1.0
    hsv = np.stack([hues, np.full(n, 0.75), np.full(n, 0.95)], axis=1)
    rgb = hsv_to_rgb(hsv)
    return np.concatenate([np.zeros((1, 3)), rgb]).__mul__(255).astype(np.uint8)


def overlay_instances(color: np.ndarray, instances: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    """Colour image with every instance tinted and its outline drawn in white."""
    palette = instance_colors(int(instances.max()))
    tint = palette[instances].astype(np.float64)
    out = color.astype(np.float64)
    fg = instances > 0
    out[fg] = (1 - alpha) * out[fg] + alpha * tint[fg]
    edges = ndimage.morphological_gradient(instances, size=3) > 0
    out[edges] = 255.0
    return out.astype(np.uint8)


def draw_footprint(image: np.ndarray, grid, grasp, cups, scale: int) -> None:
    """Draw the 3 x 3 footprint on an image `scale` times the grid: green a sealed cup,
    orange an open cup that did not seal, grey a closed one. `cups` are CupResult-like
    dicts or objects with `open` and `sealed`."""
    import cv2

    from picksim.robot.gripper import CUP_RADIUS, cup_offsets

    centres = np.array([grasp.x, grasp.y]) + cup_offsets(grasp.yaw)
    radius = max(1, round(CUP_RADIUS / grid.pixel_size * scale))
    for cup, (cx, cy) in zip(cups, centres, strict=True):
        is_open = cup["open"] if isinstance(cup, dict) else cup.open
        sealed = cup["sealed"] if isinstance(cup, dict) else cup.sealed
        col = (cx - grid.x_min) / grid.pixel_size * scale
        row = (grid.y_max - cy) / grid.pixel_size * scale
        color = (40, 220, 60) if sealed else (255, 150, 0) if is_open else (150, 150, 150)
        cv2.circle(image, (round(col), round(row)), radius, color, 2)


def scene_title(seed: int, facts: dict) -> str:
    """What a scene holds, in the protocol's words: an item is what the robot lifts, a
    joined pack is one item of two bags (`bags_min`/`bags_max` count bags)."""
    items, packs = facts["bags"], facts.get("packs", 0)
    if not packs:
        return f"scene seed {seed}: {items} items, each a single bag"
    return (f"scene seed {seed}: {items} items ({items - packs} single bags and {packs} "
            f"joined packs of two: {items + packs} bags)")


def scene_figure(observation: Observation, title: str, path: str | Path) -> None:
    """Both camera views, fused colour, fused height and the ground truth, in one PNG."""
    fig = Figure(figsize=(13.5, 6.6), layout="constrained")  # no pyplot: no backend switched
    axes = fig.subplots(2, 3)
    panels = [
        (observation.cameras[0].color, "camera 1 (colour)", None),
        (observation.cameras[1].color, "camera 2 (colour)", None),
        (observation.color, "fused colour, 2.5 mm/px", None),
        (observation.height * 1000.0, "fused height above floor (mm)", "viridis"),
        (overlay_instances(observation.color, observation.instances),
         f"ground truth: {len(np.unique(observation.instances)) - 1} visible items", None),
        (observation.cameras[0].depth, "camera 1 depth (m)", "magma_r"),
    ]
    for ax, (image, label, cmap) in zip(axes.flat, panels, strict=True):
        shown = ax.imshow(image, cmap=cmap)
        if cmap is not None:
            fig.colorbar(shown, ax=ax, shrink=0.8)
        ax.set_title(label, fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(title, fontsize=11)
    fig.savefig(path, dpi=90)
