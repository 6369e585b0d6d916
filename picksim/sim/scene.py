"""A tote of polybags: sample its contents, drop them, let them settle, check the result.

Everything follows from (config, seed). A drop that throws a bag out of the tote or
does not come to rest is resampled with the next attempt number and counted; a scene
that fails `max_resamples` times in a row is an error, never silently kept.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from picksim.config import SceneConfig
from picksim.seeds import child_rng
from picksim.sim.bullet import BulletSim
from picksim.sim.polybag import (
    BagShape,
    collision_points,
    sample_bag_shape,
    segment_mesh,
)
from picksim.sim.textures import Product, bag_texture, product_texture, sample_product
from picksim.sim.tote import build_tote

SPAWN_CLEARANCE = 0.004  # metres between bags when they are spawned, so none starts in contact
# Metres past the inner walls that a bag's bounding box may reach: PyBullet pads AABBs by
# about 0.02 m and the walls are 0.01 m thick, so more than this is a bag over the rim.
ESCAPE_TOLERANCE = 0.03


class SceneError(RuntimeError):
    """A scene could not be built within the allowed number of resamples."""


@dataclass(frozen=True)
class BagPlan:
    """One bag before it exists: its product and its shape."""

    product: int
    shape: BagShape
    mass: float


@dataclass(frozen=True)
class Pose2D:
    """A spawn pose: centre position and yaw about z."""

    x: float
    y: float
    z: float
    yaw: float


@dataclass
class Bag:
    """A bag in the simulation and the instance id it has in every observation."""

    body: int
    instance: int
    plan: BagPlan


@dataclass
class Scene:
    """A settled tote in a live simulation."""

    sim: BulletSim
    config: SceneConfig
    seed: int
    attempt: int
    tote: int
    bags: list[Bag]
    products: list[Product]
    settle_steps: int
    resamples: Counter = field(default_factory=Counter)

    @property
    def instance_of_body(self) -> dict[int, int]:
        return {bag.body: bag.instance for bag in self.bags}

    def remove(self, bag: Bag) -> None:
        """Take a bag out of the tote (and out of the simulation): it was picked."""
        self.sim.client.removeBody(bag.body)
        self.bags.remove(bag)

    def noise_rng(self) -> np.random.Generator:
        """The generator of this scene's sensor noise (a stream separate from its contents)."""
        return child_rng(self.seed, self.attempt, 1)


def layer_capacity(config: SceneConfig, length: float, width: float) -> tuple[int, bool]:
    """How many bags of one size a layer of flush rows holds, and whether they lie turned
    (length along the tote's short side): a packer turns them when more fit that way."""
    gap = row_gap(config)

    def fits(along_x: float, along_y: float) -> int:
        return (int((config.tote_length + gap) // (along_x + gap))
                * int((config.tote_width + gap) // (along_y + gap)))

    straight, turned = fits(length, width), fits(width, length)
    return max(straight, turned, 1), turned > straight


def row_gap(config: SceneConfig) -> float:
    """Metres between neighbours in a row: tight packing leaves only the spawn clearance."""
    return SPAWN_CLEARANCE + (1 - config.packing_tightness) * 0.02


def whole_layer_count(config: SceneConfig, n: int, capacity: int) -> int:
    """The bag count nearest `n` that fills whole layers of `capacity` within the config's
    bounds (ties to the smaller); `n` itself when no whole number of layers fits them."""
    counts = [k * capacity for k in range(1, config.bags_max // capacity + 1)
              if config.bags_min <= k * capacity]
    return min(counts, key=lambda k: (abs(k - n), k)) if counts else n


def sample_contents(config: SceneConfig, rng: np.random.Generator
                    ) -> tuple[list[Product], list[BagPlan]]:
    """The tote's products and bags: a main SKU holding `same_sku_share` of the bags.

    Every other bag is a product of its own, so the knob's two ends are a tote of one
    product (1.0) and a tote of all different products (0.0). With probability
    `whole_layers` the count is moved to whole layers of the main product (a tote filled
    from a case pack, its top layer complete when picking starts).
    """
    n = int(rng.integers(config.bags_min, config.bags_max + 1))

    def random_size() -> tuple[float, float, float, float]:
        return tuple(float(rng.uniform(*r)) for r in (
            config.bag_length_range, config.bag_width_range, config.bag_thickness_range,
            config.bag_mass_range))

    main = sample_product(rng, random_size(), config.label_probability)
    if config.whole_layers > 0 and rng.random() < config.whole_layers:
        n = whole_layer_count(config, n, layer_capacity(config, main.length, main.width)[0])
    n_main = max(1, int(round(config.same_sku_share * n)))
    n_others = n - n_main
    products = [main] + [sample_product(rng, random_size(), config.label_probability)
                         for _ in range(n_others)]
    assignment = [0] * n_main + list(range(1, 1 + n_others))
    plans = []
    for index in assignment:
        p = products[index]
        plans.append(BagPlan(product=index, mass=p.mass,
                             shape=sample_bag_shape(config, rng, p.length, p.width, p.thickness)))
    order = rng.permutation(n)
    return products, [plans[i] for i in order]


def _footprint(shape: BagShape, yaw: float) -> tuple[float, float]:
    """Half-extents along x and y of a bag's footprint turned by `yaw`."""
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return c * shape.length / 2 + s * shape.width / 2, s * shape.length / 2 + c * shape.width / 2


@dataclass(frozen=True)
class Slot:
    """Where one bag lies in the layout: centre, yaw, and for a packed bag its cell
    (layer, row, column) in the rows."""

    bag: int
    x: float
    y: float
    yaw: float
    cell: tuple[int, int, int] | None
    turned: bool = False  # a packed bag's length lies along the tote's short side


def next_along_length(cell: tuple[int, int, int], turned: bool) -> tuple[int, int, int]:
    """The cell that lies end to end after `cell` in its layer: the next column when the
    bags' length runs along the rows, the next row when the layer lies turned."""
    layer, row, column = cell
    return (layer, row + 1, column) if turned else (layer, row, column + 1)


def layout_slots(config: SceneConfig, plans: list[BagPlan], rng: np.random.Generator
               ) -> list[Slot]:
    """Where every bag lies, in stacking order: packed bags in flush rows, layer after
    layer; others random.

    With probability `packing_tightness` a bag joins the rows (laid flat, aligned with the
    tote, neighbours close; a layer lies turned when its first bag fits more often that
    way); the others fall from random poses.
    """
    t = config.packing_tightness
    half_l, half_w = config.tote_length / 2, config.tote_width / 2
    gap = row_gap(config)
    jitter = (1 - t) * np.radians(8)
    slots: list[Slot] = []
    packed = [i for i in range(len(plans)) if rng.random() < t]
    # Every layer starts in one corner, chosen per tote: a packer fills from a corner and
    # lays each layer on the one below (layers mirrored at random stacked staggered, tilted,
    # and showed the lower layer in the slack).
    x_sign, y_sign = rng.choice([-1.0, 1.0], size=2)
    i, layer = 0, 0
    while i < len(packed):  # one layer of rows per pass
        first = plans[packed[i]].shape
        turned = layer_capacity(config, first.length, first.width)[1]
        x_cursor, y_cursor, row_width, row, column = -half_l, -half_w, 0.0, 0, 0
        while i < len(packed):
            shape = plans[packed[i]].shape
            along_x, along_y = (shape.width, shape.length) if turned else (shape.length,
                                                                           shape.width)
            if x_cursor + along_x > half_l:  # next row
                x_cursor, y_cursor, row_width = -half_l, y_cursor + row_width + gap, 0.0
                row, column = row + 1, 0
            if y_cursor + along_y > half_w:  # next layer
                break
            slots.append(Slot(
                bag=packed[i], x=float(x_sign * (x_cursor + along_x / 2)),
                y=float(y_sign * (y_cursor + along_y / 2)),
                yaw=float(rng.uniform(-jitter, jitter) + (np.pi / 2 if turned else 0)),
                cell=(layer, row, column), turned=turned))
            x_cursor += along_x + gap
            row_width = max(row_width, along_y)
            column += 1
            i += 1
        layer += 1
    placed = {slot.bag for slot in slots}
    for j in range(len(plans)):
        if j not in placed:
            yaw = float(rng.uniform(-np.pi, np.pi))
            ex, ey = _footprint(plans[j].shape, yaw)
            slots.append(Slot(
                bag=j, x=float(rng.uniform(-max(half_l - ex, 0.0), max(half_l - ex, 0.0))),
                y=float(rng.uniform(-max(half_w - ey, 0.0), max(half_w - ey, 0.0))), yaw=yaw,
                cell=None))
    return slots


def joined_shape(first: BagShape, second: BagShape, gap: float) -> BagShape:
    """Two bags of one product lying end to end, `gap` apart, as one joined pack: each
    compartment keeps its bag's outline and folds; only film joins them across the gap."""
    half = first.length + gap / 2
    shift = (first.length + gap) / 2
    folds = tuple(f - shift for f in first.folds) + tuple(f + shift for f in second.folds)
    return dataclasses.replace(
        first, length=2 * first.length + gap, folds=folds, segments=2,
        compartments=((-half, -gap / 2), (gap / 2, half)))


def join_pairs(config: SceneConfig, plans: list[BagPlan], slots: list[Slot],
               rng: np.random.Generator) -> tuple[list[BagPlan], list[Slot]]:
    """Join packed bags of the main product to their neighbour along their length: each
    pair with chance `joined_pair_share`, or with `joined_pair_scope` "tote" every pair
    of a tote whose one draw made its main product a two-pack. A pair becomes one plan
    (both masses) in one slot between the two. Returns the plans and slots renumbered in
    stacking order."""
    two_pack = config.joined_pair_scope == "tote" and rng.random() < config.joined_pair_share

    def joins() -> bool:  # per pair: one draw each; per tote: the tote's one draw
        if config.joined_pair_scope == "tote":
            return two_pack
        return rng.random() < config.joined_pair_share

    by_cell = {slot.cell: slot for slot in slots if slot.cell is not None}
    partner: dict[int, Slot] = {}
    taken: set[int] = set()
    for slot in slots:
        if slot.cell is None or slot.bag in taken or plans[slot.bag].product != 0:
            continue
        other = by_cell.get(next_along_length(slot.cell, slot.turned))
        if other is None or other.bag in taken or plans[other.bag].product != 0:
            continue
        if not joins():
            continue
        partner[slot.bag] = other
        taken.update((slot.bag, other.bag))
    new_plans: list[BagPlan] = []
    new_slots: list[Slot] = []
    for slot in slots:
        plan = plans[slot.bag]
        if slot.bag in partner:
            other = partner[slot.bag]
            axis = np.array([math.cos(slot.yaw), math.sin(slot.yaw)])
            step = np.array([other.x - slot.x, other.y - slot.y])
            gap = float(abs(step @ axis)) - plan.shape.length
            first, second = ((slot, other) if step @ axis > 0 else (other, slot))
            plan = BagPlan(product=plan.product, mass=plan.mass + plans[other.bag].mass,
                           shape=joined_shape(plans[first.bag].shape, plans[second.bag].shape,
                                              gap))
            slot = dataclasses.replace(slot, x=(slot.x + other.x) / 2, y=(slot.y + other.y) / 2)
        elif slot.bag in taken:
            continue  # the second bag of a pair: part of the first's plan
        new_slots.append(dataclasses.replace(slot, bag=len(new_plans)))
        new_plans.append(plan)
    return new_plans, new_slots


def spawn_poses(config: SceneConfig, plans: list[BagPlan], slots: list[Slot]
                ) -> list[Pose2D]:
    """Where each bag starts: its layout pose, just above every earlier bag below it.

    Bags are stacked in layout order; each starts `SPAWN_CLEARANCE` above the highest
    earlier bag whose footprint box overlaps its own, so nothing starts in contact and
    nothing falls further than it must (short drops settle in fewer steps).
    """
    placed: list[tuple[float, float, float, float, float]] = []  # x0, x1, y0, y1, top
    poses: list[Pose2D | None] = [None] * len(plans)
    for slot in slots:
        shape = plans[slot.bag].shape
        ex, ey = _footprint(shape, slot.yaw)
        box = (slot.x - ex, slot.x + ex, slot.y - ey, slot.y + ey)
        below = [p[4] for p in placed
                 if p[0] < box[1] and box[0] < p[1] and p[2] < box[3] and box[2] < p[3]]
        bottom = max(below, default=0.0) + SPAWN_CLEARANCE
        height = shape.thickness + 2 * config.wrinkle_amplitude
        placed.append((*box, bottom + height))
        poses[slot.bag] = Pose2D(x=slot.x, y=slot.y, z=bottom + height / 2, yaw=slot.yaw)
    return [p for p in poses if p is not None]


def create_bag(sim: BulletSim, config: SceneConfig, plan: BagPlan, texture: int,
               pose: Pose2D) -> int:
    """Build a bag as one multibody: the first segment is the base, hinges about y."""
    c = sim.client
    shape = plan.shape
    bounds = shape.segment_bounds
    centres = [(a + b) / 2 for a, b in bounds]
    frames = [centres[0]] + [a for a, _ in bounds[1:]]  # each segment's frame origin in x
    collisions, visuals = [], []
    for (a, b), origin in zip(bounds, frames, strict=True):
        mesh = segment_mesh(shape, a, b)
        shift = np.array([origin, 0.0, 0.0])
        vertices = np.asarray(mesh.vertices) - shift
        collisions.append(c.createCollisionShape(
            c.GEOM_MESH, vertices=(collision_points(mesh) - shift).tolist()))
        visuals.append(sim.visual_mesh(vertices, mesh.faces, np.asarray(mesh.visual.uv),
                                       np.asarray(mesh.vertex_normals)))
    masses = [plan.mass * (b - a) / sum(hi - lo for lo, hi in bounds) for a, b in bounds]
    n_links = len(bounds) - 1
    yaw = pose.yaw
    base_pos = (pose.x + math.cos(yaw) * centres[0], pose.y + math.sin(yaw) * centres[0], pose.z)
    body = c.createMultiBody(
        baseMass=masses[0], baseCollisionShapeIndex=collisions[0],
        baseVisualShapeIndex=visuals[0], basePosition=base_pos,
        baseOrientation=c.getQuaternionFromEuler((0.0, 0.0, yaw)),
        linkMasses=masses[1:], linkCollisionShapeIndices=collisions[1:],
        linkVisualShapeIndices=visuals[1:],
        linkPositions=[(frames[k] - frames[k - 1], 0.0, 0.0) for k in range(1, n_links + 1)],
        linkOrientations=[(0, 0, 0, 1)] * n_links,
        linkInertialFramePositions=[(centres[k] - frames[k], 0.0, 0.0)
                                    for k in range(1, n_links + 1)],
        linkInertialFrameOrientations=[(0, 0, 0, 1)] * n_links,
        linkParentIndices=list(range(n_links)), linkJointTypes=[c.JOINT_REVOLUTE] * n_links,
        linkJointAxis=[(0.0, 1.0, 0.0)] * n_links)
    limit = math.radians(config.hinge_limit_deg)
    for link in range(-1, n_links):
        c.changeDynamics(body, link, lateralFriction=config.friction)
        c.changeVisualShape(body, link, textureUniqueId=texture)
    for joint in range(n_links):
        c.changeDynamics(body, joint, jointLowerLimit=-limit, jointUpperLimit=limit)
        c.setJointMotorControl2(body, joint, c.VELOCITY_CONTROL, targetVelocity=0.0,
                                force=config.hinge_friction)
    return body


def _max_speeds(sim: BulletSim, bodies: list[int]) -> tuple[float, float]:
    """Largest linear and angular speed over every link of the given bodies."""
    c = sim.client
    lin, ang = 0.0, 0.0
    for body in bodies:
        v, w = c.getBaseVelocity(body)
        lin, ang = max(lin, float(np.linalg.norm(v))), max(ang, float(np.linalg.norm(w)))
        n = c.getNumJoints(body)
        if n:
            for state in c.getLinkStates(body, list(range(n)), computeLinkVelocity=1):
                lin = max(lin, float(np.linalg.norm(state[6])))
                ang = max(ang, float(np.linalg.norm(state[7])))
    return lin, ang


def settle(sim: BulletSim, config: SceneConfig, bodies: list[int],
           max_steps: int | None = None) -> tuple[bool, int]:
    """Step until every bag is slow (at most `max_steps`, default the config's cap);
    returns (settled, steps taken)."""
    steps = 0
    cap = config.settle_max_steps if max_steps is None else max_steps
    while steps < cap:
        sim.step(config.settle_check_every)
        steps += config.settle_check_every
        lin, ang = _max_speeds(sim, bodies)
        if not (math.isfinite(lin) and math.isfinite(ang)):
            return False, steps
        if lin < config.settle_linear_speed and ang < config.settle_angular_speed:
            return True, steps
    return False, steps


def escaped_bodies(sim: BulletSim, config: SceneConfig, bodies: list[int]) -> list[int]:
    """Bags whose bounding box reaches outside the tote's inner box (or holds NaN)."""
    c = sim.client
    lo = np.array([-config.tote_length / 2, -config.tote_width / 2, 0.0]) - ESCAPE_TOLERANCE
    hi = np.array([config.tote_length / 2, config.tote_width / 2, np.inf]) + ESCAPE_TOLERANCE
    out = []
    for body in bodies:
        for link in range(-1, c.getNumJoints(body)):
            a, b = (np.array(v) for v in c.getAABB(body, link))
            if not (np.all(np.isfinite(a)) and np.all(a >= lo) and np.all(b <= hi)):
                out.append(body)
                break
    return out


@dataclass(frozen=True)
class ScenePlan:
    """A tote before it exists: its products, its bags and where each starts. Pure data,
    sampled from (config, seed) without a simulation, so it can be tested and pictured."""

    products: list[Product]
    bags: list[BagPlan]
    poses: list[Pose2D]


def plan_scene(config: SceneConfig, rng: np.random.Generator) -> ScenePlan:
    """Sample a tote's contents, lay them out (joining pairs, when the config has them)
    and find their spawn poses."""
    products, plans = sample_contents(config, rng)
    slots = layout_slots(config, plans, rng)
    if config.joined_pair_share > 0:  # no draws otherwise: totes without pairs stay as before
        plans, slots = join_pairs(config, plans, slots, rng)
    return ScenePlan(products=products, bags=plans, poses=spawn_poses(config, plans, slots))


@dataclass(frozen=True)
class Drop:
    """What became of a plan dropped into the tote: the bodies made, the physics steps
    taken, and why the drop cannot be kept (None: settled inside the tote)."""

    bodies: list[int]
    settle_steps: int
    failure: str | None


def drop_scene(sim: BulletSim, config: SceneConfig, plan: ScenePlan) -> Drop:
    """Build the tote and the planned bags in a reset simulation and let them settle."""
    sim.reset()
    build_tote(sim, config)
    product_images = [product_texture(p) for p in plan.products]
    bodies = []
    for bag, pose in zip(plan.bags, plan.poses, strict=True):
        texture = sim.load_texture(bag_texture(product_images[bag.product], bag.shape,
                                               config.rim_contrast, config.fold_contrast))
        bodies.append(create_bag(sim, config, bag, texture, pose))
    settled, steps = settle(sim, config, bodies)
    failure = ("escaped" if escaped_bodies(sim, config, bodies)
               else None if settled else "unsettled")
    return Drop(bodies=bodies, settle_steps=steps, failure=failure)


def build_scene(sim: BulletSim, config: SceneConfig, seed: int) -> Scene:
    """Build a settled tote from (config, seed) in `sim`, resampling failed drops."""
    resamples: Counter = Counter()
    for attempt in range(config.max_resamples + 1):
        plan = plan_scene(config, child_rng(seed, attempt))
        drop = drop_scene(sim, config, plan)
        if drop.failure is None:
            tote = 0  # the tote is the first body created after a reset
            bags = [Bag(body=b, instance=k + 1, plan=p)
                    for k, (b, p) in enumerate(zip(drop.bodies, plan.bags, strict=True))]
            return Scene(sim=sim, config=config, seed=seed, attempt=attempt, tote=tote,
                         bags=bags, products=plan.products, settle_steps=drop.settle_steps,
                         resamples=resamples)
        resamples[drop.failure] += 1
    raise SceneError(f"scene seed {seed} failed {config.max_resamples + 1} drops in a row "
                     f"({dict(resamples)})")


def scripted_scene(sim: BulletSim, config: SceneConfig,
                   bags: list[tuple[BagShape, float, Pose2D]]) -> Scene:
    """A tote with bags placed by hand (shape, mass, pose), settled: for tests and demos."""
    sim.reset()
    tote = build_tote(sim, config)
    product = sample_product(np.random.default_rng(0), (0.3, 0.2, 0.03, 0.3), 0.0)
    image = product_texture(product)
    placed = []
    for k, (shape, mass, pose) in enumerate(bags):
        plan = BagPlan(product=0, shape=shape, mass=mass)
        texture = sim.load_texture(bag_texture(image, shape, config.rim_contrast,
                                               config.fold_contrast))
        placed.append(Bag(body=create_bag(sim, config, plan, texture, pose), instance=k + 1,
                          plan=plan))
    _, steps = settle(sim, config, [b.body for b in placed])
    return Scene(sim=sim, config=config, seed=0, attempt=0, tote=tote, bags=placed,
                 products=[product], settle_steps=steps)
