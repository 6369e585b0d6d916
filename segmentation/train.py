"""Training from a data set on disk, resumable at any checkpoint, seeded batch by batch.

Batch t (its images, flips and torch's sampling) follows from (seed, t) alone, so a
resumed run repeats exactly what an uninterrupted one would do. The output folder holds
`train.jsonl` (one record per logged step), `last.pt` (model, optimiser and step, written every few
minutes and at the end) and `model.pt` (the model checkpoint that `picksim run` loads).
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from segmentation.checkpoint import CheckpointError, load, save
from segmentation.data import ToteDataset
from segmentation.maskrcnn import ModelConfig, build_maskrcnn


@dataclass(frozen=True)
class TrainConfig:
    iters: int = 2000
    batch: int = 4
    lr: float = 1e-3
    weight_decay: float = 1e-4
    seed: int = 0
    threads: int | None = None  # torch threads; None leaves torch's default
    checkpoint_minutes: float = 5.0
    log_every: int = 10


def batch_plan(seed: int, step: int, size: int, batch: int) -> list[tuple[int, bool, bool]]:
    """(image index, horizontal flip, vertical flip) of every image of batch `step`."""
    rng = np.random.default_rng([seed, step])
    indices = rng.choice(size, size=min(batch, size), replace=False)
    flips = rng.random((len(indices), 2)) < 0.5
    return [(int(i), bool(h), bool(v)) for i, (h, v) in zip(indices, flips, strict=True)]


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


def train(kind: str, data: Path, out: Path, config: TrainConfig = TrainConfig(),
          init: Path | None = None, resume: bool = False, progress: bool = True) -> Path:
    """Train (or go on training) a model; returns the path of model.pt."""
    if kind != "maskrcnn":
        raise ValueError(f"training {kind} is not part of this version (issue 4)")
    if config.threads:
        torch.set_num_threads(config.threads)
    dataset = ToteDataset(data, "train")
    out.mkdir(parents=True, exist_ok=True)
    model_config = ModelConfig()
    torch.manual_seed(config.seed)
    model = build_maskrcnn(model_config)
    if init is not None:
        model.load_state_dict(load(init, kind)[0].state_dict())
    optimiser = torch.optim.AdamW(model.parameters(), lr=config.lr,
                                  weight_decay=config.weight_decay)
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
    _truncate_log(out / "train.jsonl", start_step)
    log = open(out / "train.jsonl", "a")
    saved_at = time.monotonic()

    def checkpoint(step: int) -> None:
        tmp = last.with_name(".last.pt.tmp")
        torch.save({"model": model.state_dict(), "optimiser": optimiser.state_dict(),
                    "step": step, "config": dataclasses.asdict(config)}, tmp)
        tmp.replace(last)

    begin = time.monotonic()
    with log, tqdm(total=config.iters, initial=start_step, unit="it", disable=not progress) as bar:
        for step in range(start_step, config.iters):
            # Mask R-CNN samples anchors and RoIs from torch's global generator: seed it per
            # step, so that a resumed run repeats an uninterrupted one exactly.
            torch.manual_seed(int(np.random.SeedSequence([config.seed, step]).generate_state(1)[0]))
            images, targets = zip(*(dataset.load(i, (h, v)) for i, h, v in
                                    batch_plan(config.seed, step, len(dataset), config.batch)),
                                  strict=True)
            losses = model(list(images), list(targets))
            loss = sum(losses.values())
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            bar.update()
            if (step + 1) % config.log_every == 0 or step + 1 == config.iters:
                log.write(json.dumps({"step": step + 1, "loss": float(loss.detach()),
                                      **{k: float(v.detach()) for k, v in losses.items()},
                                      "lr": config.lr,
                                      "seconds": time.monotonic() - begin}) + "\n")
                log.flush()
            if time.monotonic() - saved_at > 60 * config.checkpoint_minutes:
                checkpoint(step + 1)
                saved_at = time.monotonic()
    checkpoint(config.iters)
    final = out / "model.pt"
    save(final, kind, model_config, model, {"iterations": config.iters, "data": str(data),
                                           "train_config": dataclasses.asdict(config)})
    return final
