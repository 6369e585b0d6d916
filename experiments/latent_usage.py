"""Does the decoder use z? MaskRCNN losses of a latent model on validation scenes when it
decodes the image's own posterior mean, another image's posterior mean, or the prior mean.

    python experiments/latent_usage.py [--weights assets/weights/latent.pt] [--data data/a23]
        [--images 32] [--json experiments/results/latent_usage.json]

If the decoder ignores z, the three losses are equal; if z carries what the encoder saw in
the ground truth, the own posterior gives the lowest loss. Also reported: how far apart
the posterior means of different images are (in prior standard deviations) and the KL.
Same RoI sampling for all three (torch is seeded identically before each decode).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from picksim.bench.registry import WEIGHTS_DIR
from picksim.protocol import DATA_SET, open_data_set
from picksim.provenance import provenance, repository_path
from segmentation.checkpoint import load
from segmentation.latent import gaussian_kl


@torch.no_grad()
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", default=str(WEIGHTS_DIR / "latent.pt"))
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--images", type=int, default=32)
    parser.add_argument("--json", default="experiments/results/latent_usage.json")
    args = parser.parse_args()
    model, _, _ = load(args.weights, "latent")
    model.train()  # losses need targets and training mode; GroupNorm has no batch stats
    dataset = open_data_set(args.data, "val", "latent_usage")
    encoded = []
    for index in range(min(args.images, len(dataset))):
        image, target = dataset.load(index)
        batch, targets = model.transform([image], [target])
        features = model.backbone(batch.tensors)
        mu_q, logvar_q = model.encoder(features, targets, batch.image_sizes)
        mu_p, logvar_p = model.prior(features)
        encoded.append((batch, targets, features, mu_q, logvar_q, mu_p, logvar_p))
    losses = {"own_posterior": [], "other_posterior": [], "prior_mean": []}
    kl, spread = [], []
    for i, (batch, targets, features, mu_q, logvar_q, mu_p, logvar_p) in enumerate(encoded):
        other = encoded[(i + 1) % len(encoded)][3]
        for name, z in (("own_posterior", mu_q), ("other_posterior", other),
                        ("prior_mean", mu_p)):
            torch.manual_seed(i)
            _, parts = model._decode(batch, features, z, targets)
            losses[name].append(float(sum(parts.values())))
        kl.append(float(gaussian_kl(mu_q, logvar_q, mu_p, logvar_p).sum()))
        spread.append(float(((mu_q - other) / (0.5 * logvar_p).exp()).norm()))
    result = {**provenance(), "weights": repository_path(args.weights), "images": len(encoded),
              **{f"loss_{k}": round(float(np.mean(v)), 4) for k, v in losses.items()},
              "own_minus_other": round(float(np.mean(np.subtract(losses["own_posterior"],
                                                                 losses["other_posterior"]))), 4),
              "own_better_share": float(np.mean(np.less(losses["own_posterior"],
                                                        losses["other_posterior"]))),
              "kl_nats": round(float(np.mean(kl)), 2),
              "posterior_mean_distance_in_prior_sigmas": round(float(np.mean(spread)), 3)}
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
