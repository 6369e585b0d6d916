"""Training speed (images per second) of MaskRCNN and Latent-MaskRCNN on this machine.

    python experiments/bench_train.py [--data data/a23] [--steps 20] [--batch 4]
        [--threads T] [--json experiments/results/bench_train.json]

Times `steps` optimiser steps per model (after 2 warm-up steps) on real batches of the
data set, with the trainer's batches (flips, transposition), losses and AdamW. Random
weights: speed does not depend on them. Imports only `segmentation`.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from lab.inputs import DATA_SET, open_data_set

from picksim.errors import run_script
from picksim.provenance import provenance
from segmentation.checkpoint import KINDS
from segmentation.data import ToteDataset
from segmentation.train import TrainConfig, batch_plan, kl_beta

WARM_UP = 2


def images_per_second(kind: str, dataset: ToteDataset, steps: int, batch: int) -> float:
    torch.manual_seed(0)
    config_class, builder = KINDS[kind]
    model = builder(config_class()).train()
    optimiser = torch.optim.AdamW(model.parameters(), lr=1e-3)
    config = TrainConfig(batch=batch)
    start = 0.0
    for step in range(WARM_UP + steps):
        if step == WARM_UP:
            start = time.perf_counter()
        plan, transpose = batch_plan(0, step, len(dataset), batch)
        images, targets = zip(*(dataset.load(i, (h, v), transpose) for i, h, v in plan),
                              strict=True)
        out = model(list(images), list(targets))
        loss = sum(v for k, v in out.items() if k.startswith("loss_"))
        if kind == "latent":
            loss = loss + kl_beta(step, config) * out["kl"]
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    return steps * batch / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--json", default="experiments/results/bench_train.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    dataset = open_data_set(args.data, "train")
    result = {**provenance(), "threads": args.threads, "batch": args.batch, "steps": args.steps,
              "torch": torch.__version__}
    for kind in ("maskrcnn", "latent"):
        rate = images_per_second(kind, dataset, args.steps, args.batch)
        result[f"{kind}_images_per_s"] = round(rate, 3)
        result[f"{kind}_s_per_batch"] = round(args.batch / rate, 3)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    run_script(main, "bench_train.py")
