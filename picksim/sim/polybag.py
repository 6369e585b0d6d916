"""Polybag geometry: a pillow-like slab with a flat sealed rim, wrinkles and fold creases.

A bag lies in its own frame: x along its length, y along its width, z up, centred. Its
top surface is a height field over the footprint and its bottom the mirror image, so a
bag (or one rigid segment of it) is a closed slab mesh built from one grid. Bags made of
several segments are cut across x at their fold lines, where the hinges sit. A joined
pack is several compartments along x, each shaped as a bag of its own, one segment each,
hinged at the film between them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from picksim.config import SceneConfig

GRID_SPACING = 0.015  # metres between interior grid lines: 1.5 cm keeps a bag near 1.7k triangles
# The pillow rises from rim to full thickness over EDGE_ROUNDING_PER_THICKNESS times the
# bag's thickness: a folded garment's edge is rounded with about its own half-thickness.
# (A fixed 5 cm ramp left little flat top: few cups of the 3 x 3 grid could seal.)
EDGE_ROUNDING_PER_THICKNESS = 1.0
FOLD_HALF_WIDTH = 0.008  # metres: half-width of a fold's crease and of its drawn line


@dataclass(frozen=True)
class BagShape:
    """The geometry of one bag, all lengths in metres."""

    length: float
    width: float
    thickness: float
    rim_width: float
    rim_thickness: float
    folds: tuple[float, ...]  # x positions of fold lines across the bag, in (-length/2, length/2)
    crease: float  # fold crease depth as a share of the puffy thickness
    segments: int  # 1: one rigid body; 2-3: hinged at the first folds
    wrinkles: tuple[tuple[float, float, float, float], ...]  # (amplitude, kx, ky, phase)
    # x ranges of a joined pack's compartments, each the outline of a bag with its own rim;
    # between two lies only the thin film that joins them, a hinge and no surface: a bag
    # camera sees the gap between them as it sees the gap between two flush bags.
    # (): one compartment, the whole bag.
    compartments: tuple[tuple[float, float], ...] = ()

    @property
    def compartment_bounds(self) -> tuple[tuple[float, float], ...]:
        """x ranges of the compartments, the whole bag when it has one."""
        return self.compartments or ((-self.length / 2, self.length / 2),)

    @property
    def segment_bounds(self) -> list[tuple[float, float]]:
        """x ranges of the rigid segments: a joined pack's compartments, hinged at the film
        between them; another bag cut at its first `segments - 1` folds."""
        if self.compartments:
            return list(self.compartments)
        cuts = sorted(self.folds[: self.segments - 1])
        edges = [-self.length / 2, *cuts, self.length / 2]
        return list(zip(edges[:-1], edges[1:], strict=True))


def distance_inside_x(shape: BagShape, x: np.ndarray) -> np.ndarray:
    """Distance along x from `x` to the nearest end of the compartment it lies in
    (negative on the weld between compartments): what a bag's edge is along its length."""
    return np.max([np.minimum(x - lo, hi - x) for lo, hi in shape.compartment_bounds], axis=0)


def distance_inside(shape: BagShape, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Distance from bag-frame points (x, y) to the nearest edge of their compartment
    (negative outside it): where the rim and the rounded edge lie."""
    return np.minimum(distance_inside_x(shape, x), shape.width / 2 - np.abs(y))


def sample_bag_shape(config: SceneConfig, rng: np.random.Generator, length: float,
                     width: float, thickness: float) -> BagShape:
    """Random folds, segmentation and wrinkles for a bag of a given size.

    Garments are folded in halves or thirds before bagging, so each bag gets one or two
    fold lines across its length; a segmented bag bends at them.
    """
    n_folds = int(rng.integers(1, 3))
    spacing = length / (n_folds + 1)
    folds = tuple(float(-length / 2 + spacing * (i + 1) + rng.uniform(-0.1, 0.1) * spacing)
                  for i in range(n_folds))
    segments = 1 + n_folds if rng.random() < config.segmented_share else 1
    wrinkles = tuple(
        (float(config.wrinkle_amplitude * rng.uniform(0.3, 1.0)),
         float(rng.uniform(30, 90) * rng.choice([-1, 1])), float(rng.uniform(30, 90)),
         float(rng.uniform(0, 2 * np.pi)))
        for _ in range(3)
    )
    return BagShape(length=length, width=width, thickness=thickness,
                    rim_width=config.rim_width, rim_thickness=config.rim_thickness,
                    folds=folds, crease=config.fold_crease, segments=segments,
                    wrinkles=wrinkles)


def half_thickness(shape: BagShape, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Height of the top surface above the bag's mid-plane at bag-frame points (x, y)."""
    rim_h = shape.rim_thickness / 2
    full_h = shape.thickness / 2
    puff = np.ones(np.broadcast(x, y).shape)
    lo, hi = shape.compartment_bounds[0]
    for edge, extent in ((distance_inside_x(shape, x), hi - lo), (shape.width / 2 - np.abs(y),
                                                                   shape.width)):
        inside = edge - shape.rim_width
        ramp = min(EDGE_ROUNDING_PER_THICKNESS * shape.thickness, extent / 2 - shape.rim_width)
        s = np.clip(inside / ramp, 0.0, 1.0)
        puff = puff * np.sqrt(1.0 - (1.0 - s) ** 2)  # a quarter circle: rounded pillow edge
    crease = np.ones_like(puff)
    for fold in shape.folds:
        crease = crease * (1.0 - shape.crease * np.exp(-(((x - fold) / FOLD_HALF_WIDTH) ** 2)))
    wrinkle = sum(a * np.sin(kx * x + ky * y + ph) for a, kx, ky, ph in shape.wrinkles)
    height = rim_h + ((full_h - rim_h) * crease + wrinkle) * puff
    return np.maximum(height, rim_h)


def _grid_lines(lo: float, hi: float, extra: tuple[float, ...] = ()) -> np.ndarray:
    """Grid coordinates over [lo, hi] with lines at the rim edges and at given positions."""
    n = max(2, int(np.ceil((hi - lo) / GRID_SPACING)))
    inner = np.concatenate([np.linspace(lo, hi, n + 1)[1:-1], np.asarray(extra, dtype=float)])
    inner = np.unique(np.round(inner[(inner > lo + 1e-6) & (inner < hi - 1e-6)], 6))
    return np.concatenate([[lo], inner, [hi]])  # the ends exactly: segments must abut


def segment_mesh(shape: BagShape, x_lo: float, x_hi: float) -> trimesh.Trimesh:
    """Closed slab mesh of the bag between x_lo and x_hi, in the bag frame.

    The mesh's `visual.uv` maps the whole bag's footprint onto [0, 1]^2, so that one
    texture spans all segments of a bag.
    """
    hl, hw = shape.length / 2, shape.width / 2
    fold_lines = tuple(f + d for f in shape.folds for d in (-FOLD_HALF_WIDTH, 0.0, FOLD_HALF_WIDTH))
    rim_lines = tuple(line for lo, hi in shape.compartment_bounds
                      for line in (lo, lo + shape.rim_width, hi - shape.rim_width, hi))
    xs = _grid_lines(x_lo, x_hi, (*rim_lines, *fold_lines))
    ys = _grid_lines(-hw, hw, (-hw + shape.rim_width, hw - shape.rim_width))
    gx, gy = np.meshgrid(xs, ys, indexing="ij")  # (nx, ny)
    h = half_thickness(shape, gx, gy)
    nx, ny = gx.shape
    top = np.stack([gx, gy, h], axis=-1).reshape(-1, 3)
    bottom = np.stack([gx, gy, -h], axis=-1).reshape(-1, 3)
    vertices = np.concatenate([top, bottom])
    offset = nx * ny

    def index(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        return i * ny + j

    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    a, b, c, d = index(i, j), index(i + 1, j), index(i + 1, j + 1), index(i, j + 1)
    top_faces = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)]).reshape(-1, 3)
    bottom_faces = top_faces[:, ::-1] + offset
    # Boundary ring, counter-clockwise seen from above.
    ring = ([index(k, 0) for k in range(nx)] + [index(nx - 1, k) for k in range(1, ny)]
            + [index(k, ny - 1) for k in range(nx - 2, -1, -1)]
            + [index(0, k) for k in range(ny - 2, 0, -1)])
    p = np.array(ring)
    q = np.roll(p, -1)
    side = np.concatenate([np.stack([p, p + offset, q + offset], -1),
                           np.stack([p, q + offset, q], -1)])
    faces = np.concatenate([top_faces, bottom_faces, side])
    uv = np.stack([(vertices[:, 0] + hl) / shape.length, (vertices[:, 1] + hw) / shape.width], -1)
    # Height-field normals, (-dh/dx, -dh/dy, 1), mirrored below: exact for the top and the
    # bottom, and far cheaper than averaging face normals (a tenth of a scene's build time).
    dh_dx, dh_dy = np.gradient(h, xs, ys)
    up = np.stack([-dh_dx, -dh_dy, np.ones_like(h)], axis=-1).reshape(-1, 3)
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    normals = np.concatenate([up, up * np.array([1.0, 1.0, -1.0])])
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, vertex_normals=normals, process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv))
    mesh.metadata["shape"] = shape
    mesh.metadata["rounding"] = shape.rim_width + EDGE_ROUNDING_PER_THICKNESS * shape.thickness
    return mesh


def collision_points(mesh: trimesh.Trimesh) -> np.ndarray:
    """Points whose convex hull is the segment's collision shape.

    Suction rays hit collision shapes, so the hull must follow the pillow's rounded edge:
    every visual vertex of the rim and the rounding is kept (a coarse 7 x 5 grid lay up to
    a centimetre inside the edge, and rays meant for a bag's edge hit the bag below); on
    the flat top every fifth is enough, and settles a tote 10 % faster than all of them.
    PyBullet builds the hull itself. What a hull cannot follow are the concave parts:
    wrinkles and the creases of unsegmented bags are bridged.
    """
    vertices = np.asarray(mesh.vertices)
    x, y = vertices[:, 0], vertices[:, 1]
    edge = distance_inside(mesh.metadata["shape"], x, y)
    keep = (edge < mesh.metadata["rounding"]) | (np.arange(len(vertices)) % 5 == 0)
    return vertices[keep]
