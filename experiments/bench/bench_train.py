"""Training speed (images per second) of each recipe's model on this machine.

    python experiments/bench/bench_train.py [--data data/a23] [--recipes maskrcnn latent ...]
        [--steps 20] [--batch 4] [--threads T] [--json experiments/results/bench_train.json]

Times `steps` optimiser steps per recipe (after 2 warm-up steps) on real batches of the
data set, with the recipe's model, the optimiser of its first stage and the trainer's
batches (flips, transposition) and losses. Random weights: speed does not depend on
them. Imports `segmentation` and picksim's error and provenance helpers (no pybullet).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from picksim.errors import run_script
from picksim.provenance import provenance
from segmentation.checkpoint import KINDS
from segmentation.data import ToteDataset
from segmentation.recipes import Recipe, named_recipe
from segmentation.train import batch_plan, kl_beta, make_optimiser

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/, for its lab/
from lab.inputs import DATA_SET, open_data_set  # noqa: E402

WARM_UP = 2


def images_per_second(recipe: Recipe, dataset: ToteDataset, steps: int, batch: int) -> float:
    torch.manual_seed(0)
    kind = recipe.kind
    model = KINDS[kind][1](recipe.model_config()).train()
    config = recipe.stages[0].config(batch=batch)
    optimiser = make_optimiser(model, config)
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
    parser.add_argument("--recipes", nargs="+", default=["maskrcnn", "latent"],
                        help="recipe names (assets/recipes)")
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--json", default="experiments/results/bench_train.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    dataset = open_data_set(args.data, "train")
    result = {**provenance(), "threads": args.threads, "batch": args.batch, "steps": args.steps,
              "torch": torch.__version__}
    for name in args.recipes:
        rate = images_per_second(named_recipe(name), dataset, args.steps, args.batch)
        result[f"{name}_images_per_s"] = round(rate, 3)
        result[f"{name}_s_per_batch"] = round(args.batch / rate, 3)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    run_script(main, "bench_train.py")
