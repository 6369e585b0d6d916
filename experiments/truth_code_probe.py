"""Can the decoder read where two bags meet at all? The spatial-z ablation trained with its
posterior replaced by the ground truth itself, then the own-vs-other posterior loss gap.

    python experiments/truth_code_probe.py [--data data/a23] [--init assets/weights/maskrcnn.pt]
        [--iters 400] [--threads 2] [--out runs/truth-code-probe]
        [--json experiments/results/truth_code_probe.json] [--code both|meeting]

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
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import Tensor

import segmentation.latent as latent
from picksim.bench.registry import WEIGHTS_DIR
from picksim.protocol import DATA_SET
from picksim.provenance import provenance, repository_path
from segmentation.train import TrainConfig, train

SCALE = 3.0  # a cell fully on a meeting line gets a code of 3, the span of a unit prior


CODES = {"both": slice(0, 2), "meeting": slice(1, 2)}  # channels of meeting_map's output


def truth_code(channels: slice) -> Callable[..., tuple[Tensor, Tensor]]:
    """A SpatialEncoder.forward that returns the ground truth's `channels` of `cell_truth`
    as each cell's code, in place of q."""
    def forward(self: latent.SpatialEncoder, features, targets: list[dict[str, Tensor]],
                image_sizes) -> tuple[Tensor, Tensor]:
        pooled = latent.cell_truth(features[latent.SPATIAL_LEVEL], targets)[:, channels] * SCALE
        dim = self.head.out_channels // 2
        mu = F.pad(pooled, (0, 0, 0, 0, 0, dim - pooled.shape[1]))
        return mu, torch.full_like(mu, latent.LOGVAR_RANGE[0])
    return forward


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--init", default=str(WEIGHTS_DIR / "maskrcnn.pt"))
    parser.add_argument("--iters", type=int, default=400)
    parser.add_argument("--threads", type=int)
    parser.add_argument("--out", default="runs/truth-code-probe")
    parser.add_argument("--json", default="experiments/results/truth_code_probe.json")
    parser.add_argument("--code", choices=CODES, default="both")
    args = parser.parse_args()
    if not (Path(args.data) / "generate.json").exists():
        print(f"truth_code_probe: no data set at {args.data}; make it first with picksim "
              "generate (README, 'How the shipped weights were made')")
        return 2
    latent.SpatialEncoder.forward = truth_code(CODES[args.code])
    config = TrainConfig(iters=args.iters, batch=4, threads=args.threads, kl_weight=0.0,
                         posterior_share=1.0, val_every=100)
    begin = time.monotonic()
    train("latent", Path(args.data), Path(args.out), config, init=Path(args.init),
          resume=True, model_config=latent.LatentConfig(layout="spatial", latent_dim=8))
    log = [json.loads(line) for line in (Path(args.out) / "train.jsonl").read_text().splitlines()]
    result = {**provenance(), "data": repository_path(args.data),
              "init": repository_path(args.init), "iters": args.iters, "scale": SCALE,
              "code": args.code,
              "train_seconds_this_call": round(time.monotonic() - begin, 1),
              "checks": [{"step": r["step"], **r["val"]["usage"]} for r in log if "val" in r]}
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result["checks"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
