"""experiments/injection_balance.py's averages and table on a tiny model."""

import dataclasses
import importlib.util

import torch
from tiny import TINY_LATENT, TinyScenes

from picksim.provenance import ROOT
from segmentation.latent_build import build_latent

spec = importlib.util.spec_from_file_location("injection_balance",
                                              ROOT / "experiments" / "injection_balance.py")
balance = importlib.util.module_from_spec(spec)
spec.loader.exec_module(balance)


def test_the_balance_is_averaged_per_code_and_level_and_tabled():
    torch.manual_seed(0)
    placed = build_latent(dataclasses.replace(TINY_LATENT, injection="placed", place_channels=2))
    measured = balance.measure(placed, TinyScenes(2, seed=1), images=5, seed=0)
    assert set(measured) == set(balance.CODES)
    row = measured["prior_draw"]["0"]
    assert set(row) == {"image_std", "tiled_std", "placed_std", "units_on", "code_switches"}
    assert 0 <= row["units_on"] <= 1 and row["tiled_std"] > 0
    plain = balance.measure(build_latent(TINY_LATENT), TinyScenes(1, seed=1), images=1, seed=0)
    result = {"images": 2, "split": "val", "command": "c", "commit": "x", "machine": "m",
              "models": {"placed": {"weights": "a.pt", "balance": measured},
                         "paper": {"weights": "b.pt", "balance": plain}}}
    text = balance.markdown(result)
    lines = [line for line in text.splitlines() if line.startswith("| paper")]
    assert len(lines) == 2 * len(plain["prior_draw"]) and all("| - |" in x for x in lines)
    assert "| placed | prior draw | 0 |" in text
