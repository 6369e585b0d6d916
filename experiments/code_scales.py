"""How far a latent model's test-time codes lie from the codes its decoder was trained on:
the prior's spread against the posterior's, and the gap between their means.

    python experiments/code_scales.py [--models latent latent-shared] [--checkpoint NAME=FILE ...]
        [--data data/a23] [--split val] [--images 32] [--threads 1] [--name code_scales]

Training decodes each image from a posterior sample (mean mu_q, spread sigma_q) or from
the prior mean mu_p; `picksim run` decodes K draws mu_p + sigma_p eps. Per scene of the
first `images` of the split, with its ground truth through the encoder: the mean sigma_q
and sigma_p over the code's dimensions, |mu_q - mu_p| and the norm a prior draw's noise
has on average (sigma_p times the square root of the code's size), and the KL. Where
sigma_p is many times sigma_q, the draws lie where the decoder never saw a code, and
their spread says little about what the decoder learned to doubt. Shipped models by name,
or any latent checkpoint (a training's kept step) as NAME=FILE. Writes
experiments/results/<name>.{json,md}.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lab.inputs import DATA_SET, open_data_set

from picksim.bench.registry import BUILTINS, LATENT_FORMS
from picksim.errors import UsageError, run_script
from picksim.provenance import provenance, write_result
from picksim.threads import set_torch_threads
from segmentation.checkpoint import CheckpointError, load
from segmentation.latent import gaussian_kl
from segmentation.usage import encode


@torch.no_grad()
def scales(model: torch.nn.Module, dataset: Any, images: int) -> dict[str, float]:
    """Means over the first `images` scenes of the code's scales (see the docstring)."""
    model.train()  # the encoder reads the targets through the training-mode transform
    rows: dict[str, list[float]] = {"sigma_q": [], "sigma_p": [], "mean_gap": [],
                                    "draw_noise": [], "mu_p_norm": [], "kl": []}
    for index in range(min(images, len(dataset))):
        e = encode(model, dataset, index)
        sigma_q, sigma_p = (0.5 * e.logvar_q).exp(), (0.5 * e.logvar_p).exp()
        rows["sigma_q"].append(float(sigma_q.mean()))
        rows["sigma_p"].append(float(sigma_p.mean()))
        rows["mean_gap"].append(float((e.mu_q - e.mu_p).norm()))
        rows["draw_noise"].append(float(sigma_p.pow(2).sum().sqrt()))
        rows["mu_p_norm"].append(float(e.mu_p.norm()))
        rows["kl"].append(float(gaussian_kl(e.mu_q, e.logvar_q, e.mu_p, e.logvar_p).sum()))
    model.eval()
    return {k: float(np.mean(v)) for k, v in rows.items()}


def targets(models: list[str], checkpoints: list[str]) -> dict[str, Path]:
    """Name -> checkpoint: the shipped latent models named, then NAME=FILE pairs."""
    unknown = [m for m in models if m not in LATENT_FORMS]
    if unknown:
        raise UsageError(f"--models {', '.join(unknown)}: not a shipped latent model "
                         f"(known: {', '.join(LATENT_FORMS)})")
    out = {m: BUILTINS[m].weights_path(None) for m in models}
    for spec in checkpoints:
        name, _, file = spec.partition("=")
        if not name or not file:
            raise UsageError(f"--checkpoint {spec!r}: write NAME=FILE")
        out[name] = Path(file)
    return out


def markdown(result: dict[str, Any]) -> str:
    lines = ["# The test-time codes against the trained ones", "",
             f"`{result['command']}` at `{result['commit']}` ({result['machine']}); the first "
             f"{result['images']} {result['split']} scenes, means over scenes.", "",
             "| model | posterior sigma_q | prior sigma_p | sigma_p / sigma_q | a draw's noise "
             "(norm) | prior mean (norm) | mu_q - mu_p (norm) | KL (nats) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['model']} | {r['sigma_q']:.3f} | {r['sigma_p']:.3f} | "
                     f"{r['sigma_p'] / r['sigma_q']:.1f} | {r['draw_noise']:.2f} | "
                     f"{r['mu_p_norm']:.2f} | {r['mean_gap']:.2f} | {r['kl']:.1f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", nargs="*", default=["latent", "latent-shared"])
    parser.add_argument("--checkpoint", action="append", default=[])
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--split", default="val")
    parser.add_argument("--images", type=int, default=32)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--name", default="code_scales")
    args = parser.parse_args()
    if args.images < 1:
        raise UsageError(f"--images must be at least 1, got {args.images}")
    chosen = targets(args.models, args.checkpoint)
    set_torch_threads(args.threads)
    dataset = open_data_set(args.data, args.split)
    rows = []
    for name, path in chosen.items():
        try:
            model = load(path, "latent")[0]
        except CheckpointError as exc:
            raise UsageError(str(exc)) from None
        rows.append({"model": name, "checkpoint": path.as_posix(),
                     "latent_dim": model.latent_dim, **scales(model, dataset, args.images)})
        print(f"{name}: sigma_q {rows[-1]['sigma_q']:.3f}, sigma_p {rows[-1]['sigma_p']:.3f}")
    result = {**provenance(), "split": args.split, "images": min(args.images, len(dataset)),
              "rows": rows}
    write_result(args.name, result, markdown(result))


if __name__ == "__main__":
    run_script(main, "code_scales")
