"""The global truth code of experiments/truth_code_probe.py on hand-made masks."""

import importlib.util
import math

import pytest
import torch

import segmentation.latent_truth as truth
from picksim.provenance import ROOT

spec = importlib.util.spec_from_file_location("truth_code_probe",
                                              ROOT / "experiments" / "truth_code_probe.py")
probe = importlib.util.module_from_spec(spec)
spec.loader.exec_module(probe)


def masks_of(areas, side=200):
    masks = torch.zeros(len(areas), side, side, dtype=torch.uint8)
    for k, area in enumerate(areas):
        masks[k].view(-1)[:area] = 1
    return {"masks": masks}


def test_the_tote_code_is_zero_at_the_midpoint_and_signed_by_size():
    mid = round(truth.AREA_MIDPOINT_SHARE * 200 * 200)
    code = probe.tote_area_code([masks_of([mid, mid]), masks_of([2 * mid]),
                                 masks_of([mid // 2, mid // 2])], dim=4)
    assert code.shape == (3, 4)
    assert code[0, 0] == pytest.approx(0.0, abs=2e-3)
    assert code[1, 0] == pytest.approx(probe.SCALE * math.tanh(2.0), rel=1e-4)
    assert code[2, 0] == pytest.approx(-probe.SCALE * math.tanh(2.0), rel=1e-4)
    assert not code[:, 1:].any()


def test_an_empty_tote_gets_the_midpoint_code():
    empty = {"masks": torch.zeros(0, 50, 50, dtype=torch.uint8)}
    assert probe.tote_area_code([empty], dim=2).abs().max() == 0
