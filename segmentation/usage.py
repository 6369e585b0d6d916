"""Does the decoder use z, and can the prior give what it reads? A latent model's MaskRCNN
losses on scenes with ground truth when it decodes each image's own posterior mean,
another image's, or the prior mean (`posterior_usage`); and, for a spatial z, how well
the prior predicts the posterior cell by cell, at seams and elsewhere (`prior_fit`).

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

from segmentation.latent import ConvInjection, LatentMaskRCNN, gaussian_kl
from segmentation.latent_cells import SPATIAL_LEVEL
from segmentation.latent_placed import PlacedInjection
from segmentation.latent_spatial import SpatialEncoder
from segmentation.latent_truth import cell_truth

SEAM_CELL_SHARE = 0.2  # a cell with at least this share on a meeting line is a seam cell
DETECTION_SCORE = 0.5  # a detection counted as one the decoder asserts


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


@torch.no_grad()
def kind_code_response(model: LatentMaskRCNN, scene: Encoded, codes: dict[bool, Tensor],
                       kind: bool, seed: int) -> tuple[float, int, int]:
    """Does the decoder act on a code that tells two kinds of scene apart? The scene decoded
    with each kind's code (`codes[True]`, `codes[False]`, one z each): its loss with its own
    kind's code minus with the other's (negative: the decoder uses what the code says), and
    its detections (score >= DETECTION_SCORE; they may overlap) with the False and the True
    code. The model must be in training mode and comes back in it."""
    losses = {}
    for own in (True, False):
        torch.manual_seed(seed)  # the same RoI sampling for both
        _, parts = model._decode(scene.batch, scene.features, codes[kind == own][None],
                                 scene.targets)
        losses[own] = float(sum(parts.values()))
    model.eval()
    counts = [int((model._decode(scene.batch, scene.features, codes[k][None])[0][0]["scores"]
                   >= DETECTION_SCORE).sum()) for k in (False, True)]
    model.train()
    return losses[True] - losses[False], counts[0], counts[1]


@torch.no_grad()
def prior_fit(model: LatentMaskRCNN, dataset: LabelledImages, images: int) -> dict[str, Any]:
    """Per dimension of a spatial z, over the cells of `images` scenes: the spread of the
    posterior means, the share of it the prior mean explains (R^2), the posterior's sigma,
    and at seam cells (`SEAM_CELL_SHARE` of the cell where two instances meet) and
    elsewhere the prior's sigma and its mean's error. A decoder that reads z needs the
    prior to give the same code from the image alone; where it cannot (a seam the image
    does not decide) its sigma should be high, and nowhere else."""
    if not isinstance(model.encoder, SpatialEncoder):
        raise ValueError("prior_fit needs a spatial z (cells to call seams)")
    was_training = model.training
    model.train()  # the encoder's targets pass through the transform as in training
    cells: dict[str, list[Tensor]] = {"mu_q": [], "sigma_q": [], "mu_p": [], "sigma_p": [],
                                      "seam": []}
    for index in range(min(images, len(dataset))):
        scene = encode(model, dataset, index)
        seam = cell_truth(scene.features[SPATIAL_LEVEL], scene.targets)[:, 1] >= SEAM_CELL_SHARE
        for name, value in (("mu_q", scene.mu_q), ("sigma_q", (0.5 * scene.logvar_q).exp()),
                            ("mu_p", scene.mu_p), ("sigma_p", (0.5 * scene.logvar_p).exp())):
            cells[name].append(value.permute(1, 0, 2, 3).flatten(1))  # (dims, cells)
        cells["seam"].append(seam.flatten())
    model.train(was_training)
    mu_q, sigma_q, mu_p, sigma_p = (torch.cat(cells[k], dim=1)
                                    for k in ("mu_q", "sigma_q", "mu_p", "sigma_p"))
    seam = torch.cat(cells["seam"])
    error = (mu_q - mu_p).abs()

    def mean(values: Tensor, where: Tensor) -> float | None:
        return round(float(values[where].mean()), 4) if bool(where.any()) else None

    dims = []
    for d in range(mu_q.shape[0]):
        spread = float(mu_q[d].var(unbiased=False))
        explained = 1 - float(((mu_q[d] - mu_p[d]) ** 2).mean()) / spread if spread > 0 else None
        dims.append({"posterior_mean_sd": round(spread ** 0.5, 4),
                     "prior_mean_r2": None if explained is None else round(explained, 4),
                     "posterior_sigma": round(float(sigma_q[d].mean()), 4),
                     "prior_sigma_seam": mean(sigma_p[d], seam),
                     "prior_sigma_elsewhere": mean(sigma_p[d], ~seam),
                     "error_seam": mean(error[d], seam),
                     "error_elsewhere": mean(error[d], ~seam)})
    return {"images": len(cells["seam"]), "cells": int(seam.numel()),
            "seam_cells": int(seam.sum()), "dims": dims}


def code_loss(model: LatentMaskRCNN, scene: Encoded, z: Tensor, proposals: Tensor, seed: int
              ) -> Tensor:
    """The MaskRCNN loss of `scene` decoded from `z`, its RoI heads scored on `proposals`
    ((M, 4) boxes in the transformed image, beside the ground truth's own) instead of the
    RPN's: with the RPN's anchors sampled from torch's seed `seed`, a smooth function of z.
    (With the RPN's proposals the RoIs sampled change with z, and the loss jumps by more
    than a code changes it.) The model must be in training mode."""
    torch.manual_seed(seed)
    features = model.injection(scene.features, z)
    _, rpn_losses = model.rpn(scene.batch, features, scene.targets)
    _, head_losses = model.roi_heads(features, [proposals], scene.batch.image_sizes,
                                     scene.targets)
    return sum({**rpn_losses, **head_losses}.values())


def best_code(model: LatentMaskRCNN, scene: Encoded, start: Tensor, proposals: Tensor,
              steps: int, lr: float, seed: int) -> tuple[Tensor, list[float]]:
    """The code, found by gradient descent (Adam) from `start`, that gives the
    decoder its lowest `code_loss` on `scene`: what the decoder can do with a code chosen
    seeing the ground truth, whatever the encoder gives. If even this code leaves two bags
    merged, no encoder can split them through this decoder. `proposals` should hold the
    boxes whose scores decide merging and splitting (two touching bags' union, each part
    of a pack). Returns the code and the loss before every step and after the last; the
    decoder's weights do not change."""
    z = start.detach().clone().requires_grad_(True)
    optimiser = torch.optim.Adam([z], lr=lr)
    curve = []
    for step in range(steps + 1):
        loss = code_loss(model, scene, z, proposals, seed)
        curve.append(float(loss.detach()))
        if step == steps:
            break
        optimiser.zero_grad()
        (z.grad,) = torch.autograd.grad(loss, [z])
        optimiser.step()
    return z.detach(), curve


@torch.no_grad()
def injection_balance(injection: ConvInjection, features: dict[str, Tensor], z: Tensor
                      ) -> dict[str, dict[str, float]]:
    """Per FPN level, what sets the hidden units of the injection's first conv for one
    image's `features` and one code `z` (1, ...): the spread (std over units and pixels)
    of the image's part of their pre-activation and of the code's parts (tiled; placed
    where the injection has it), the share of units on, and the share the code switches
    (on with it and off without, or the reverse). A code part far above the image's sets
    the units whatever the image shows there; one far below barely moves them."""
    out = {}
    for name, f in features.items():
        image = injection.image_part(f)
        parts = {"tiled": injection.tiled_part(z, f.shape[-2:])}
        if isinstance(injection, PlacedInjection):
            parts["placed"] = injection.placed_part(z, f.shape[-2:])
        on = image + sum(parts.values()) > 0
        out[name] = {"image_std": float(image.std()),
                     **{f"{k}_std": float(v.std()) for k, v in parts.items()},
                     "units_on": float(on.float().mean()),
                     "code_switches": float((on != (image > 0)).float().mean())}
    return out
