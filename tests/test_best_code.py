"""experiments/best_code.py's boxes, ceiling and tables on hand-made cases."""

import importlib.util

import numpy as np
import pytest

from picksim.provenance import ROOT

spec = importlib.util.spec_from_file_location("best_code", ROOT / "experiments" / "best_code.py")
best = importlib.util.module_from_spec(spec)
spec.loader.exec_module(best)


def test_the_deciding_boxes_are_each_compartment_and_each_touching_pair_s_union():
    parts = np.zeros((40, 100), int)
    parts[5:15, 10:30] = 1
    parts[5:15, 31:60] = 2
    parts[20:30, 10:30] = 3
    boxes = best.deciding_boxes(parts, [(1, 2, "flush_end"), (1, 3, "step")])
    assert boxes.tolist() == [[10, 5, 30, 15], [31, 5, 60, 15], [10, 20, 30, 30],
                              [10, 5, 60, 15], [10, 5, 30, 30]]
    assert best.deciding_boxes(np.zeros((4, 4), int), []).shape == (0, 4)


@pytest.mark.parametrize("kinds, right", [(["seal", "seal", "flush_end"], 2),
                                          (["flush_end"] * 3, 3), ([], 0),
                                          (["seal", "flush_end"], 1)])
def test_one_choice_for_a_whole_tote_gets_its_majority_right(kinds, right):
    assert best.one_choice_right(kinds) == right


def test_seal_looking_pairs_are_right_where_seals_join_and_gaps_do_not():
    pairs = {"seal": {"pairs": 4, "c": 0.75}, "flush_end": {"pairs": 6, "c": 0.5}}
    assert best.seal_looking_right(pairs, "c") == pytest.approx((3 + 3) / 10)


def test_the_tables_name_every_code_and_leave_an_empty_kind_blank():
    codes = {c: 0.5 for c in best.CODES}
    result = {"images": 2, "split": "val", "steps": 5, "lr": 0.1, "command": "c",
              "commit": "abc", "machine": "m", "weights": "w.pt",
              "pairs": {"seal": {"pairs": 2, **codes}, "flush_end": {"pairs": 2, **codes},
                        "flush_side": {"pairs": 1, **codes},
                        "step": {"pairs": 0, **{c: None for c in best.CODES}}},
              "search": {"loss_prior_mean": 2.0, "loss_best_code": 1.5,
                         "moved_prior_sigmas": 3.0},
              "seal_looking_pairs": 4, "one_choice_ceiling": 0.75,
              "by_seal_looking_pairs": best.by_seal_looking(
                  [{"seal_looking": 4, "one_choice": 3, **{c: 2 for c in best.CODES}}])}
    text = best.markdown(result)
    assert "| across a height step | 0 |  |  |  |" in text
    assert "best code 50%" in text and "at most 75%" in text and "1.500" in text
    assert "| 3-4 | 1 | 4 | 0.50 | 0.50 | 0.50 | 0.75 |" in text and "| 7+ | 0 | 0 |" in text


def test_totes_are_binned_by_their_seal_looking_pairs_and_empty_bins_stay_empty():
    totes = [{"seal_looking": 1, "one_choice": 1, "prior_mean": 1, "posterior_mean": 0,
              "best_code": 1},
             {"seal_looking": 2, "one_choice": 1, "prior_mean": 0, "posterior_mean": 1,
              "best_code": 2},
             {"seal_looking": 8, "one_choice": 5, "prior_mean": 4, "posterior_mean": 4,
              "best_code": 6},
             {"seal_looking": 0, "one_choice": 0, "prior_mean": 0, "posterior_mean": 0,
              "best_code": 0}]
    rows = best.by_seal_looking(totes)
    assert [(r["totes"], r["pairs"]) for r in rows] == [(2, 3), (0, 0), (0, 0), (1, 8)]
    assert rows[0]["best_code"] == 1.0 and rows[0]["posterior_mean"] == pytest.approx(1 / 3)
    assert rows[1]["best_code"] is None and rows[3]["one_choice"] == pytest.approx(5 / 8)
