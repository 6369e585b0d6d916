"""Does one image-wide z carry a question the whole tote shares? On totes whose main
product is a two-pack or not, decided once per tote (`assets/totes/two_pack_totes.json`),
how well a global latent's posterior mean and prior mean tell the two kinds apart, and
whether the prior's spread covers the gap where the image cannot tell.

    python experiments/tote_bit.py [--weights assets/weights/latent_conv.pt] [--data data/a23t]
        [--images 100] [--name tote_bit]

Each validation tote is rebuilt from its seed to find its packs (a two-pack tote: some
visible item has two compartments). The direction along which the two kinds' posterior
means differ is fitted on the even-numbered scenes and read on the odd ones, so the
separations below are not fitted to the scenes they are measured on:

- `auc`: ROC AUC of the projection predicting a two-pack tote (0.5: no information);
- `gap_in_sd`: the two kinds' mean projections apart, in their pooled within-kind sd;
- `prior_sigma_along`: the prior's sd along the direction, against `posterior_gap`, the
  two kinds' posterior means apart along it: samples span both answers only where the
  prior's sd is a fair share of that gap;
- `prior_samples_on_two_pack_side`: of 16 prior draws per tote, the share beyond the
  midpoint between the kinds (where the image cannot tell, about the share of two-pack
  totes in every tote);
- `decoder`: does the decoder act on the direction? Each reading tote decoded with the
  mean posterior code of its own kind and of the other: the loss difference, and the
  detections (score >= 0.5) with each code. Detections overlap (a pack and its two halves
  can all be found), so their count does not say whether a pack is joined or cut; per
  seam pixel, `spread_where_ambiguous.py --data data/a23t` does.

Beside them, how much of the answer the ground truth's masks hold in plain statistics
(`truth_auc`, ROC AUC for a two-pack tote, below 0.5 where low values mean two-packs):
the share of the bags' pixels on a meeting line (what the global truth path adds,
`segmentation.latent_truth.image_truth`), the mean instance area and the instance count. An
encoder that reads the truth could pass this much on.

Writes experiments/results/<name>.{json,md}; needs the data set (its command below) and
a global latent's weights.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch
from lab.compartments import CompartmentTruth
from lab.inputs import TWO_PACK_DATA_SET, open_global_latent, open_model, open_two_pack_data_set
from tqdm import tqdm

from picksim.bench.registry import WEIGHTS_DIR
from picksim.errors import run_script
from picksim.provenance import provenance, repository_path, write_result
from segmentation.latent_truth import image_truth
from segmentation.metrics import roc_auc
from segmentation.usage import DETECTION_SCORE, encode, kind_code_response


def separation(values: np.ndarray, kind: np.ndarray) -> dict[str, float]:
    """How well a one-dimensional projection tells the kinds apart (`kind` True: two-pack)."""
    a, b = values[kind], values[~kind]
    pooled = np.sqrt((a.var(ddof=1) * (len(a) - 1) + b.var(ddof=1) * (len(b) - 1))
                     / (len(a) + len(b) - 2))
    return {"auc": round(roc_auc(values, kind), 3),
            "gap": round(float(a.mean() - b.mean()), 4),
            "gap_in_sd": round(float((a.mean() - b.mean()) / pooled), 3)}


SHRINKAGES = (0.01, 0.1, 1.0, 10.0)  # ridge on the within-kind covariance, in mean variances
FOLDS = 5
SAMPLES = 16  # prior draws per tote, as many as `picksim run` decodes


def lda_direction(codes: np.ndarray, kind: np.ndarray, shrinkage: float) -> np.ndarray:
    """Unit vector of Fisher's discriminant (two-packs positive), the within-kind covariance
    shrunk toward its mean variance. In 64 dimensions from some 50 totes the plain step
    between the kinds' means is mostly noise: the first version of this probe used that
    step and read a posterior AUC of 0.48 where this reads 0.98 on the same model."""
    step = codes[kind].mean(axis=0) - codes[~kind].mean(axis=0)
    centred = np.concatenate([codes[kind] - codes[kind].mean(axis=0),
                              codes[~kind] - codes[~kind].mean(axis=0)])
    within = np.atleast_2d(np.cov(centred.T))
    ridge = shrinkage * np.trace(within) / len(within) * np.eye(len(within))
    direction = np.linalg.solve(within + ridge, step)
    return direction / np.linalg.norm(direction)


def chosen_shrinkage(codes: np.ndarray, kind: np.ndarray) -> float:
    """The shrinkage whose direction, fitted on FOLDS - 1 folds of the fitting totes, best
    tells the kinds apart in the held-out fold (projections pooled over folds), so that
    the reading totes choose nothing."""
    fold = np.arange(len(codes)) % FOLDS
    best, best_auc = SHRINKAGES[0], -1.0
    for shrinkage in SHRINKAGES:
        projected = np.empty(len(codes))
        for f in range(FOLDS):
            w = lda_direction(codes[fold != f], kind[fold != f], shrinkage)
            projected[fold == f] = codes[fold == f] @ w
        auc = roc_auc(projected, kind)
        if auc > best_auc:
            best, best_auc = shrinkage, auc
    return best


def two_pack_side_share(mu_p: np.ndarray, sigma_p: np.ndarray, direction: np.ndarray,
                        midpoint: float, rng: np.random.Generator) -> np.ndarray:
    """Per tote, the share of SAMPLES prior draws on the two-pack side of `midpoint` along
    `direction`. Where the image cannot tell, every tote should read about the share of
    two-pack totes; 0 or 1 everywhere means the prior gives one answer (its samples agree)."""
    draws = mu_p[:, None] + sigma_p[:, None] * rng.standard_normal((*mu_p.shape[:1], SAMPLES,
                                                                    mu_p.shape[1]))
    return ((draws @ direction) > midpoint).mean(axis=1)


@torch.no_grad()
def maskrcnn_instances(weights: str, dataset, indices: np.ndarray) -> np.ndarray:
    """A deterministic model's detections (score >= DETECTION_SCORE) per tote, beside the
    latent's."""
    model = open_model(weights, "maskrcnn")
    model.eval()
    return np.array([int((model([dataset.load(int(i))[0]])[0]["scores"] >= DETECTION_SCORE)
                          .sum()) for i in tqdm(indices, desc="maskrcnn", unit="img")])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", default=str(WEIGHTS_DIR / "latent_conv.pt"))
    parser.add_argument("--data", default=TWO_PACK_DATA_SET)
    parser.add_argument("--images", type=int, default=100)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--name", default="tote_bit")
    parser.add_argument("--maskrcnn-weights",
                        help="also count this MaskRCNN's detections on the reading totes")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    dataset = open_two_pack_data_set(args.data, "val")
    model = open_global_latent(args.weights)
    packs = CompartmentTruth(dataset)
    model.train()  # the encoder reads the targets through the training transform
    rows = []
    with torch.no_grad():
        for index in tqdm(range(min(args.images, len(dataset))), desc="images", unit="img"):
            truths = dataset.truth_masks(index).astype(bool)
            scene = encode(model, dataset, index)
            masks = torch.from_numpy(truths)
            compartments = packs.compartments(dataset, index, truths)
            rows.append((compartments > len(truths),
                         scene.mu_q[0].numpy(), scene.mu_p[0].numpy(),
                         (0.5 * scene.logvar_p[0]).exp().numpy(),
                         (0.5 * scene.logvar_q[0]).exp().numpy(),
                         (float(image_truth([{"masks": masks}])[0, 1]),
                          float(truths.sum()) / max(len(truths), 1), len(truths),
                          compartments)))
    kind = np.array([r[0] for r in rows])
    mu_q, mu_p, sigma_p, sigma_q = (np.stack([r[k] for r in rows]) for k in (1, 2, 3, 4))
    fit, read = np.arange(len(rows)) % 2 == 0, np.arange(len(rows)) % 2 == 1
    if min(kind[fit].sum(), (~kind[fit]).sum(), kind[read].sum(), (~kind[read]).sum()) < 2:
        print("tote_bit: too few totes of each kind; use more --images", file=sys.stderr)
        sys.exit(2)
    stats = np.array([r[5] for r in rows])
    shrinkage = chosen_shrinkage(mu_q[fit], kind[fit])
    direction = lda_direction(mu_q[fit], kind[fit], shrinkage)
    along_q, along_p = mu_q[read] @ direction, mu_p[read] @ direction
    sigma_along = np.sqrt((sigma_p[read] ** 2) @ direction ** 2)
    posterior = separation(along_q, kind[read])
    fitted = mu_q[fit] @ direction
    midpoint = 0.5 * (fitted[kind[fit]].mean() + fitted[~kind[fit]].mean())
    side = two_pack_side_share(mu_p[read], sigma_p[read], direction, midpoint,
                               np.random.default_rng(0))
    codes = {k: torch.from_numpy(mu_q[fit][kind[fit] == k].mean(axis=0)) for k in (False, True)}
    responses = []
    with torch.no_grad():
        for index in tqdm(np.flatnonzero(read), desc="decoder", unit="img"):
            responses.append(kind_code_response(model, encode(model, dataset, int(index)),
                                                codes, bool(kind[index]), int(index)))
    gap, singles_count, packs_count = (np.array(c, float) for c in zip(*responses, strict=True))
    packs_read = kind[read]

    def instances(counts: np.ndarray) -> dict[str, float]:
        return {"two_pack_totes": round(float(counts[packs_read].mean()), 2),
                "single_totes": round(float(counts[~packs_read].mean()), 2)}

    result = {
        **provenance(), "weights": repository_path(args.weights),
        "data": repository_path(args.data), "images": len(rows),
        "two_pack_totes": int(kind.sum()), "shrinkage": shrinkage,
        "posterior_mean": posterior, "prior_mean": separation(along_p, kind[read]),
        "prior_sigma_along": round(float(sigma_along.mean()), 4),
        "prior_sigma_over_posterior_gap": round(float(sigma_along.mean()
                                                      / abs(posterior["gap"])), 3),
        "posterior_sigma_along": round(float(np.sqrt((sigma_q[read] ** 2) @ direction ** 2)
                                             .mean()), 4),
        "posterior_mean_sd_along": round(float(along_q.std()), 4),
        "prior_samples_on_two_pack_side": {
            "mean": round(float(side.mean()), 3),
            "two_pack_totes": round(float(side[kind[read]].mean()), 3),
            "single_totes": round(float(side[~kind[read]].mean()), 3),
            "totes_with_both_sides": round(float(((side > 0) & (side < 1)).mean()), 3)},
        "decoder": {
            "own_kind_minus_other_kind_loss": round(float(gap.mean()), 4),
            "own_kind_wins": round(float((gap < 0).mean()), 3),
            "instances_with_singles_code": instances(singles_count),
            "instances_with_two_pack_code": instances(packs_count),
            "totes_counting_differently": round(float((singles_count != packs_count).mean()),
                                                3)},
        "truth_auc": {name: round(roc_auc(stats[:, k], kind), 3) for k, name in enumerate(
            ("meeting_share_of_cover", "mean_instance_area", "instance_count"))},
        **({"maskrcnn": repository_path(args.maskrcnn_weights),
            "maskrcnn_instances": instances(maskrcnn_instances(args.maskrcnn_weights, dataset,
                                                               np.flatnonzero(read)))}
           if args.maskrcnn_weights else {}),
        "truth_instances_per_read_tote": instances(stats[read][:, 2]),
        "truth_compartments_per_read_tote": instances(stats[read][:, 3]),
    }
    write_result(args.name, result, markdown(result))


def markdown(r: dict) -> str:
    q, p = r["posterior_mean"], r["prior_mean"]
    side, dec, counts = (r["prior_samples_on_two_pack_side"], r["decoder"],
                         r["truth_instances_per_read_tote"])
    return "\n".join([
        f"# Does z carry the tote's two-pack question? ({r['weights']}, {r['data']})",
        "",
        f"`{r['command']}` at {r['commit']} on {r['machine']}. {r['images']} val totes, "
        f"{r['two_pack_totes']} of them two-pack totes; Fisher's discriminant (shrinkage "
        f"{r['shrinkage']}, chosen by {FOLDS}-fold cross-validation) fitted on the "
        "even-numbered, read on the odd-numbered.",
        "",
        "| along the fitted direction | ROC AUC | gap | gap in within-kind sd |",
        "|---|---|---|---|",
        f"| posterior mean (image and truth) | {q['auc']} | {q['gap']} | {q['gap_in_sd']} |",
        f"| prior mean (image alone) | {p['auc']} | {p['gap']} | {p['gap_in_sd']} |",
        "",
        f"Posterior sd along the direction: {r['posterior_sigma_along']}. "
        f"Prior sd along it: {r['prior_sigma_along']} "
        f"({r['prior_sigma_over_posterior_gap']} of the posterior gap). Of {SAMPLES} prior "
        f"draws per tote, {side['mean']} lie on the two-pack side ({side['two_pack_totes']} "
        f"in two-pack totes, {side['single_totes']} in single totes); "
        f"{side['totes_with_both_sides']} of the totes have draws on both sides.",
        "",
        "The decoder given the two kinds' mean posterior codes: loss with the tote's own "
        f"kind's code minus the other's {dec['own_kind_minus_other_kind_loss']} (own wins in "
        f"{dec['own_kind_wins']} of the totes); {dec['totes_counting_differently']} of the "
        "totes count differently with the two codes.",
        "",
        f"| detections per tote (score >= {DETECTION_SCORE}; they overlap) | two-pack totes "
        "| single totes |",
        "|---|---|---|",
        *(f"| {label} | {c['two_pack_totes']} | {c['single_totes']} |" for label, c in (
            ("decoded with the singles' code", dec["instances_with_singles_code"]),
            ("decoded with the two-packs' code", dec["instances_with_two_pack_code"]),
            *((("MaskRCNN", r["maskrcnn_instances"]),) if "maskrcnn" in r else ()),
            ("ground truth: items", counts),
            ("ground truth: visible compartments", r["truth_compartments_per_read_tote"]))),
        "",
        "What the ground truth's masks hold, ROC AUC for a two-pack tote over all "
        f"{r['images']} totes: " + ", ".join(f"{k.replace('_', ' ')} {v}"
                                             for k, v in r["truth_auc"].items()) + ".",
        ""])


if __name__ == "__main__":
    run_script(main, "tote_bit")
