"""The tote: a static open box whose inner floor centre is the tote frame's origin."""

from __future__ import annotations

from picksim.config import SceneConfig
from picksim.sim.bullet import BulletSim

TOTE_RGBA = (0.42, 0.45, 0.50, 1.0)  # grey-blue polypropylene


def build_tote(sim: BulletSim, config: SceneConfig) -> int:
    """Create floor and four walls as one static body; returns its body id."""
    c = sim.client
    length, width, depth, wall = (config.tote_length, config.tote_width, config.tote_depth,
                                  config.tote_wall)
    half_extents = [
        (length / 2 + wall, width / 2 + wall, wall / 2),  # floor
        (wall / 2, width / 2 + wall, depth / 2),  # -x and +x walls
        (wall / 2, width / 2 + wall, depth / 2),
        (length / 2, wall / 2, depth / 2),  # -y and +y walls
        (length / 2, wall / 2, depth / 2),
    ]
    positions = [
        (0.0, 0.0, -wall / 2),
        (-(length + wall) / 2, 0.0, depth / 2),
        ((length + wall) / 2, 0.0, depth / 2),
        (0.0, -(width + wall) / 2, depth / 2),
        (0.0, (width + wall) / 2, depth / 2),
    ]
    n = len(half_extents)
    collision = c.createCollisionShapeArray([c.GEOM_BOX] * n, halfExtents=half_extents,
                                            collisionFramePositions=positions)
    visual = c.createVisualShapeArray([c.GEOM_BOX] * n, halfExtents=half_extents,
                                      visualFramePositions=positions, rgbaColors=[TOTE_RGBA] * n)
    body = c.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=collision,
                             baseVisualShapeIndex=visual)
    c.changeDynamics(body, -1, lateralFriction=config.friction)
    return body
