"""Procedural looks of polybagged apparel: a product's print, seen through plastic.

A product (SKU) fixes the garment colour, the print and the label; each bag then adds
what differs per bag: the lighter transparent rim and its fold lines. The rim and fold
contrasts are the scene's ambiguity knobs: a fold drawn like a rim is what makes one
bag look like two.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from picksim.sim.polybag import FOLD_HALF_WIDTH, BagShape, distance_inside

TEXTURE_SIZE = 128  # texels along each side: <= 2.8 mm a texel, finer than a camera pixel
RIM_COLOR = np.array([235.0, 238.0, 240.0])  # the clear welded plastic over the tote's grey
PLASTIC_HAZE = 0.12  # share of whitish sheen the bag's film adds over the garment

# Garment colours common in apparel fulfilment (RGB).
APPAREL_COLORS = np.array([
    [30, 35, 60], [20, 20, 22], [110, 112, 118], [200, 200, 196], [150, 30, 40],
    [70, 85, 50], [190, 170, 140], [210, 140, 160], [120, 160, 200], [60, 100, 150],
    [220, 190, 60], [90, 60, 40], [40, 110, 100], [230, 230, 225], [170, 80, 40],
], dtype=np.float64)

PRINTS = ("plain", "stripes", "checks", "dots", "heather")


@dataclass(frozen=True)
class Product:
    """What all bags of one SKU share: their size and their look."""

    length: float
    width: float
    thickness: float
    mass: float
    color: tuple[float, float, float]
    accent: tuple[float, float, float]
    print_kind: str
    print_period: float  # texels
    label: tuple[float, float, float, float] | None  # u0, v0, u1, v1 on the texture
    seed: int  # drives the product's print noise


def sample_product(rng: np.random.Generator, size: tuple[float, float, float, float],
                   label_probability: float) -> Product:
    """A random SKU of the given (length, width, thickness, mass)."""
    color, accent = APPAREL_COLORS[rng.choice(len(APPAREL_COLORS), size=2, replace=False)]
    label = None
    if rng.random() < label_probability:
        u0, v0 = rng.uniform(0.15, 0.6), rng.uniform(0.15, 0.6)
        label = (float(u0), float(v0), float(u0 + rng.uniform(0.15, 0.25)),
                 float(v0 + rng.uniform(0.12, 0.2)))
    length, width, thickness, mass = size
    return Product(length=length, width=width, thickness=thickness, mass=mass,
                   color=tuple(float(c) for c in color), accent=tuple(float(c) for c in accent),
                   print_kind=str(rng.choice(PRINTS)), print_period=float(rng.uniform(5, 20)),
                   label=label, seed=int(rng.integers(2**31)))


def product_texture(product: Product) -> np.ndarray:
    """The garment as seen through the film, float RGB (H, W, 3), before rim and folds."""
    n = TEXTURE_SIZE
    rng = np.random.default_rng(product.seed)
    v, u = np.mgrid[0:n, 0:n].astype(np.float64)
    base, accent = np.array(product.color), np.array(product.accent)
    period = product.print_period
    if product.print_kind == "stripes":
        pattern = (np.sin(2 * np.pi * u / period) > 0.3).astype(float)
    elif product.print_kind == "checks":
        pattern = 0.5 * ((np.sin(2 * np.pi * u / period) > 0)
                         ^ (np.sin(2 * np.pi * v / period) > 0))
    elif product.print_kind == "dots":
        pattern = ((np.hypot((u % period) - period / 2, (v % period) - period / 2) < period / 5)
                   .astype(float))
    elif product.print_kind == "heather":
        pattern = cv2.GaussianBlur(rng.random((n, n)), (0, 0), 1.5) * 0.8
    else:
        pattern = np.zeros((n, n))
    image = base * (1 - pattern[..., None] * 0.7) + accent * (pattern[..., None] * 0.7)
    if product.label is not None:
        u0, v0, u1, v1 = (int(c * n) for c in product.label)
        image[v0:v1, u0:u1] = 245.0
        bars = rng.random(max(u1 - u0 - 4, 1)) < 0.5
        image[v0 + 2:v1 - 2, u0 + 2:u0 + 2 + bars.size][:, bars] = 25.0
    return image


def bag_texture(product_image: np.ndarray, shape: BagShape, rim_contrast: float,
                fold_contrast: float) -> np.ndarray:
    """Finish a bag's texture: plastic haze, the lighter rim, and its fold lines (uint8).

    Each compartment of a joined pack shows the product's print as a bag of its own does,
    so the texture holds one product image per compartment, side by side along x.
    """
    n = product_image.shape[0]
    compartments = shape.compartment_bounds
    v, u = np.mgrid[0:n, 0:n * len(compartments)].astype(np.float64)
    x = (u + 0.5) / u.shape[1] * shape.length - shape.length / 2
    y = (v + 0.5) / n * shape.width - shape.width / 2
    lo, hi = np.array(compartments).T
    k = np.clip(np.searchsorted(hi, x[0]), 0, len(compartments) - 1)  # compartment of a column
    columns = np.clip(((x[0] - lo[k]) / (hi[k] - lo[k]) * n).astype(int), 0, n - 1)
    image = product_image[:, columns] * (1 - PLASTIC_HAZE) + 255.0 * PLASTIC_HAZE
    edge = distance_inside(shape, x, y)
    rim = np.clip((shape.rim_width - edge) / 0.002 + 0.5, 0.0, 1.0)  # 2 mm soft edge
    fold = np.zeros_like(rim)
    for f in shape.folds:
        fold = np.maximum(fold, np.exp(-(((x - f) / (FOLD_HALF_WIDTH * 0.6)) ** 2)))
    light = np.maximum(rim * rim_contrast, fold * fold_contrast * max(rim_contrast, 0.35))
    image = image * (1 - light[..., None]) + RIM_COLOR * light[..., None]
    return np.clip(image, 0, 255).astype(np.uint8)
