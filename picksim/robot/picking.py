"""Execute one suction grasp: descend, seal test per cup, lift, count what came up.

The arm is kinematic (IK and collision checks at the grasp and along the descent); the
bags are physical. Each sealed cup holds its bag with a force-limited point constraint at
the cup's contact point, and the constraints are raised 0.3 m; a bag is lifted when every
part of it rose at least 0.10 m. Lifted bags are carried out (removed from the scene),
the rest settle again.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from picksim.robot.arm import Arm
from picksim.robot.cell import CellConfig
from picksim.robot.creases import Creases, draw_creases
from picksim.robot.gripper import BELLOWS_COMPLIANCE, CUP_RADIUS, CUPS, Grasp, cup_offsets
from picksim.robot.outline import Borders, draw_borders
from picksim.robot.seal import LipPlace, cup_ray_pattern, cup_verdict
from picksim.seeds import child_rng
from picksim.sim.scene import Bag, Scene, settle

NO_CREASES = Creases(starts=np.zeros((0, 2)), ends=np.zeros((0, 2)))
RAY_TOP = 1.0  # metres: rays start above anything in the tote
RAY_BOTTOM = -0.05
CREASE_STREAM = 2  # a tote's creases: [tote seed, attempt, 2, instance] (picksim.seeds)
BORDER_STREAM = 3  # its bags' loose borders: [tote seed, attempt, 3, instance]


@dataclass(frozen=True)
class CupResult:
    cup: int
    open: bool
    sealed: bool
    instance: int  # bag instance under the rim (0: tote or nothing)
    reason: str


@dataclass(frozen=True)
class PickOutcome:
    """What one grasp attempt did."""

    outcome: str  # "single", "double" or "miss"
    lifted: tuple[int, ...]  # instance ids of the bags that came out
    sealed_cups: int
    cups: tuple[CupResult, ...]
    failure: str | None  # why a miss missed: unreachable, arm_collision, no_seal, dropped
    tool_height: float  # metres: tool0 at the bottom of the descent
    timings: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def classify(lifted: int) -> str:
    return "miss" if lifted == 0 else "single" if lifted == 1 else "double"


def _cast_cups(scene: Scene, grasp: Grasp) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hit points (9, 16 + 9, 3), bodies and links (9, 25) of every cup's rays, top-down."""
    rim, interior = cup_ray_pattern(CUP_RADIUS)
    pattern = np.concatenate([rim, interior])
    centres = np.array([grasp.x, grasp.y]) + cup_offsets(grasp.yaw)
    xy = (centres[:, None, :] + pattern[None]).reshape(-1, 2)
    starts = np.column_stack([xy, np.full(len(xy), RAY_TOP)])
    ends = np.column_stack([xy, np.full(len(xy), RAY_BOTTOM)])
    hits = scene.sim.client.rayTestBatch(starts.tolist(), ends.tolist())
    points = np.array([h[3] if h[0] >= 0 else (*p, -np.inf) for h, p in zip(hits, xy, strict=True)])
    bodies = np.array([h[0] for h in hits])
    links = np.array([h[1] for h in hits])
    shape = (CUPS, len(pattern))
    return points.reshape(*shape, 3), bodies.reshape(shape), links.reshape(shape)


def _thickness_under_top(scene: Scene, bodies: np.ndarray, tops: np.ndarray,
                         open_cups: np.ndarray) -> float:
    """Thickness of the bag under the open cup that touches first (0 for the tote)."""
    first = int(np.flatnonzero(open_cups)[np.argmax(tops[open_cups])])
    plans = {bag.body: bag.plan for bag in scene.bags}
    return max((plans[b].shape.thickness for b in bodies[first] if b in plans), default=0.0)


def _com_frame(scene: Scene, body: int, link: int) -> tuple[np.ndarray, np.ndarray]:
    c = scene.sim.client
    if link < 0:
        pos, orn = c.getBasePositionAndOrientation(body)
    else:
        pos, orn = c.getLinkState(body, link)[:2]
    return np.array(pos), np.array(orn)


def creases_of(scene: Scene, bag: Bag, density: float) -> Creases:
    """A bag's film creases (picksim.robot.creases), the same at every grasp on it."""
    rng = child_rng(scene.seed, scene.attempt, CREASE_STREAM, bag.instance)
    return draw_creases(bag.plan.shape, density, rng)


def borders_of(scene: Scene, bag: Bag, length: float) -> Borders:
    """A bag's loose film borders (picksim.robot.outline), the same at every grasp on it."""
    rng = child_rng(scene.seed, scene.attempt, BORDER_STREAM, bag.instance)
    return draw_borders(bag.plan.shape, length, rng)


def _in_link_frame(scene: Scene, body: int, link: int, point: np.ndarray) -> tuple:
    """A world point in the centre-of-mass frame of a body's link (-1: the base)."""
    c = scene.sim.client
    pos, orn = _com_frame(scene, body, link)
    inv_pos, inv_orn = c.invertTransform(pos.tolist(), orn.tolist())
    return c.multiplyTransforms(inv_pos, inv_orn, point.tolist(), (0, 0, 0, 1))[0]


def _bag_frame_xy(scene: Scene, bag: Bag, link: int, point: np.ndarray) -> np.ndarray:
    """A world point in the bag's own frame (x along its length, from its centre): each
    rigid part's centre of mass sits at its segment's centre."""
    local = _in_link_frame(scene, bag.body, link, point)
    lo, hi = bag.plan.shape.segment_bounds[link + 1]
    return np.array([local[0] + (lo + hi) / 2, local[1]])


def lip_place(scene: Scene, bag: Bag, link: int, centre: np.ndarray, cell: CellConfig
              ) -> LipPlace:
    """Where the lip of a cup centred at `centre` (world, on the bag's surface) lies on the
    bag, with the bag's creases and borders (drawn only where the cell has them)."""
    leaks = cell.leaks
    shape = bag.plan.shape
    creases = (creases_of(scene, bag, leaks.film_crease_density)
               if leaks.film_crease_density > 0 else NO_CREASES)
    borders = (borders_of(scene, bag, leaks.edge_leak_length) if leaks.edge_leak_length > 0
               else [])
    return LipPlace(_bag_frame_xy(scene, bag, link, centre), shape, creases, borders)


def _main_link(links: np.ndarray) -> int:
    """The link most of a cup's rim rays hit (-1: the base)."""
    return int(np.bincount(links + 1).argmax()) - 1


def _part_heights(scene: Scene, body: int) -> np.ndarray:
    c = scene.sim.client
    heights = [c.getBasePositionAndOrientation(body)[0][2]]
    links = list(range(c.getNumJoints(body)))
    if links:
        heights += [s[0][2] for s in c.getLinkStates(body, links)]
    return np.array(heights)


def execute(scene: Scene, arm: Arm, grasp: Grasp, config: CellConfig | None = None
            ) -> PickOutcome:
    """Run one grasp attempt on the scene in a cell (the protocol's by default); picked bags
    leave it."""
    config = config or CellConfig()
    c = scene.sim.client
    timings: dict[str, float] = {}
    start = time.perf_counter()
    instance_of = scene.instance_of_body
    points, bodies, links = _cast_cups(scene, grasp)
    n_rim = len(cup_ray_pattern(CUP_RADIUS)[0])
    open_cups = np.array(grasp.cups, dtype=bool)
    tops = np.where(np.isfinite(points[..., 2]), points[..., 2], -np.inf).max(axis=1)
    if not open_cups.any():
        return _miss(grasp, "no_open_cup", 0.0, timings, start)
    if not np.isfinite(tops[open_cups]).any():
        return _miss(grasp, "no_surface", 0.0, timings, start)
    lip = float(tops[open_cups].max() - BELLOWS_COMPLIANCE
                - config.give_share * _thickness_under_top(scene, bodies, tops, open_cups))
    bags = {bag.body: bag for bag in scene.bags}
    centres = np.array([grasp.x, grasp.y]) + cup_offsets(grasp.yaw)
    # where each cup's lip meets the surface: its centre at the rim hits' mean height
    contacts = np.column_stack([centres, points[:, :n_rim, 2].mean(axis=1)])
    results = []
    for k in range(CUPS):
        if not open_cups[k]:
            results.append(CupResult(k, False, False, 0, "closed"))
            continue
        link = _main_link(links[k, :n_rim])
        seal = cup_verdict(
            points[k, :n_rim], bodies[k, :n_rim], points[k, n_rim:], lip, CUP_RADIUS,
            config.seal, config.leaks,
            lambda body, link=link, k=k: (lip_place(scene, bags[body], link, contacts[k], config)
                                          if body in bags else None))
        results.append(CupResult(k, True, seal.sealed, instance_of.get(seal.body, 0),
                                 seal.reason))
    timings["seal"] = time.perf_counter() - start

    t = time.perf_counter()
    for dz in config.descent_checks:
        if arm.solve_top_down((grasp.x, grasp.y, lip + dz), grasp.yaw) is None:
            return _miss(grasp, "unreachable", lip, timings, start, results)
        if arm.touches(scene.tote):
            return _miss(grasp, "arm_collision", lip, timings, start, results)
    timings["ik"] = time.perf_counter() - t
    sealed = [r for r in results if r.sealed]
    if not sealed:
        return _miss(grasp, "no_seal", lip, timings, start, results)

    t = time.perf_counter()
    constraints = []
    for r in sealed:
        contact = contacts[r.cup]
        body = int(bodies[r.cup, 0])
        link = _main_link(links[r.cup, :n_rim])
        local = _in_link_frame(scene, body, link, contact)
        cid = c.createConstraint(body, link, -1, -1, c.JOINT_POINT2POINT, (0, 0, 0), local,
                                 contact.tolist())
        c.changeConstraint(cid, maxForce=config.cup_force)
        constraints.append((cid, contact))
    before = {bag.body: _part_heights(scene, bag.body) for bag in scene.bags}
    steps = max(1, round(config.lift_height / config.lift_speed / scene.sim.time_step))
    for step in range(1, steps + 1):
        rise = config.lift_height * step / steps
        for cid, contact in constraints:
            c.changeConstraint(cid, (contact + (0.0, 0.0, rise)).tolist(),
                               maxForce=config.cup_force)
        scene.sim.step()
    scene.sim.step(config.hold_steps)
    lifted_bags = [bag for bag in scene.bags
                   if (_part_heights(scene, bag.body) - before[bag.body]).min()
                   >= config.lifted_rise]
    arm.solve_top_down((grasp.x, grasp.y, lip + config.lift_height), grasp.yaw)
    for cid, _ in constraints:
        c.removeConstraint(cid)
    timings["lift"] = time.perf_counter() - t

    t = time.perf_counter()
    lifted = tuple(sorted(bag.instance for bag in lifted_bags))
    for bag in lifted_bags:
        scene.remove(bag)
    settle(scene.sim, scene.config, [b.body for b in scene.bags], config.resettle_steps)
    timings["settle"] = time.perf_counter() - t
    timings["pick"] = time.perf_counter() - start
    return PickOutcome(outcome=classify(len(lifted)), lifted=lifted, sealed_cups=len(sealed),
                       cups=tuple(results), failure=None if lifted else "dropped",
                       tool_height=lip, timings=timings)


def _miss(grasp: Grasp, reason: str, lip: float, timings: dict[str, float], start: float,
          results: list[CupResult] | None = None) -> PickOutcome:
    timings["pick"] = time.perf_counter() - start
    if results:  # the test's verdicts stand, but nothing touched a bag
        cups = tuple(CupResult(r.cup, r.open, False, r.instance, r.reason) for r in results)
    else:
        cups = tuple(CupResult(k, bool(o), False, 0, reason) for k, o in enumerate(grasp.cups))
    return PickOutcome(outcome="miss", lifted=(), sealed_cups=0, cups=cups, failure=reason,
                       tool_height=lip if math.isfinite(lip) else 0.0, timings=timings)
