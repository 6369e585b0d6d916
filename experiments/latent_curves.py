"""Latent checks over training, side by side: does z carry the scene, and when does it stop?

    python experiments/latent_curves.py --run NAME=runs/train-X [--run ...] --name latent_curves

Reads each training folder's `train.jsonl` (the `val` records of `picksim train`'s latent
checks) and `last.pt` (the training configuration) and writes
experiments/results/NAME.{json,md}: per check the KL weight in force (none in a prior
stage, whose loss is the KL alone), the KL on the check's scenes, the diversity of
prior samples, the prior's sigma, and `segmentation/usage.py`'s losses decoding the own
posterior, another image's and the prior mean, with the own-minus-other gap (negative: z
carries the scene) and how far apart two images' posterior means lie.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import torch

from picksim.errors import run_script
from picksim.provenance import provenance, repository_path, write_result
from segmentation.train import TrainConfig, kl_beta


def read_run(folder: Path) -> dict[str, Any]:
    """The configuration and the latent checks of one training folder."""
    config = torch.load(folder / "last.pt", map_location="cpu", weights_only=True)["config"]
    train_config = TrainConfig(**config)
    checks = []
    for line in (folder / "train.jsonl").read_text().splitlines():
        record = json.loads(line)
        if "val" in record and "usage" in record["val"]:
            val, usage = record["val"], record["val"]["usage"]
            checks.append({"step": record["step"],
                           "beta": (None if train_config.prior_only
                                    else kl_beta(record["step"] - 1, train_config)),
                           "kl_nats": usage.get("kl_nats"),  # older logs lack it
                           "diversity": round(val["diversity"], 3),
                           "prior_sigma": round(val["prior_sigma"], 3),
                           **{k: usage[k] for k in ("loss_own_posterior", "loss_other_posterior",
                                                    "loss_prior_mean", "own_minus_other",
                                                    "posterior_mean_distance_in_prior_sigmas",
                                                    "images")}})
    return {"folder": repository_path(folder), "train_config": config, "checks": checks}


def table(runs: dict[str, dict[str, Any]]) -> str:
    lines = ["| run | step | beta | KL (nats) | own | other | prior mean | own - other | "
             "posterior means apart (prior sigmas) | diversity | prior sigma |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, run in runs.items():
        for c in run["checks"]:
            beta = "prior stage" if c["beta"] is None else f"{c['beta']:g}"
            kl = "-" if c["kl_nats"] is None else f"{c['kl_nats']:.2f}"
            lines.append(f"| {name} | {c['step']} | {beta} | {kl} | {c['loss_own_posterior']:.4f} "
                         f"| {c['loss_other_posterior']:.4f} | {c['loss_prior_mean']:.4f} "
                         f"| {c['own_minus_other']:+.4f} "
                         f"| {c['posterior_mean_distance_in_prior_sigmas']:.3f} "
                         f"| {c['diversity']:.3f} | {c['prior_sigma']:.3f} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", action="append", required=True, metavar="NAME=FOLDER")
    parser.add_argument("--name", default="latent_curves")
    args = parser.parse_args()
    runs = {}
    for item in args.run:
        name, _, folder = item.partition("=")
        path = Path(folder)
        if not name or not (path / "train.jsonl").exists() or not (path / "last.pt").exists():
            print(f"latent_curves: {item!r} is not NAME=FOLDER of a picksim train folder "
                  "(train.jsonl and last.pt); train it first with picksim train --model latent")
            return 2
        runs[name] = read_run(path)
    meta = provenance()
    write_result(args.name, {**meta, "runs": runs},
                 f"# Latent checks over training\n\n`{meta['command']}` at `{meta['commit']}` "
                 f"({meta['machine']}); each check on the first `val_images` val scenes of its "
                 f"run (8 unless its train_config says otherwise).\n\n{table(runs)}")
    return 0


if __name__ == "__main__":
    run_script(main, "latent_curves.py")
