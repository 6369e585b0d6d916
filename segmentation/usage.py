"""Does the decoder use z? A latent model's MaskRCNN losses on scenes with ground truth when
it decodes each image's own posterior mean, another image's, or the prior mean.

If the decoder ignores z the three losses are equal; if z carries what the encoder read in
the ground truth, the own posterior gives the lowest loss. Sample diversity cannot tell
the two apart: a prior that grows its spread while the decoder ignores z still draws
differing samples (experiments/results/README.md, "A spatial z, the ablation"). The same
RoI sampling serves all three decodes (torch is seeded identically before each).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import torch
from torch import Tensor

from segmentation.latent import LatentMaskRCNN, gaussian_kl


class LabelledImages(Protocol):
    def __len__(self) -> int: ...
    def load(self, index: int) -> tuple[Tensor, dict[str, Tensor]]: ...


@torch.no_grad()
def posterior_usage(model: LatentMaskRCNN, dataset: LabelledImages, images: int
                    ) -> dict[str, Any]:
    """Mean losses (own posterior, other image's posterior, prior mean), their own - other
    gap, the share of images where the own posterior wins, the KL and how far apart two
    images' posterior means lie in prior standard deviations. The model comes back in the
    mode it was in."""
    was_training = model.training
    model.train()  # the losses need targets and training mode; GroupNorm has no batch stats
    encoded = []
    for index in range(min(images, len(dataset))):
        image, target = dataset.load(index)
        batch, targets = model.transform([image], [target])
        features = model.backbone(batch.tensors)
        mu_q, logvar_q = model.encoder(features, targets, batch.image_sizes)
        mu_p, logvar_p = model.prior(features)
        encoded.append((batch, targets, features, mu_q, logvar_q, mu_p, logvar_p))
    losses: dict[str, list[float]] = {"own_posterior": [], "other_posterior": [],
                                      "prior_mean": []}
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
    model.train(was_training)
    own, other_loss = np.array(losses["own_posterior"]), np.array(losses["other_posterior"])
    return {"images": len(encoded),
            **{f"loss_{k}": round(float(np.mean(v)), 4) for k, v in losses.items()},
            "own_minus_other": round(float(np.mean(own - other_loss)), 4),
            "own_better_share": float(np.mean(own < other_loss)),
            "kl_nats": round(float(np.mean(kl)), 2),
            "posterior_mean_distance_in_prior_sigmas": round(float(np.mean(spread)), 3)}
