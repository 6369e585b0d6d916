import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from picksim.config import SceneConfig
from picksim.sim.dataset import generate
from segmentation.checkpoint import CheckpointError, load
from segmentation.data import DataError, ToteDataset
from segmentation.latent_placed import PlacedPrior, with_placed_prior
from segmentation.train import (
    TrainConfig,
    batch_plan,
    kl_beta,
    learning_rate,
    make_optimiser,
    train,
)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    out = tmp_path_factory.mktemp("data")
    generate(out, 3, "train=2,val=1", seed=1, config=SceneConfig(bags_min=6, bags_max=6),
             progress=False)
    return out


def test_dataset_samples_match_the_annotations(data):
    dataset = ToteDataset(data, "train")
    image, target = dataset.load(0)
    assert image.shape == (4, 160, 240) and image[3].max() > 0.01  # height in metres
    n = len(target["masks"])
    assert n > 0 and target["boxes"].shape == (n, 4) and target["labels"].tolist() == [1] * n
    flipped, flipped_target = dataset.load(0, (True, False))
    assert torch.equal(flipped, image.flip(-1))
    assert torch.equal(flipped_target["masks"], target["masks"].flip(-1))


def test_bad_data_sets_name_the_problem(tmp_path, data):
    with pytest.raises(DataError, match="no annotations for split 'test'"):
        ToteDataset(data, "test")
    (tmp_path / "annotations").mkdir()
    (tmp_path / "annotations" / "train.json").write_text("{broken")
    with pytest.raises(DataError, match="not valid JSON"):
        ToteDataset(tmp_path, "train")


def test_batches_follow_from_seed_and_step():
    """The plan of a step depends on (seed, step) alone: the global generators a run also
    uses (numpy's, torch's, Python's) can be anywhere, as after a resume."""
    import random

    def move_the_global_generators(seed):
        np.random.seed(seed)
        torch.manual_seed(seed)
        random.seed(seed)
        np.random.random(seed)
        torch.rand(seed)

    move_the_global_generators(1)
    first = batch_plan(0, 7, 10, 4)
    move_the_global_generators(2)
    assert batch_plan(0, 7, 10, 4) == first
    assert batch_plan(0, 7, 10, 4) != batch_plan(0, 8, 10, 4)
    assert batch_plan(0, 7, 10, 4) != batch_plan(1, 7, 10, 4)
    plan, _ = batch_plan(3, 1, 10, 4)
    assert len({i for i, _, _ in plan}) == 4
    assert {batch_plan(0, step, 10, 4)[1] for step in range(20)} == {False, True}


def test_transposed_samples_are_the_transposed_scene(data):
    dataset = ToteDataset(data, "train")
    image, target = dataset.load(0)
    turned, turned_target = dataset.load(0, (True, False), transpose=True)
    assert turned.shape == (4, 240, 160)
    assert torch.equal(turned, image.transpose(1, 2).flip(-1))
    assert torch.equal(turned_target["masks"], target["masks"].transpose(1, 2).flip(-1))
    box = target["boxes"][0]  # x0, y0, x1, y1 -> transposed, then flipped in x
    assert turned_target["boxes"][0].tolist() == [160 - box[3], box[0], 160 - box[1], box[2]]


def test_kl_schedule():
    two_stage = TrainConfig(kl_weight=1e-5, kl_start=100)
    assert kl_beta(99, two_stage) == 0.0 and kl_beta(100, two_stage) == 1e-5
    ramp = TrainConfig(kl_weight=1e-3, kl_start=10, kl_ramp=10)
    assert kl_beta(9, ramp) == 0.0 and kl_beta(14, ramp) == pytest.approx(5e-4)
    assert kl_beta(19, ramp) == pytest.approx(1e-3) and kl_beta(500, ramp) == pytest.approx(1e-3)


def test_the_warm_up_rises_linearly_from_a_thousandth():
    config = TrainConfig(lr=0.01, warmup=100)
    assert learning_rate(0, config) == pytest.approx(1e-5)
    assert learning_rate(50, config) == pytest.approx(0.01 * (1e-3 + 0.999 * 0.5))
    assert learning_rate(100, config) == learning_rate(5000, config) == 0.01
    assert learning_rate(0, TrainConfig(lr=0.01)) == 0.01  # no warm-up


def test_sgd_spares_the_norm_layers_weight_decay():
    model = torch.nn.Sequential(torch.nn.Conv2d(2, 4, 1), torch.nn.GroupNorm(2, 4))
    sgd = make_optimiser(model, TrainConfig(optimiser="sgd", lr=0.1, weight_decay=0.5))
    assert isinstance(sgd, torch.optim.SGD)
    decayed, plain = sgd.param_groups
    assert {id(p) for p in plain["params"]} == {id(p) for p in model[1].parameters()}
    assert decayed["weight_decay"] == 0.5 and plain["weight_decay"] == 0.0
    assert decayed["momentum"] == 0.9
    assert isinstance(make_optimiser(model, TrainConfig()), torch.optim.AdamW)
    with pytest.raises(ValueError, match="optimiser must be one of"):
        make_optimiser(model, TrainConfig(optimiser="adam"))


@pytest.mark.slow
def test_kept_steps_load_and_a_resume_from_one_repeats_the_run(data, tmp_path):
    """SGD with a warm-up, a model kept every step: each kept model loads, and a run
    stopped at a kept step and resumed ends where an uninterrupted one does."""
    config = TrainConfig(iters=3, batch=2, optimiser="sgd", lr=0.002, warmup=2, keep_every=1,
                         log_every=1)
    straight = train("maskrcnn", data, tmp_path / "a", config, progress=False)
    kept = sorted(p.name for p in (tmp_path / "a" / "steps").iterdir())
    assert kept == ["model-1.pt", "model-2.pt", "model-3.pt"]
    assert load(tmp_path / "a" / "steps" / "model-2.pt", "maskrcnn")[2]["kept_at"] == 2
    log = [json.loads(x) for x in (tmp_path / "a" / "train.jsonl").read_text().splitlines()]
    assert [r["lr"] for r in log] == pytest.approx([2e-6, 0.002 * (1e-3 + 0.999 / 2), 0.002])
    train("maskrcnn", data, tmp_path / "b", dataclasses.replace(config, iters=2),
          progress=False)
    resumed = train("maskrcnn", data, tmp_path / "b", config, resume=True, progress=False)
    a, b = load(straight, "maskrcnn")[0], load(resumed, "maskrcnn")[0]
    for (name, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        assert torch.allclose(x, y, atol=1e-6), name


@pytest.mark.slow
def test_training_resumes_where_it_stopped(data, tmp_path):
    config = TrainConfig(iters=2, batch=2, log_every=1)
    train("maskrcnn", data, tmp_path / "a", config, progress=False)
    longer = TrainConfig(iters=3, batch=2, log_every=1)
    with open(tmp_path / "a" / "train.jsonl", "a") as log:  # logged after the checkpoint
        log.write(json.dumps({"step": 3, "loss": 9.9}) + "\n" + '{"step": 4, "lo')
    path = train("maskrcnn", data, tmp_path / "a", longer, resume=True, progress=False)
    log = [json.loads(line) for line in (tmp_path / "a" / "train.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [1, 2, 3]
    model, _, meta = load(path, "maskrcnn")
    assert meta["iterations"] == 3
    straight = train("maskrcnn", data, tmp_path / "b", longer, progress=False)
    a, _, _ = load(path, "maskrcnn")
    b, _, _ = load(straight, "maskrcnn")
    for (name, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        assert torch.allclose(x.float(), y.float(), atol=1e-5), name


def test_train_command_errors(tmp_path, data):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "picksim.cli", "train", *args],
                              capture_output=True, text=True)
    missing = run("--model", "maskrcnn", "--data", str(tmp_path / "none"),
                  "--init", "assets/weights/maskrcnn.pt")
    assert missing.returncode == 2 and "no annotations for split 'train'" in missing.stderr
    init = run("--model", "latent", "--data", str(data), "--init", str(tmp_path / "x.pt"),
               "--out", str(tmp_path / "out"))
    assert init.returncode == 2 and "x.pt does not exist" in init.stderr
    both = run("--model", "latent", "--recipe", "r.json", "--data", str(data))
    assert both.returncode == 2 and "--model NAME (a shipped recipe) or --recipe" in both.stderr
    steps = run("--model", "maskrcnn", "--data", str(data), "--iters", "0")
    assert steps.returncode == 2 and "iters and batch must be at least 1" in steps.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_latent_training_logs_kl_and_sample_diversity(data, tmp_path):
    first = train("maskrcnn", data, tmp_path / "m", TrainConfig(iters=1, batch=2),
                  progress=False)
    config = TrainConfig(iters=2, batch=2, log_every=1, val_every=2, val_images=1,
                         val_samples=2, kl_start=1)
    path = train("latent", data, tmp_path / "l", config, init=first, progress=False)
    log = [json.loads(line) for line in (tmp_path / "l" / "train.jsonl").read_text().splitlines()]
    steps = [r for r in log if "loss" in r]
    assert [r["beta"] for r in steps] == [0.0, config.kl_weight]
    assert all(r["kl"] > 0 and 0 <= r["kl_dims_active"] <= 64 for r in steps)
    checks = [r for r in log if "val" in r]
    assert len(checks) == 1 and set(checks[0]["val"]) == {"diversity", "count_std",
                                                          "prior_sigma", "usage"}
    assert checks[0]["val"]["usage"]["images"] == 1  # one val scene: its own other, no gap
    assert checks[0]["val"]["usage"]["own_minus_other"] == 0
    model, _, meta = load(path, "latent")
    assert meta["init"]["initialised"] > 0 and meta["init"]["ignored"] == 0


@pytest.mark.slow
def test_the_prior_stage_changes_the_prior_and_nothing_else(data, tmp_path):
    first = train("maskrcnn", data, tmp_path / "m", TrainConfig(iters=1, batch=2),
                  progress=False)
    with pytest.raises(CheckpointError, match="does not fill this one"):
        train("latent", data, tmp_path / "p0", TrainConfig(iters=1, prior_only=True),
              init=first, progress=False)
    whole = train("latent", data, tmp_path / "l", TrainConfig(iters=1, batch=2, val_every=0),
                  init=first, progress=False)
    config = TrainConfig(iters=3, batch=2, log_every=1, val_every=0, prior_only=True, lr=1e-2)
    fitted = train("latent", data, tmp_path / "p", config, init=whole, progress=False)
    before, _, _ = load(whole, "latent")
    after, _, meta = load(fitted, "latent")
    assert meta["train_config"]["prior_only"]
    changed = {name for (name, x), (_, y) in zip(before.state_dict().items(),
                                                 after.state_dict().items(), strict=True)
               if not torch.equal(x, y)}
    assert changed and all(name.startswith("prior.") for name in changed)
    log = [json.loads(line) for line in (tmp_path / "p" / "train.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [1, 2, 3] and all(r["loss"] == r["kl"] for r in log)
    # A placed prior swapped in starts new and is the only part that differs.
    swapped = with_placed_prior(load(whole, "latent")[1])
    placed = train("latent", data, tmp_path / "q", config, init=whole, progress=False,
                   model_config=swapped)
    after, _, meta = load(placed, "latent")
    assert isinstance(after.prior, PlacedPrior) and meta["init"]["left_new_in_prior"] > 0
    kept = before.state_dict()
    assert all(torch.equal(kept[n], x) for n, x in after.state_dict().items()
               if not n.startswith("prior."))
