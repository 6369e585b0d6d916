import math

import numpy as np
import pytest

from picksim.config import SceneConfig
from picksim.robot.arm import Arm
from picksim.robot.cell import CellConfig
from picksim.robot.gripper import CUPS, Grasp, cup_offsets
from picksim.robot.picking import classify, execute
from picksim.robot.seal import Leaks
from picksim.sim.polybag import BagShape
from picksim.sim.scene import Pose2D, joined_shape, scripted_scene

CONFIG = SceneConfig()
ALL = (True,) * CUPS

# Film that never leaks (protocol 2.3's cell): these tests are about the geometry and the
# forces; the leaks have tests of their own.
DRY = Leaks(film_crease_density=0.0, edge_leak_length=0.0)
DRY_CELL = CellConfig(leaks=DRY)


def flat_bag(length: float, width: float, thickness: float = 0.03) -> BagShape:
    return BagShape(length=length, width=width, thickness=thickness, rim_width=0.012,
                    rim_thickness=0.002, folds=(), crease=0.0, segments=1, wrinkles=())


def on_floor(x: float, y: float, shape: BagShape) -> Pose2D:
    return Pose2D(x=x, y=y, z=shape.thickness / 2 + 0.003, yaw=0.0)


def test_cup_offsets_turn_with_the_tool():
    np.testing.assert_allclose(cup_offsets(0.0)[0], [-0.04, -0.04])
    np.testing.assert_allclose(cup_offsets(math.pi / 2)[0], [0.04, -0.04], atol=1e-12)


def test_classify():
    assert [classify(n) for n in (0, 1, 2, 3)] == ["miss", "single", "double", "double"]


def test_reachability_over_the_interior(sim):
    """10 x 10 cup-centre grid, three heights, four yaws: IK within 2 mm everywhere."""
    arm = Arm(sim)
    worst = 0.0
    for x in np.linspace(-0.23, 0.23, 10):
        for y in np.linspace(-0.13, 0.13, 10):
            for z in (0.03, 0.15, 0.30):
                for yaw in (0.0, math.pi / 4, math.pi / 2, -math.pi / 3):
                    assert arm.solve_top_down((x, y, z), yaw) is not None, (x, y, z, yaw)
                    position, rotation = arm.tool_pose()
                    worst = max(worst, float(np.linalg.norm(position - (x, y, z))))
                    np.testing.assert_allclose(rotation[:, 2], [0, 0, -1], atol=0.02)
    assert worst <= 0.002


def test_one_large_bag_nine_cups_single_pick(sim):
    bag = flat_bag(0.30, 0.24)
    scene = scripted_scene(sim, CONFIG, [(bag, 0.5, on_floor(0.0, 0.0, bag))])
    outcome = execute(scene, Arm(sim), Grasp(x=0.0, y=0.0, yaw=0.0, cups=ALL), DRY_CELL)
    assert outcome.outcome == "single" and outcome.lifted == (1,)
    assert outcome.sealed_cups == 9 and outcome.failure is None
    assert scene.bags == []  # carried out of the tote


def test_grasp_across_two_flush_bags_is_a_double_pick(sim):
    bag = flat_bag(0.25, 0.20)
    scene = scripted_scene(sim, CONFIG, [(bag, 0.3, on_floor(-0.126, 0.0, bag)),
                                         (bag, 0.3, on_floor(0.126, 0.0, bag))])
    outcome = execute(scene, Arm(sim), Grasp(x=0.0, y=0.0, yaw=0.0, cups=ALL), DRY_CELL)
    assert outcome.outcome == "double" and outcome.lifted == (1, 2)
    straddling = [c for c in outcome.cups if c.cup in (3, 4, 5)]  # i = 1: the middle column
    assert all(c.reason == "two_bodies" for c in straddling)


def test_grasp_on_the_tote_floor_is_a_miss(sim):
    bag = flat_bag(0.20, 0.15)
    scene = scripted_scene(sim, CONFIG, [(bag, 0.3, on_floor(-0.18, 0.0, bag))])
    outcome = execute(scene, Arm(sim), Grasp(x=0.15, y=0.0, yaw=0.0, cups=ALL), DRY_CELL)
    assert outcome.outcome == "miss" and outcome.failure == "no_seal"
    assert {c.reason for c in outcome.cups} == {"on_tote"}
    assert len(scene.bags) == 1


@pytest.mark.parametrize("force, expected", [(25.0, "single"), (0.5, "miss")])
def test_the_cup_force_limit_decides_whether_a_heavy_bag_comes_up(sim, force, expected):
    bag = flat_bag(0.30, 0.24)
    scene = scripted_scene(sim, CONFIG, [(bag, 0.8, on_floor(0.0, 0.0, bag))])
    one_cup = tuple(k == 4 for k in range(9))
    outcome = execute(scene, Arm(sim), Grasp(x=0.0, y=0.0, yaw=0.0, cups=one_cup),
                      CellConfig(cup_force=force, leaks=DRY))
    assert outcome.outcome == expected and outcome.sealed_cups == 1


def test_tool_over_the_wall_is_an_arm_collision(sim):
    bag = flat_bag(0.20, 0.15)
    scene = scripted_scene(sim, CONFIG, [(bag, 0.3, on_floor(-0.18, 0.0, bag))])
    # Turned 45 deg, the cups stay inside the tote but the plate's corner reaches the wall.
    outcome = execute(scene, Arm(sim), Grasp(x=0.23, y=0.0, yaw=math.pi / 4, cups=ALL), DRY_CELL)
    assert outcome.outcome == "miss" and outcome.failure == "arm_collision"


@pytest.mark.parametrize("give_share, expected", [(0.5, "double"), (0.0, "single")])
def test_a_thick_soft_bag_lets_the_cups_reach_a_thinner_flush_neighbour(sim, give_share,
                                                                        expected):
    """The plate stops when the first cup has pressed its bellows and the bag under it by
    half the bag's thickness: 8 + 15 mm here, enough for a neighbour 14 mm lower; with a
    rigid bag (no give) only the bellows' 8 mm."""
    thick, thin = flat_bag(0.25, 0.20, 0.030), flat_bag(0.25, 0.20, 0.016)
    scene = scripted_scene(sim, CONFIG, [(thick, 0.3, on_floor(-0.126, 0.0, thick)),
                                         (thin, 0.3, on_floor(0.126, 0.0, thin))])
    outer = tuple(k // 3 != 1 for k in range(9))  # the columns 40 mm each side of the seam
    outcome = execute(scene, Arm(sim), Grasp(x=0.0, y=0.0, yaw=0.0, cups=outer),
                      CellConfig(give_share=give_share, leaks=DRY))
    assert outcome.outcome == expected
    reasons = {c.reason for c in outcome.cups if c.open and c.instance == 2}
    assert reasons == ({"sealed"} if expected == "double" else {"out_of_reach"})


def test_grasp_across_a_joined_pack_lifts_one_item(sim):
    """The same grasp as across two flush bags, on a pack of two joined at the film."""
    bag = flat_bag(0.25, 0.20)
    pack = joined_shape(bag, bag, 0.002)
    scene = scripted_scene(sim, CONFIG, [(pack, 0.6, on_floor(0.0, 0.0, pack))])
    outcome = execute(scene, Arm(sim), Grasp(x=0.0, y=0.0, yaw=0.0, cups=ALL), DRY_CELL)
    assert outcome.outcome == "single" and outcome.lifted == (1,)
    assert outcome.sealed_cups >= 6 and scene.bags == []


def test_creased_film_under_every_lip_leaks_and_the_verdict_repeats(sim):
    """At a density where every lip lies across a crease nothing seals; the creases are
    the bag's, so a second look at the same grasp gives the same verdicts."""
    from picksim.robot.creases import under_lip
    from picksim.robot.gripper import CUP_RADIUS
    from picksim.robot.picking import lip_place
    creased = CellConfig(leaks=Leaks(film_crease_density=400.0))
    bag = flat_bag(0.30, 0.24)
    scene = scripted_scene(sim, CONFIG, [(bag, 0.5, on_floor(0.0, 0.0, bag))])
    centres = cup_offsets(0.0)
    z = scene.sim.client.getBasePositionAndOrientation(scene.bags[0].body)[0][2]

    def crossed():
        places = [lip_place(scene, scene.bags[0], -1, np.array([*c, z]), creased)
                  for c in centres]
        return [under_lip(p.creases, p.centre, CUP_RADIUS) for p in places]
    first, again = crossed(), crossed()
    assert first == again and all(first)
    outcome = execute(scene, Arm(sim), Grasp(x=0.0, y=0.0, yaw=0.0, cups=ALL), creased)
    assert outcome.outcome == "miss" and outcome.failure == "no_seal"
    assert {c.reason for c in outcome.cups} == {"crease"}


def test_a_cup_leaks_at_the_edge_exactly_where_its_lip_reaches_into_the_bags_border(sim):
    """A small bag under the whole gripper: its cups lie 8, 28 and 48 mm from the outline;
    the bag's drawn border decides which leak ("edge"), and the rest seal as without it."""
    from picksim.robot.gripper import CUP_RADIUS
    from picksim.robot.outline import in_border
    from picksim.robot.picking import lip_place
    bag = flat_bag(0.16, 0.12)
    grasp = Grasp(x=0.0, y=0.0, yaw=0.0, cups=ALL)
    loose = CellConfig(leaks=Leaks(film_crease_density=0.0, edge_leak_length=0.02))
    scene = scripted_scene(sim, CONFIG, [(bag, 0.5, on_floor(0.0, 0.0, bag))])
    z = scene.sim.client.getBasePositionAndOrientation(scene.bags[0].body)[0][2]
    places = [lip_place(scene, scene.bags[0], -1, np.array([*c, z]), loose)
              for c in cup_offsets(0.0)]
    assert all(np.abs(p.centre - c).max() < 0.002 for p, c in zip(places, cup_offsets(0.0),
                                                                  strict=True))
    expected = [in_border(bag, p.borders, p.centre, CUP_RADIUS) for p in places]
    leaked = execute(scene, Arm(sim), grasp, loose)
    assert [c.reason == "edge" for c in leaked.cups] == expected
    assert 0 < sum(expected) < CUPS  # this seed's border
    assert all(c.sealed for c in leaked.cups if c.reason != "edge")


def test_a_world_point_maps_into_its_compartments_bag_frame(sim):
    from picksim.robot.picking import _bag_frame_xy
    bag = flat_bag(0.16, 0.12)
    pack = joined_shape(bag, bag, 0.002)
    pose = Pose2D(x=0.03, y=-0.02, z=pack.thickness / 2 + 0.003, yaw=0.4)
    scene = scripted_scene(sim, CONFIG, [(pack, 0.5, pose)])
    placed = scene.bags[0]
    c = scene.sim.client
    for link, (lo, hi) in zip((-1, 0), pack.segment_bounds, strict=True):
        com = (c.getBasePositionAndOrientation(placed.body)[0] if link < 0
               else c.getLinkState(placed.body, link)[0])
        np.testing.assert_allclose(_bag_frame_xy(scene, placed, link, np.array(com)),
                                   [(lo + hi) / 2, 0.0], atol=1e-6)
