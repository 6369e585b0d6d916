"""experiments/cell_seams.py's counts on hand-made seams."""


import numpy as np
from experiment_script import load_script
from lab import seams

cell_seams = load_script("cell_seams")


def test_a_gap_is_shared_where_a_seal_falls_in_one_of_its_cells_and_wholly_when_in_all():
    counts = cell_seams.shared_cells([
        ("flush_end", {(0, 0), (0, 1)}),  # shares (0, 1) with the seal, not (0, 0)
        ("flush_end", {(0, 1)}),  # every cell shared
        ("flush_end", {(3, 3)}),  # alone
        ("seal", {(0, 1), (0, 2)}),
        ("seal", {(5, 5)}),
        ("flush_side", {(3, 3)}),  # other kinds do not count
    ])
    assert counts == {"gaps": 3, "gaps_sharing_a_cell": 2, "gaps_all_cells_shared": 1,
                      "seals": 2, "seals_sharing_a_cell": 1}


def test_a_seal_and_a_gap_a_cell_apart_share_the_coarse_cell_but_not_the_fine_one():
    parts = np.zeros((64, 128), int)
    parts[10:21, 2:20] = 1  # compartment of a pack ...
    parts[10:21, 21:40] = 2  # ... sealed to this one at columns 18-22
    parts[10:21, 41:63] = 3  # a separate bag, end to end at columns 38-42
    items = {1: 1, 2: 1, 3: 3}
    flat = np.zeros(parts.shape)
    coarse = cell_seams.shared_cells(seams.seam_cells(parts, flat, items, 64))
    fine = cell_seams.shared_cells(seams.seam_cells(parts, flat, items, 16))
    assert coarse["gaps_all_cells_shared"] == 1 and coarse["seals_sharing_a_cell"] == 1
    assert fine["gaps_sharing_a_cell"] == 0 and fine["seals_sharing_a_cell"] == 0


def test_no_seams_count_nothing():
    assert cell_seams.shared_cells([]) == {"gaps": 0, "gaps_sharing_a_cell": 0,
                                           "gaps_all_cells_shared": 0, "seals": 0,
                                           "seals_sharing_a_cell": 0}
