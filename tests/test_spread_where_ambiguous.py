"""experiments/spread_where_ambiguous.py's pair table on a hand-made tote."""

import importlib.util

import pytest

from picksim.provenance import ROOT

spec = importlib.util.spec_from_file_location(
    "spread_where_ambiguous", ROOT / "experiments" / "spread_where_ambiguous.py")
spread = importlib.util.module_from_spec(spec)
spec.loader.exec_module(spread)


def test_calibration_bins_pairs_by_samples_joining_and_counts_the_packs_in_each():
    looks = [(True, 1.0), (False, 1.0), (False, 15 / 16), (True, 0.5), (False, 0.0)]
    rows = spread.calibration(looks)
    assert [r["pairs"] for r in rows] == [1, 0, 0, 1, 0, 3]
    assert rows[-1]["seals"] == pytest.approx(1 / 3)
    assert rows[-1]["samples_joining"] == pytest.approx((2 + 15 / 16) / 3)
    assert rows[1]["seals"] is None and rows[0]["seals"] == 0.0
    assert rows[0]["from"] == 0.0 and rows[-1]["to"] == 1.0


def test_the_calibration_picture_is_written(tmp_path):
    rows = spread.calibration([(True, 1.0), (False, 0.0), (True, 0.5)])
    spread.calibration_figure(rows, 0.5, "t", tmp_path / "c.png")
    assert (tmp_path / "c.png").stat().st_size > 1000


def test_pairs_flipped_by_the_same_draws_are_decided_together_and_agreed_pairs_drop_out():
    a = [True, True, False, False]
    phis = spread.decided_together([a, a, [not x for x in a], [True] * 4])
    assert phis == pytest.approx([1.0, -1.0, -1.0])
    apart = spread.decided_together([[True, True, False, False], [True, False, True, False]])
    assert apart == pytest.approx([0.0])
    assert spread.decided_together([[True] * 4, [False] * 4]) == []


def test_the_tables_name_the_temperature_and_leave_out_an_empty_correlation():
    kinds = ("seal", "flush_end", "flush_side", "step")
    nan = float("nan")
    result = {"images": 2, "split": "val", "K": 16, "temperature": 4.0, "command": "c",
              "commit": "x", "machine": "m",
              "rows": {k: {"pixels": 0, "latent_split": nan, "latent_spread": nan,
                           "maskrcnn_split": nan} for k in (*kinds, "interior")},
              "bags": {k: {"bags": 0, "latent_found": nan, "latent_spread": nan,
                           "latent_kept": nan, "maskrcnn_found": nan}
                       for k in ("flush_neighbour", "other")},
              "pairs": {k: {"pairs": 0, "maskrcnn": nan, "confidence": nan, "posterior": nan,
                            "samples": nan, "samples_spread": nan} for k in kinds},
              "sure_pairs": {"packs": 1, "packs_posterior_joins": 1, "gaps": 0,
                             "gaps_posterior_joins": 0},
              "calibration": spread.calibration([(True, 1.0)]), "seal_looking_pairs": 1,
              "seal_looking_packs": 1.0,
              "joins_that_are_packs": {"maskrcnn": 0.0, "confidence": 1.0, "posterior": 1.0},
              "decided_together": {"pairs_of_pairs": 0, "mean_phi": None,
                                   "phi_quartiles": None}}
    text = spread.markdown(result, "n")
    assert "prior sigma x 4" in text and "Decided together" not in text
    assert "| 0.94 - 1.00 | 1 | 1.00 | 1.00 |" in text and "(n.png)" in text
    assert "decode joins 1 of the packs and 0 of the gaps" in text
    result["temperature"] = 1.0
    assert "sigma" not in spread.markdown(result, "n")
