"""Training from a data set on disk, resumable at any checkpoint, seeded batch by batch.

Batch t (its images, flips, transposition and torch's sampling) follows from (seed, t)
alone, so a resumed run repeats exactly what an uninterrupted one would do. The output
folder holds `train.jsonl` (one record per logged step, and one `val` record per latent
check), `last.pt` (model, optimiser and step, written every few minutes and at the end)
and `model.pt` (the model checkpoint that `picksim run` loads).

Latent-MaskRCNN adds beta * KL(q || p) to the MaskRCNN loss. beta is 0 until `kl_start`,
then ramps linearly to `kl_weight` over `kl_ramp` steps (0: the reference recipe's second
stage, a small constant switched on at once). Because the first probe saw the latent
collapse, every `val_every` steps the trainer draws samples on validation scenes and logs
how much they differ.

`prior_only` is a stage after those: every weight but the prior's frozen (the prior
may start new, as when a placed prior replaces the pooled one), the loss
KL(sg(q) || p) alone, with no decoding. For scenes whose image cannot tell their
posteriors apart its optimum is the moment match, the mean of their posterior means and a
spread that covers them: what lets samples disagree where the image cannot decide. After
joint training the prior fell short of it (experiments/results/README.md, "How far a prior
draw moves the masks": its draws spread 0.21 of the step between two kinds' codes, 0.58
after 800 steps of this stage).
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from segmentation.checkpoint import KINDS, CheckpointError, read, save
from segmentation.data import DataError, ToteDataset
from segmentation.heap import keep_freed_memory
from segmentation.inference import draw_samples, sample_generator
from segmentation.maskrcnn import ModelConfig, image_tensor
from segmentation.metrics import sample_diversity
from segmentation.usage import posterior_usage

ACTIVE_NATS = 0.01  # a latent dimension whose mean KL exceeds this carries information


OPTIMISERS = ("adamw", "sgd")


@dataclass(frozen=True)
class TrainConfig:
    iters: int = 2000
    batch: int = 4
    lr: float = 1e-3
    weight_decay: float = 1e-4
    # "sgd": the reference recipe's SGD with momentum, no weight decay on norm layers (its
    # framework's default); "adamw": this project's earlier recipes.
    optimiser: str = "adamw"
    momentum: float = 0.9  # "sgd" only
    warmup: int = 0  # steps over which the learning rate rises linearly from lr / 1000
    keep_every: int = 0  # > 0: a model checkpoint kept every this many steps (steps/)
    seed: int = 0
    threads: int | None = None  # torch threads; None leaves torch's default
    checkpoint_minutes: float = 5.0
    log_every: int = 10
    # Latent-MaskRCNN only.
    kl_weight: float = 1e-5  # the reference's constant for the learned prior on polybags
    kl_start: int = 0  # steps with beta = 0 (the first stage)
    kl_ramp: int = 0  # steps over which beta rises to kl_weight; 0 = at once
    posterior_share: float = 0.5  # images decoded from a posterior sample, not the prior mean
    # KL balancing: a weight on KL(sg(q) || p), which trains only the prior, on top of beta's
    # KL(q || p), which also pulls the posterior toward the prior and so empties z at a weight
    # the prior would need (1e-3 collapsed it: docs/HISTORY.md). 0: the
    # reference recipe.
    prior_kl_weight: float = 0.0
    prior_only: bool = False  # train the prior alone on KL(sg(q) || p), the rest frozen
    val_every: int = 200  # steps between sample-diversity checks (0: never)
    val_images: int = 8
    val_samples: int = 8


def learning_rate(step: int, config: TrainConfig) -> float:
    """The learning rate at `step` (0-based): a linear warm-up from lr / 1000 over
    `warmup` steps (the reference framework's warm-up factor), then lr."""
    if step >= config.warmup:
        return config.lr
    factor = 1e-3
    return config.lr * (factor + (1.0 - factor) * step / config.warmup)


def make_optimiser(parameters: torch.nn.Module, config: TrainConfig) -> torch.optim.Optimizer:
    """The stage's optimiser over the module's trainable parameters. SGD leaves the norm
    layers' scales and shifts without weight decay, as the reference's framework does."""
    if config.optimiser == "adamw":
        return torch.optim.AdamW(parameters.parameters(), lr=config.lr,
                                 weight_decay=config.weight_decay)
    if config.optimiser != "sgd":
        raise ValueError(f"optimiser must be one of {', '.join(OPTIMISERS)}, "
                         f"got {config.optimiser!r}")
    norms = {id(p) for m in parameters.modules()
             if isinstance(m, torch.nn.GroupNorm | torch.nn.LayerNorm) for p in m.parameters()}
    decayed = [p for p in parameters.parameters() if id(p) not in norms]
    plain = [p for p in parameters.parameters() if id(p) in norms]
    return torch.optim.SGD([{"params": decayed, "weight_decay": config.weight_decay},
                            {"params": plain, "weight_decay": 0.0}],
                           lr=config.lr, momentum=config.momentum)


def kl_beta(step: int, config: TrainConfig) -> float:
    """The KL weight at `step` (0-based)."""
    if step < config.kl_start:
        return 0.0
    if config.kl_ramp <= 0:
        return config.kl_weight
    return config.kl_weight * min(1.0, (step - config.kl_start + 1) / config.kl_ramp)


def batch_plan(seed: int, step: int, size: int, batch: int
               ) -> tuple[list[tuple[int, bool, bool]], bool]:
    """(image index, horizontal flip, vertical flip) of every image of batch `step`, and
    whether the batch is transposed (one choice per batch keeps its images one shape)."""
    rng = np.random.default_rng([seed, step])
    indices = rng.choice(size, size=min(batch, size), replace=False)
    flips = rng.random((len(indices), 2)) < 0.5
    transpose = bool(rng.random() < 0.5)
    return ([(int(i), bool(h), bool(v)) for i, (h, v) in zip(indices, flips, strict=True)],
            transpose)


def _truncate_log(path: Path, step: int) -> None:
    """Keep the log records up to the checkpoint a run resumes from (a killed run may have
    logged steps after its last checkpoint; they are done again and logged again)."""
    if not path.exists():
        return
    kept = []
    for line in path.read_text().splitlines():
        try:
            if json.loads(line)["step"] <= step:
                kept.append(line)
        except (json.JSONDecodeError, KeyError, TypeError):
            continue  # a torn last line
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text("".join(line + "\n" for line in kept))
    tmp.replace(path)


def initialise(model: torch.nn.Module, path: Path) -> dict[str, int]:
    """Copy every weight of checkpoint `path` whose name and shape fit `model` (a MaskRCNN
    starts a latent model's decoder; a probe of another size starts what it shares)."""
    source = read(path)["state_dict"]
    own = model.state_dict()
    fitting = {n: t.float() if t.is_floating_point() else t for n, t in source.items()
               if n in own and own[n].shape == t.shape}
    if not fitting:
        raise CheckpointError(f"{path} shares no weights with this model")
    model.load_state_dict(fitting, strict=False)
    return {"initialised": len(fitting), "left_new": len(own) - len(fitting),
            "left_new_in_prior": sum(n.startswith("prior.") and n not in fitting for n in own),
            "ignored": len(source) - len(fitting)}


@torch.no_grad()
def latent_check(model: torch.nn.Module, dataset: ToteDataset, config: TrainConfig,
                 ) -> dict[str, Any]:
    """How much the latent matters on validation scenes: diversity of k prior samples (mean
    pairwise instance-set distance), spread of the instance count, prior sigma, and whether
    the decoder uses z at all (`posterior_usage`: diversity alone can be noise)."""
    model.eval()
    diversities, count_std, sigmas = [], [], []
    for index in range(min(config.val_images, len(dataset))):
        color, height = dataset.arrays(index)
        image = image_tensor(color, height)
        sets = [s.masks for s in draw_samples(model, image, config.val_samples,
                                              sample_generator(config.seed, color, height))]
        diversities.append(sample_diversity(sets))
        count_std.append(float(np.std([len(m) for m in sets])))
        features = model.backbone(model.transform([image])[0].tensors)
        sigmas.append(float((0.5 * model.prior(features)[1]).exp().mean()))
    usage = posterior_usage(model, dataset, config.val_images)
    model.train()
    return {"diversity": float(np.mean(diversities)), "count_std": float(np.mean(count_std)),
            "prior_sigma": float(np.mean(sigmas)), "usage": usage}


def train(kind: str, data: Path, out: Path, config: TrainConfig = TrainConfig(),
          init: Path | None = None, resume: bool = False, progress: bool = True,
          model_config: ModelConfig | None = None, recipe: dict | None = None) -> Path:
    """Train (or go on training) a model; returns the path of model.pt. `model_config`
    (default: the kind's defaults) must be the same when resuming; `recipe` (its name,
    version and stage) is written into the checkpoint's metadata."""
    if kind not in KINDS:
        raise ValueError(f"unknown model kind {kind!r}")
    if config.threads:
        torch.set_num_threads(config.threads)
    keep_freed_memory()
    dataset = ToteDataset(data, "train")
    latent = kind == "latent"
    val = None
    if latent and config.val_every > 0:
        try:
            val = ToteDataset(data, "val")
        except DataError:
            val = None  # no validation split: no diversity checks
    out.mkdir(parents=True, exist_ok=True)
    config_class, builder = KINDS[kind]
    model_config = model_config or config_class()
    torch.manual_seed(config.seed)
    model = builder(model_config)
    if latent:
        model.posterior_share = config.posterior_share
    started_from = initialise(model, init) if init is not None else None
    if config.prior_only and not latent:
        raise ValueError("prior_only trains a latent model's prior; MaskRCNN has none")
    if config.prior_only and (started_from is None or started_from["left_new"]
                              > started_from["left_new_in_prior"]):
        raise CheckpointError(f"the prior stage fits a prior to a whole trained model; "
                              f"{init} does not fill this one")
    trained = model.prior if config.prior_only else model
    optimiser = make_optimiser(trained, config)
    start_step = 0
    last = out / "last.pt"
    if resume and last.exists():
        try:
            state = torch.load(last, map_location="cpu", weights_only=True)
            model.load_state_dict(state["model"])
            optimiser.load_state_dict(state["optimiser"])
            start_step = int(state["step"])
        except (RuntimeError, KeyError, EOFError) as exc:
            raise CheckpointError(f"{last} cannot be resumed from ({type(exc).__name__})") from None
    model.train()

    def meta(step: int) -> dict[str, Any]:
        """What a model checkpoint of this run records about how it was made."""
        doc = {"iterations": step, "data": str(data), "train_config": dataclasses.asdict(config)}
        if started_from is not None:
            doc["init"] = {"checkpoint": str(init), **started_from}
        if recipe is not None:
            doc["recipe"] = recipe
        return doc

    _truncate_log(out / "train.jsonl", start_step)
    log = open(out / "train.jsonl", "a")
    saved_at = time.monotonic()

    def checkpoint(step: int) -> None:
        tmp = last.with_name(".last.pt.tmp")
        torch.save({"model": model.state_dict(), "optimiser": optimiser.state_dict(),
                    "step": step, "config": dataclasses.asdict(config)}, tmp)
        tmp.replace(last)

    def keep(step: int) -> None:
        """steps/model-STEP.pt: the model as `picksim run --weights` and the curve read it."""
        (out / "steps").mkdir(exist_ok=True)
        save(out / "steps" / f"model-{step}.pt", kind, model_config, model,
             {**meta(step), "kept_at": step})

    def write(record: dict[str, Any]) -> None:
        log.write(json.dumps(record) + "\n")
        log.flush()

    begin = time.monotonic()
    with log, tqdm(total=config.iters, initial=start_step, unit="it", disable=not progress) as bar:
        for step in range(start_step, config.iters):
            # Mask R-CNN samples anchors and RoIs from torch's global generator: seed it per
            # step, so that a resumed run repeats an uninterrupted one exactly.
            torch.manual_seed(int(np.random.SeedSequence([config.seed, step]).generate_state(1)[0]))
            plan, transpose = batch_plan(config.seed, step, len(dataset), config.batch)
            images, targets = zip(*(dataset.load(i, (h, v), transpose) for i, h, v in plan),
                                  strict=True)
            if config.prior_only:
                outputs = model.prior_fit_loss(list(images), list(targets))
                losses, beta, loss = {}, 0.0, outputs["kl_prior"]
            else:
                outputs = model(list(images), list(targets))
                losses = {k: v for k, v in outputs.items() if k.startswith("loss_")}
                loss = sum(losses.values())
                beta = kl_beta(step, config) if latent else 0.0
                if latent:
                    loss = loss + beta * outputs["kl"]
                    if config.prior_kl_weight > 0:
                        loss = loss + config.prior_kl_weight * outputs["kl_prior"]
            lr = learning_rate(step, config)
            for group in optimiser.param_groups:
                group["lr"] = lr
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            bar.update()
            if (step + 1) % config.log_every == 0 or step + 1 == config.iters:
                record = {"step": step + 1, "loss": float(loss.detach()),
                          **{k: float(v.detach()) for k, v in losses.items()},
                          "lr": lr, "seconds": time.monotonic() - begin}
                if latent:
                    record.update(kl=float(outputs["kl"].detach()), beta=beta,
                                  kl_dims_active=int((outputs["kl_per_dim"] > ACTIVE_NATS).sum()))
                write(record)
            if val is not None and ((step + 1) % config.val_every == 0 or step + 1 == config.iters):
                write({"step": step + 1, "val": latent_check(model, val, config),
                       "kl_per_dim": [round(float(v), 4) for v in outputs["kl_per_dim"]]})
            if config.keep_every and (step + 1) % config.keep_every == 0:
                keep(step + 1)
                checkpoint(step + 1)  # a kept step is also where a resumed run starts
                saved_at = time.monotonic()
            elif time.monotonic() - saved_at > 60 * config.checkpoint_minutes:
                checkpoint(step + 1)
                saved_at = time.monotonic()
    checkpoint(config.iters)
    final = out / "model.pt"
    save(final, kind, model_config, model, meta(config.iters))
    return final
