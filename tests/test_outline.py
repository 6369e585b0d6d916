import math

import numpy as np
import pytest

from picksim.robot.cell import CellConfig
from picksim.robot.creases import Creases
from picksim.robot.outline import (
    BORDER_PIECE,
    draw_borders,
    edge_leak_probability,
    in_border,
    nearest_side,
)
from picksim.robot.seal import EDGE_LEAK_MAX, Leaks, LipPlace, cup_verdict
from picksim.sim.polybag import BagShape
from picksim.sim.scene import joined_shape

RADIUS = 0.012


def bag(length=0.20, width=0.12):
    return BagShape(length=length, width=width, thickness=0.03, rim_width=0.012,
                    rim_thickness=0.002, folds=(), crease=0.0, segments=1, wrinkles=())


def test_the_lip_is_measured_to_the_nearest_side_of_its_compartment():
    shape = bag()  # x in [-0.1, 0.1], y in [-0.06, 0.06]
    assert nearest_side(shape, np.array([0.0, 0.0]), RADIUS)[3] == pytest.approx(0.048)
    index, side, along, distance = nearest_side(shape, np.array([0.08, 0.01]), RADIUS)
    assert (index, side) == (0, 3) and along == pytest.approx(0.07)
    assert distance == pytest.approx(0.008)
    index, side, along, distance = nearest_side(shape, np.array([-0.03, -0.05]), RADIUS)
    assert (index, side) == (0, 0) and along == pytest.approx(0.07) and distance == 0.0
    pack = joined_shape(bag(0.10), bag(0.10), 0.002)
    (lo, hi), _ = pack.compartment_bounds
    index, side, _, distance = nearest_side(pack, np.array([hi - 0.02, 0.0]), RADIUS)
    assert (index, side) == (0, 3) and distance == pytest.approx(0.008)  # the seam
    assert nearest_side(pack, np.array([hi + 0.001, 0.0]), RADIUS)[0] == -1


def test_the_border_varies_along_the_outline_piece_by_piece():
    shape = bag()
    borders = draw_borders(shape, 0.01, np.random.default_rng(0))
    assert [len(side) for side in borders[0]] == [7, 7, 4, 4]  # 20 cm and 12 cm sides
    checked = 0
    for piece, width in enumerate(borders[0][0]):  # side 0: y = -6 cm, along x
        x = -0.1 + (piece + 0.5) * BORDER_PIECE
        inside = np.array([x, -0.06 + RADIUS + width * 0.9])
        outside = np.array([x, -0.06 + RADIUS + width * 1.1])
        if any(nearest_side(shape, p, RADIUS)[1] != 0 for p in (inside, outside)):
            continue  # nearer another side
        assert in_border(shape, borders, inside, RADIUS)
        assert not in_border(shape, borders, outside, RADIUS)
        checked += 1
    assert checked >= 3


@pytest.mark.parametrize("distance", [0.0, 0.005, 0.02])
def test_the_share_of_bags_whose_border_a_lip_reaches_follows_the_formula(distance):
    """Over 4000 drawn bags, a lip `distance` from the outline leaks exp(-d / length)."""
    length, shape = 0.01, bag()
    centre = np.array([0.0, shape.width / 2 - RADIUS - distance])
    rng = np.random.default_rng(7)
    share = np.mean([in_border(shape, draw_borders(shape, length, rng), centre, RADIUS)
                     for _ in range(4000)])
    expected = edge_leak_probability(distance, length)
    assert abs(share - expected) < 3 * math.sqrt(expected * (1 - expected) / 4000) + 1e-9
    assert edge_leak_probability(distance, 0.0) == 0.0


def flat_rim(z=0.1):
    angles = np.linspace(0, 2 * math.pi, 16, endpoint=False)
    rim = np.column_stack([RADIUS * np.cos(angles), RADIUS * np.sin(angles), np.full(16, z)])
    return rim, np.full(16, 5), np.array([[0.0, 0.0, z]])


def place(centre, creases=None, border=0.0):
    """A lip on `bag()`, whose border is `border` wide all round."""
    none = Creases(np.zeros((0, 2)), np.zeros((0, 2)))
    borders = [[np.full(8, border) for _ in range(4)]]
    return LipPlace(np.array(centre), bag(), creases or none, borders)


def verdict(leaks, where):
    rim, bodies, interior = flat_rim()
    return cup_verdict(rim, bodies, interior, 0.0, RADIUS, CellConfig().seal, leaks,
                       lambda body: where)


def test_one_verdict_geometry_then_tote_then_crease_then_edge():
    across = Creases(np.array([[-0.05, 0.0]]), np.array([[0.05, 0.0]]))
    both = Leaks(film_crease_density=10.0, edge_leak_length=0.01)
    assert verdict(both, place([0.0, 0.0])).reason == "sealed"  # away from crease and edge
    assert verdict(both, None).reason == "on_tote"
    assert verdict(both, place([0.0, 0.0], across)).reason == "crease"
    assert verdict(both, place([0.0, 0.0], across, border=1.0)).reason == "crease"
    assert verdict(both, place([0.08, 0.0], border=0.01)).reason == "edge"  # 8 mm < 10 mm
    assert verdict(both, place([0.08, 0.0], border=0.005)).sealed  # 8 mm > 5 mm
    assert verdict(Leaks(0.0, 0.0), place([0.08, 0.0], across, border=1.0)).sealed  # a cell without
    rim, bodies, interior = flat_rim()
    bodies[3] = 6  # two bodies under the rim: the geometry decides first
    asked = []
    result = cup_verdict(rim, bodies, interior, 0.0, RADIUS, CellConfig().seal, both,
                         lambda body: asked.append(body))
    assert result.reason == "two_bodies" and not asked


@pytest.mark.parametrize("leaks, words", [
    ({"film_crease_density": -1.0}, "film_crease_density"),
    ({"film_crease_density": float("nan")}, "film_crease_density"),
    ({"edge_leak_length": -0.001}, "edge_leak_length"),
    ({"edge_leak_length": EDGE_LEAK_MAX * 2}, "edge_leak_length"),
])
def test_bad_leaks_are_refused_naming_the_field(leaks, words):
    from picksim.errors import UsageError
    with pytest.raises(UsageError, match=words):
        CellConfig.from_dict({"leaks": leaks})


def test_a_cell_file_round_trips_and_unknown_keys_are_named(tmp_path):
    from picksim.errors import UsageError
    cell = CellConfig(cup_force=20.0, leaks=Leaks(edge_leak_length=0.01))
    assert CellConfig.from_dict(cell.to_dict()) == cell
    path = tmp_path / "cell.json"
    path.write_text('{"leaks": {"edge_leak": 0.01}}')
    with pytest.raises(UsageError, match="edge_leak"):
        CellConfig.load(path)
