"""experiments/latent_curves.py reads a training folder's latent checks and KL schedule."""

import dataclasses
import importlib.util
import json

import torch

from picksim.provenance import ROOT
from segmentation.train import TrainConfig

spec = importlib.util.spec_from_file_location("latent_curves",
                                              ROOT / "experiments" / "latent_curves.py")
curves = importlib.util.module_from_spec(spec)
spec.loader.exec_module(curves)

USAGE = {"images": 8, "loss_own_posterior": 1.0, "loss_other_posterior": 1.2,
         "loss_prior_mean": 1.1, "own_minus_other": -0.2, "own_better_share": 1.0,
         "kl_nats": 40.0, "posterior_mean_distance_in_prior_sigmas": 5.0}


def test_checks_carry_the_kl_weight_in_force_and_the_usage_gap(tmp_path):
    config = TrainConfig(iters=400, kl_start=200, kl_weight=1e-5)
    torch.save({"config": dataclasses.asdict(config)}, tmp_path / "last.pt")
    records = [{"step": 10, "loss": 1.0},
               {"step": 200, "val": {"diversity": 0.3, "prior_sigma": 1.0, "count_std": 0.1,
                                     "usage": USAGE}},
               {"step": 300, "val": {"diversity": 0.1, "prior_sigma": 0.2, "count_std": 0.1}},
               {"step": 400, "val": {"diversity": 0.2, "prior_sigma": 0.5, "count_std": 0.1,
                                     "usage": {**USAGE, "own_minus_other": 0.01}}}]
    (tmp_path / "train.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    run = curves.read_run(tmp_path)
    assert [c["step"] for c in run["checks"]] == [200, 400]  # a check without usage: older log
    assert [c["beta"] for c in run["checks"]] == [0.0, 1e-5]  # step 200 was the last with 0
    assert [c["own_minus_other"] for c in run["checks"]] == [-0.2, 0.01]
    assert "| a | 400 | 1e-05 | 40.00 |" in curves.table({"a": run})


def test_a_prior_stage_has_no_kl_weight_and_an_older_log_no_kl(tmp_path):
    config = TrainConfig(iters=400, kl_weight=1e-5, prior_only=True)
    torch.save({"config": dataclasses.asdict(config)}, tmp_path / "last.pt")
    older = {k: v for k, v in USAGE.items() if k != "kl_nats"}
    records = [{"step": 400, "val": {"diversity": 0.2, "prior_sigma": 0.5, "count_std": 0.1,
                                     "usage": older}}]
    (tmp_path / "train.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    run = curves.read_run(tmp_path)
    assert run["checks"][0]["beta"] is None and run["checks"][0]["kl_nats"] is None
    assert "| p | 400 | prior stage | - |" in curves.table({"p": run})
