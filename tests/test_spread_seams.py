"""The seam kinds of lab.seams, on hand-made label maps."""

import numpy as np
import pytest
from lab import seams


def three_bags():
    """Bag 1 long along x; bag 2 after it along x (1 px gap); bag 3 beside it along y."""
    parts = np.zeros((64, 128), int)
    parts[10:30, 10:60] = 1
    parts[10:30, 61:111] = 2
    parts[31:51, 10:60] = 3
    return parts


def test_a_bag_along_the_long_axis_is_end_to_end_and_one_across_it_side_by_side():
    parts = three_bags()
    assert seams.lie_end_to_end(parts == 1, parts == 2)
    assert not seams.lie_end_to_end(parts == 1, parts == 3)


def test_seams_are_told_apart_by_item_height_and_direction():
    parts = three_bags()
    flat = np.zeros(parts.shape)
    places = seams.seam_pixels(parts, flat, {1: 1, 2: 2, 3: 3})
    assert places["flush_end"][10:30, 58:63].any() and places["flush_side"][28:33, 10:60].any()
    assert not places["seal"].any() and not places["step"].any()
    packed = seams.seam_pixels(parts, flat, {1: 1, 2: 1, 3: 3})  # 1 and 2 one pack
    assert packed["seal"][10:30, 58:63].any() and not packed["flush_end"].any()
    raised = flat.copy()
    raised[parts == 3] = 0.03
    stepped = seams.seam_pixels(parts, raised, {1: 1, 2: 2, 3: 3})
    assert stepped["step"][28:33, 10:60].any() and not stepped["flush_side"].any()


def test_split_map_marks_the_boundary_between_two_masks_and_not_inside_them():
    masks = np.zeros((2, 20, 40), bool)
    masks[0, 5:15, 5:20] = True
    masks[1, 5:15, 20:35] = True
    split = seams.split_map(masks, np.array([0.9, 0.8]))
    assert split[10, 19] and split[10, 20]
    assert not split[10, 12] and not split[10, 28]
    merged = seams.split_map(masks[:1] | masks[1:], np.array([0.9]))
    assert not merged[10, 19] and not merged[10, 20]


def test_seam_between_two_items_names_its_kind_and_marks_both_sides():
    parts = three_bags()
    flat = np.zeros(parts.shape)
    items = {1: 1, 2: 2, 3: 3}
    kind, seam = seams.seam_between(parts, flat, items, 1, 2)
    assert kind == "flush_end" and seam[10:30, 58:60].any() and seam[10:30, 61:63].any()
    assert not seam[:, :50].any() and not seam[31:].any()
    assert seams.seam_between(parts, flat, items, 3, 1)[0] == "flush_side"
    kind, seam = seams.seam_between(parts, flat, items, 2, 3)
    assert kind == "apart" and not seam.any()


def test_seam_between_a_pack_and_a_bag_takes_its_longest_seam():
    parts = three_bags()  # 1 and 3 one pack; bag 2 touches compartment 1 end to end only
    kind, _ = seams.seam_between(parts, np.zeros(parts.shape), {1: 1, 2: 2, 3: 1}, 1, 2)
    assert kind == "flush_end"
    raised = np.zeros(parts.shape)
    raised[parts == 2] = 0.03
    assert seams.seam_between(parts, raised, {1: 1, 2: 2, 3: 1}, 2, 1)[0] == "step"


def test_touching_pairs_lists_each_pair_once_with_its_kind():
    parts = three_bags()
    pairs = seams.touching_pairs(parts, np.zeros(parts.shape), {1: 1, 2: 2, 3: 3})
    assert pairs == [(1, 2, "flush_end"), (1, 3, "flush_side")]


def test_a_mask_merges_two_regions_only_when_it_covers_enough_of_each():
    parts = three_bags()
    one, other = parts == 1, parts == 2
    both = (one | other)[None]
    assert seams.merged_by(both, one, other)
    sliver = one[None] | (other & (np.arange(128) < 64))[None]  # 3 of bag 2's 50 columns
    assert not seams.merged_by(sliver, one, other)
    assert not seams.merged_by(np.stack([one, other]), one, other)
    assert not seams.merged_by(np.zeros((0, *parts.shape), bool), one, other)


def test_each_touching_pair_says_which_mask_sets_join_it_and_how_many_samples_do():
    parts = np.zeros((64, 128), int)
    parts[10:30, 10:60] = 1
    parts[10:30, 61:111] = 2  # end to end with 1
    parts[31:51, 10:60] = 3  # beside 1
    parts[52:55, 10:20] = 4  # beside 3, but too small to count
    one_per_bag = np.stack([parts == i for i in (1, 2, 3)])
    merged = np.stack([(parts == 1) | (parts == 2), parts == 3])
    rows = seams.pair_merges(parts, np.zeros(parts.shape), {i: i for i in range(1, 5)},
                             200, {"a": merged, "b": one_per_bag},
                             [merged, one_per_bag, one_per_bag, one_per_bag])
    assert [r["kind"] for r in rows] == ["flush_end", "flush_side"]
    assert rows[0]["a"] and not rows[0]["b"] and rows[0]["samples"] == pytest.approx(0.25)
    assert not rows[1]["a"] and not rows[1]["b"] and rows[1]["samples"] == 0.0


def test_pairs_without_samples_name_only_the_mask_sets():
    parts = np.zeros((40, 128), int)
    parts[10:30, 10:60] = 1
    parts[10:30, 61:111] = 2
    merged = np.stack([parts > 0])
    rows = seams.pair_merges(parts, np.zeros(parts.shape), {1: 1, 2: 2}, 200, {"m": merged})
    assert rows == [{"kind": "flush_end", "m": True}]




def test_seam_cells_name_the_cells_of_a_grid_each_seam_falls_in():
    parts = three_bags()  # the end-to-end seam at columns 58-62, rows 10-29
    rows = seams.seam_cells(parts, np.zeros(parts.shape), {1: 1, 2: 2, 3: 3}, 32)
    assert [kind for kind, _ in rows] == ["flush_end", "flush_side"]
    assert rows[0][1] == {(0, 1)}  # columns 58-62 all in cell column 1 (32-63)
    assert rows[1][1] == {(0, 0), (0, 1)}  # rows 29 and 31, columns 10-59
    fine = seams.seam_cells(parts, np.zeros(parts.shape), {1: 1, 2: 2, 3: 3}, 16)
    assert fine[0][1] == {(0, 3), (1, 3)}  # rows 10-29 cross the row boundary at 16
