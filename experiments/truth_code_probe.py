"""Can the decoder read where two bags meet at all? The spatial-z ablation trained with its
posterior replaced by the ground truth itself, then the own-vs-other posterior loss gap.

    python experiments/truth_code_probe.py [--data data/a23] [--init assets/weights/maskrcnn.pt]
        [--iters 400] [--threads 2] [--out runs/truth-code-probe]
        [--json experiments/results/truth_code_probe.json] [--code both|meeting|tote-area]

Each cell's code is the bag cover and the meeting map of `meeting_map` (where two different
ground-truth instances lie within 3 px, which the seal inside a pack is not), pooled to
the cell and scaled by SCALE (`--code meeting`: the meeting map alone, so that what the
decoder reads is where bags meet, not where they lie); the other dimensions are 0; no
noise. The KL is off and every
image decodes from this code, so nothing but the decoder has to learn. A clear negative
own-minus-other gap says a decoder can use the seam's truth, and a learned encoder is what
failed in the spatial runs; a gap near 0 says the MaskRCNN losses give the decoder no
reason to read it (an auxiliary loss would have to). A probe, not a model: its weights
are not shipped.

`--code tote-area` asks the same of the paper's global z, on totes whose two-pack question
is one per tote (`assets/totes/two_pack_totes.json`): one code per image, dimension 0 the
tote's mean instance area on a log scale (`tote_area_code`, 3 x the area statistic of
`segmentation.truth.image_truth`; a pack is two bags' area, so
this tells a two-pack tote from a tote of singles with ROC AUC 0.92, `tote_bit.json`).
After training, each of 100 val totes is decoded with the two kinds' mean codes
(`segmentation.usage.kind_code_response`): does the decoder's loss answer the code, and
does it make fewer detections where the code says two-packs?
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from lab.compartments import CompartmentTruth
from lab.inputs import DATA_SET, open_data_set, open_model
from torch import Tensor
from tqdm import tqdm

import segmentation.latent as latent
import segmentation.latent_cells as cells
import segmentation.latent_spatial as spatial
import segmentation.latent_truth as truth
from picksim.bench.registry import WEIGHTS_DIR
from picksim.errors import run_script
from picksim.provenance import provenance, repository_path
from segmentation.train import TrainConfig, train
from segmentation.usage import encode, kind_code_response

SCALE = 3.0  # a cell fully on a meeting line gets a code of 3, the span of a unit prior


CODES = {"both": slice(0, 2), "meeting": slice(1, 2)}  # channels of meeting_map's output
TOTE_CODE = "tote-area"
RESPONSE_TOTES = 100


def truth_code(channels: slice) -> Callable[..., tuple[Tensor, Tensor]]:
    """A SpatialEncoder.forward that returns the ground truth's `channels` of `cell_truth`
    as each cell's code, in place of q."""
    def forward(self: spatial.SpatialEncoder, features, targets: list[dict[str, Tensor]],
                image_sizes) -> tuple[Tensor, Tensor]:
        pooled = truth.cell_truth(features[cells.SPATIAL_LEVEL], targets)[:, channels] * SCALE
        dim = self.head.out_channels // 2
        mu = F.pad(pooled, (0, 0, 0, 0, 0, dim - pooled.shape[1]))
        return mu, torch.full_like(mu, latent.LOGVAR_RANGE[0])
    return forward


def tote_area_code(targets: list[dict[str, Tensor]], dim: int) -> Tensor:
    """(B, dim): dimension 0 is SCALE x the area statistic of `truth.image_truth`, about -2
    for a tote of singles and +2 for a two-pack tote; the rest 0."""
    code = torch.zeros(len(targets), dim)
    code[:, 0] = SCALE * truth.image_truth(targets, "area")[:, 1]
    return code


def tote_code_forward(self: latent.LatentEncoder, features, targets: list[dict[str, Tensor]],
                      image_sizes) -> tuple[Tensor, Tensor]:
    """A LatentEncoder.forward that returns `tote_area_code` in place of q."""
    mu = tote_area_code(targets, self.head.out_features // 2).to(features["0"].device)
    return mu, torch.full_like(mu, latent.LOGVAR_RANGE[0])


def tote_code_response(weights: Path, data: Path) -> dict[str, Any]:
    """Each of RESPONSE_TOTES val totes decoded with the two kinds' mean codes: the loss
    with its own kind's code minus the other's, and detections per tote by kind."""
    dataset = open_data_set(str(data), "val")
    model = open_model(str(weights), "latent")
    model.train()
    packs = CompartmentTruth(dataset)
    scenes, kinds = [], []
    with torch.no_grad():
        for index in tqdm(range(min(RESPONSE_TOTES, len(dataset))), desc="totes", unit="img"):
            truths = dataset.truth_masks(index).astype(bool)
            kinds.append(packs.compartments(dataset, index, truths) > len(truths))
            scenes.append(encode(model, dataset, index).mu_q[0])
        kind = np.array(kinds)
        codes = {k: torch.stack([c for c, s in zip(scenes, kinds, strict=True) if s == k])
                 .mean(dim=0) for k in (False, True)}
        rows = np.array([kind_code_response(model, encode(model, dataset, i), codes, kinds[i], i)
                         for i in tqdm(range(len(kinds)), desc="decoder", unit="img")])
    return {"totes": len(kinds), "two_pack_totes": int(kind.sum()),
            "own_kind_minus_other_kind_loss": round(float(rows[:, 0].mean()), 4),
            "own_kind_wins": round(float((rows[:, 0] < 0).mean()), 3),
            **{f"instances_with_{name}_code": {
                "two_pack_totes": round(float(rows[kind, col].mean()), 2),
                "single_totes": round(float(rows[~kind, col].mean()), 2)}
               for name, col in (("singles", 1), ("two_pack", 2))}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--init", default=str(WEIGHTS_DIR / "maskrcnn.pt"))
    parser.add_argument("--iters", type=int, default=400)
    parser.add_argument("--threads", type=int)
    parser.add_argument("--out", default="runs/truth-code-probe")
    parser.add_argument("--json", default="experiments/results/truth_code_probe.json")
    parser.add_argument("--code", choices=[*CODES, TOTE_CODE], default="both")
    args = parser.parse_args()
    if not (Path(args.data) / "generate.json").exists():
        print(f"truth_code_probe: no data set at {args.data}; make it first with picksim "
              "generate (README, 'How the shipped weights were made')")
        return 2
    tote = args.code == TOTE_CODE
    if tote:
        latent.LatentEncoder.forward = tote_code_forward
    else:
        spatial.SpatialEncoder.forward = truth_code(CODES[args.code])
    config = TrainConfig(iters=args.iters, batch=4, threads=args.threads, kl_weight=0.0,
                         posterior_share=1.0, val_every=100)
    begin = time.monotonic()
    weights = train("latent", Path(args.data), Path(args.out), config, init=Path(args.init),
                    resume=True, model_config=latent.LatentConfig(
                        layout="global" if tote else "spatial", latent_dim=8))
    log = [json.loads(line) for line in (Path(args.out) / "train.jsonl").read_text().splitlines()]
    result = {**provenance(), "data": repository_path(args.data),
              "init": repository_path(args.init), "iters": args.iters, "scale": SCALE,
              "code": args.code,
              "train_seconds_this_call": round(time.monotonic() - begin, 1),
              "checks": [{"step": r["step"], **r["val"]["usage"]} for r in log if "val" in r]}
    if tote:
        result["kind_code_response"] = tote_code_response(weights, Path(args.data))
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result["checks"], indent=2))
    return 0


if __name__ == "__main__":
    run_script(main, "truth_code_probe")
