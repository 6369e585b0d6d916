"""Dense grasp labels: on hand-made totes, the cups a placement opens are those the oracle
planner would open on the one top-most bag that takes most of them."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from picksim.bench.grasp_labels import (
    STRIDE,
    coarse_shape,
    cup_labels,
    placement_yaws,
    plate_masks,
    strided,
    top_items,
)
from picksim.robot.planner import PlannerConfig, best_placement, pixel_offsets
from picksim.sim.fusion import TopDownGrid

GRID = TopDownGrid(x_min=-0.3, y_max=0.2, pixel_size=0.0025, rows=160, cols=240)
NO_BAND = PlannerConfig(height_band=None)


def tote(*bags):
    """instances and height maps of rectangles (row0, row1, col0, col1, height)."""
    instances = np.zeros((GRID.rows, GRID.cols), np.int32)
    height = np.zeros((GRID.rows, GRID.cols), np.float32)
    for k, (r0, r1, c0, c1, h) in enumerate(bags, start=1):
        instances[r0:r1, c0:c1], height[r0:r1, c0:c1] = k, h
    return instances, height


def test_strided_reads_every_second_pixel_shifted_and_zero_outside():
    image = np.arange(20).reshape(4, 5)
    assert strided(image, 0, 0, (2, 3)).tolist() == [[0, 2, 4], [10, 12, 14]]
    assert strided(image, 1, 1, (2, 3)).tolist() == [[6, 8, 0], [16, 18, 0]]
    assert strided(image, -1, 0, (2, 3)).tolist() == [[0, 0, 0], [5, 7, 9]]


def test_a_roomy_bag_opens_every_cup_at_its_centre_and_none_away_from_it():
    instances, height = tote((40, 120, 60, 180, 0.03))
    labels = cup_labels(instances, height, GRID, NO_BAND)
    assert labels.shape == (12, 9, *coarse_shape(GRID))
    assert labels[0, :, 40, 60].all()  # placement at pixel (80, 120): the bag's centre
    assert not labels[:, :, 5, 5].any()  # a corner of bare floor
    # 10 px inside the bag's left edge (col 60) the left column of cups (yaw 0: 16 px to
    # the left) is off the bag; the middle one keeps its lip (5.8 px) inside
    col = 70 // STRIDE
    at_edge = labels[0, :, 40, col]
    offsets = pixel_offsets(0.0, GRID.pixel_size)
    assert at_edge.sum() == 6 and not at_edge[offsets[:, 1] < 0].any()


def test_only_top_most_bags_are_labelled():
    instances, height = tote((10, 150, 10, 110, 0.02), (10, 150, 130, 230, 0.10))
    labels = cup_labels(instances, height, GRID, NO_BAND)
    assert top_items(instances, height, NO_BAND) == [2]
    assert not labels[:, :, :, :55].any() and labels[:, :, :, 65:].any()


def test_a_placement_across_two_bags_takes_the_cups_of_the_bag_with_more():
    # two flush bags of one height meeting at column 120; a placement at column 112 keeps
    # two columns of cups on the left bag, one on the right
    instances, height = tote((20, 140, 20, 120, 0.03), (20, 140, 120, 220, 0.03))
    labels = cup_labels(instances, height, GRID, NO_BAND)
    opened = labels[0, :, 40, 56]
    cols = 112 + pixel_offsets(0.0, GRID.pixel_size)[:, 1]
    assert opened.sum() == 6 and (cols[opened] < 120).all()


def test_the_best_label_matches_the_planners_best_placement_on_one_mask():
    instances, height = tote((30, 95, 50, 120, 0.03))
    labels = cup_labels(instances, height, GRID, NO_BAND)
    counts = np.where(plate_masks(GRID, NO_BAND), labels.sum(axis=1), 0)
    planner_cups = best_placement(instances == 1, GRID, NO_BAND)[0]
    assert counts.max() <= planner_cups  # the coarse grid is a subset of the placements
    assert counts.max() >= planner_cups - 1


def test_plate_masks_keep_the_plate_off_the_walls():
    plates = plate_masks(GRID)
    assert plates.shape == (12, *coarse_shape(GRID))
    assert plates[0, 40, 60] and not plates[0, 0, 0] and not plates[0, 79, 119]
    # a turned plate reaches further: fewer placements at 45 degrees than at 0
    assert plates[6].sum() < plates[0].sum()
    assert math.isclose(placement_yaws(12)[6], math.pi / 4)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 120), st.integers(20, 60), st.integers(0, 200),
                          st.integers(20, 60), st.sampled_from([0.02, 0.03, 0.04])),
                min_size=1, max_size=4))
def test_every_placements_cups_lie_on_one_top_bag(boxes):
    bags = [(r, min(r + h, GRID.rows), c, min(c + w, GRID.cols), z) for r, h, c, w, z in boxes]
    instances, height = tote(*bags)
    labels = cup_labels(instances, height, GRID, NO_BAND)
    top = set(top_items(instances, height, NO_BAND))
    for k, yaw in enumerate(placement_yaws(12)):
        offsets = pixel_offsets(float(yaw), GRID.pixel_size)
        for r, c in zip(*np.nonzero(labels[k].any(axis=0)), strict=True):
            rows, cols = STRIDE * r + offsets[:, 0], STRIDE * c + offsets[:, 1]
            opened = labels[k, :, r, c]
            under = {int(instances[rr, cc]) for rr, cc in zip(rows[opened], cols[opened],
                                                              strict=True)}
            assert len(under) == 1 and under <= top
