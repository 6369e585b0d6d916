"""What sets the injection's hidden units, the image or the code? Per latent checkpoint and
FPN level, over the first val totes: the spread of the image's part and of the code's
parts (tiled z; placed maps where the injection has them) in the pre-activation of the
injection's first conv, the share of its hidden units on, and the share the code
switches, for the posterior mean (the code the decoder was trained on) and for one prior
draw (the code it is sampled with) (`segmentation.usage.injection_balance`).

    python experiments/injection_balance.py --latent NAME=FILE [--latent ...]
        [--data data/a23-probe] [--split val] [--images 20] [--name injection_balance]

Why: the paper's injection adds the tiled code to every pixel alike; a whole 64-d code
under the 9 taps of weights of std 1.0 shifts each unit by several times what the image
does at the start, and a placed injection's cells drowned in it (experiments/results/
README.md, "A place for the global code"). Writes experiments/results/<name>.{json,md};
needs a data set and checkpoints with the convs or placed injection.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np
import torch
from lab.inputs import DATA_SET, open_data_set, open_model
from tqdm import tqdm

from picksim.errors import run_script
from picksim.provenance import provenance, repository_path, write_result
from segmentation.latent import ConvInjection, LatentMaskRCNN
from segmentation.usage import encode, injection_balance

CODES = ("posterior_mean", "prior_draw")


def measure(model: LatentMaskRCNN, dataset, images: int, seed: int) -> dict[str, Any]:
    """Per code of CODES and FPN level, each `injection_balance` figure averaged over the
    first `images` of `dataset` (the prior draws seeded by `seed`)."""
    generator = torch.Generator().manual_seed(seed)
    values: dict[str, dict[str, dict[str, list[float]]]] = {c: {} for c in CODES}
    count = min(images, len(dataset))
    model.train()  # the encoder reads the targets through the training transform
    with torch.no_grad():
        for index in tqdm(range(count), desc="totes", unit="tote", leave=False):
            scene = encode(model, dataset, index)
            codes = {"posterior_mean": scene.mu_q,
                     "prior_draw": model.draw(scene.mu_p[0], scene.logvar_p[0], 1, generator)}
            for code, z in codes.items():
                for level, figures in injection_balance(model.injection, scene.features,
                                                        z).items():
                    row = values[code].setdefault(level, {})
                    for key, value in figures.items():
                        row.setdefault(key, []).append(value)
    return {code: {level: {k: round(float(np.mean(v)), 4) for k, v in row.items()}
                   for level, row in levels.items()} for code, levels in values.items()}


def markdown(result: dict[str, Any]) -> str:
    md = [f"# What sets the injection's hidden units ({result['images']} {result['split']} "
          "totes)", "", f"`{result['command']}` at `{result['commit']}` ({result['machine']}).",
          "", "Std over units and pixels of each part of the first conv's pre-activation; "
          "units on: the share positive; switched by the code: on with it and off without, "
          "or the reverse.", "",
          "| model | code | level | image part | tiled z part | placed part | units on | "
          "switched by the code |", "|---|---|---|---|---|---|---|---|"]
    for name, model in result["models"].items():
        for code, levels in model["balance"].items():
            for level, r in levels.items():
                placed = f"{r['placed_std']:.2f}" if "placed_std" in r else "-"
                md.append(f"| {name} | {code.replace('_', ' ')} | {level} | "
                          f"{r['image_std']:.2f} | {r['tiled_std']:.2f} | {placed} | "
                          f"{r['units_on']:.2f} | {r['code_switches']:.2f} |")
    md += ["", "Weights: " + ", ".join(f"{n} `{m['weights']}`"
                                       for n, m in result["models"].items()) + ".", ""]
    return "\n".join(md)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--latent", action="append", required=True, metavar="NAME=FILE")
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--split", default="val")
    parser.add_argument("--images", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--name", default="injection_balance")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    named = [entry.partition("=") for entry in args.latent]
    if any(not name or not path for name, _, path in named):
        print("injection_balance: each --latent is NAME=FILE", file=sys.stderr)
        sys.exit(2)
    dataset = open_data_set(args.data, args.split)
    models = {}
    for name, _, path in named:
        model = open_model(path, "latent")
        if not isinstance(model.injection, ConvInjection):
            print(f"injection_balance: {path} has the bias injection, which has no hidden "
                  "units to measure", file=sys.stderr)
            sys.exit(2)
        models[name] = {"weights": repository_path(path),
                        "balance": measure(model, dataset, args.images, args.seed)}
    result = {**provenance(), "data": args.data, "split": args.split,
              "images": min(args.images, len(dataset)), "models": models}
    write_result(args.name, result, markdown(result))


if __name__ == "__main__":
    run_script(main, "injection_balance.py")
