"""Does the decoder use z? A latent model's MaskRCNN losses on scenes with ground truth
when it decodes each image's own posterior mean, another image's, or the prior mean
(`usage_losses` per scene, `posterior_usage` summarised: the trainer's check and the
training curve's).

If the decoder ignores z the three losses are equal; if z carries what the encoder read in
the ground truth, the own posterior gives the lowest loss. Sample diversity cannot tell
the two apart: a prior that grows its spread while the decoder ignores z still draws
differing samples (experiments/results/README.md, "A spatial z, the ablation"). The same
RoI sampling serves all three decodes (torch is seeded identically before each).
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol

import numpy as np
import torch
from torch import Tensor

from segmentation.latent import LatentMaskRCNN, gaussian_kl


class LabelledImages(Protocol):
    def __len__(self) -> int: ...
    def load(self, index: int) -> tuple[Tensor, dict[str, Tensor]]: ...


class Encoded(NamedTuple):
    """One scene as the model sees it in training, and its posterior and prior."""

    batch: Any  # torchvision's ImageList
    targets: list[dict[str, Tensor]]
    features: Any  # OrderedDict of FPN levels
    mu_q: Tensor
    logvar_q: Tensor
    mu_p: Tensor
    logvar_p: Tensor


def encode(model: LatentMaskRCNN, dataset: LabelledImages, index: int) -> Encoded:
    """Scene `index` through the transform, backbone, encoder and prior. The model must be
    in training mode (the targets pass through its transform)."""
    image, target = dataset.load(index)
    batch, targets = model.transform([image], [target])
    features = model.backbone(batch.tensors)
    mu_q, logvar_q = model.encoder(features, targets, batch.image_sizes)
    mu_p, logvar_p = model.prior(features)
    return Encoded(batch, targets, features, mu_q, logvar_q, mu_p, logvar_p)


@torch.no_grad()
def usage_losses(model: LatentMaskRCNN, dataset: LabelledImages, images: int
                 ) -> dict[str, np.ndarray]:
    """Per scene of the first `images`: the MaskRCNN loss decoding its own posterior mean,
    the next scene's (the last takes the first's) and the prior mean; the KL; and how far
    its and the next scene's posterior means lie apart in prior standard deviations. The
    model comes back in the mode it was in."""
    was_training = model.training
    model.train()  # the losses need targets and training mode; GroupNorm has no batch stats
    encoded = [encode(model, dataset, index) for index in range(min(images, len(dataset)))]
    rows: dict[str, list[float]] = {"own_posterior": [], "other_posterior": [],
                                    "prior_mean": [], "kl": [], "spread": []}
    for i, (batch, targets, features, mu_q, logvar_q, mu_p, logvar_p) in enumerate(encoded):
        other = encoded[(i + 1) % len(encoded)].mu_q
        for name, z in (("own_posterior", mu_q), ("other_posterior", other),
                        ("prior_mean", mu_p)):
            torch.manual_seed(i)
            _, parts = model._decode(batch, features, z, targets)
            rows[name].append(float(sum(parts.values())))
        rows["kl"].append(float(gaussian_kl(mu_q, logvar_q, mu_p, logvar_p).sum()))
        rows["spread"].append(float(((mu_q - other) / (0.5 * logvar_p).exp()).norm()))
    model.train(was_training)
    return {k: np.array(v) for k, v in rows.items()}


def posterior_usage(model: LatentMaskRCNN, dataset: LabelledImages, images: int
                    ) -> dict[str, Any]:
    """`usage_losses` summarised: mean losses (own posterior, other image's posterior, prior
    mean), their own - other gap, the share of images where the own posterior wins, the
    KL and how far apart two images' posterior means lie in prior standard deviations."""
    rows = usage_losses(model, dataset, images)
    own, other = rows["own_posterior"], rows["other_posterior"]
    return {"images": len(own),
            **{f"loss_{k}": round(float(np.mean(rows[k])), 4)
               for k in ("own_posterior", "other_posterior", "prior_mean")},
            "own_minus_other": round(float(np.mean(own - other)), 4),
            "own_better_share": float(np.mean(own < other)),
            "kl_nats": round(float(np.mean(rows["kl"])), 2),
            "posterior_mean_distance_in_prior_sigmas": round(float(np.mean(rows["spread"])), 3)}
