"""Does one image-wide z carry a question the whole tote shares? On totes whose main
product is a two-pack or not, decided once per tote (`assets/totes/two_pack_totes.json`),
how well a global latent's posterior mean and prior mean tell the two kinds apart, and
whether the prior's spread covers the gap where the image cannot tell.

    python experiments/tote_bit.py [--weights assets/weights/latent.pt] [--data data/a23t]
        [--images 100] [--name tote_bit]

Each validation tote is rebuilt from its seed to find its packs (a two-pack tote: some
visible item has two compartments). The direction along which the two kinds' posterior
means differ is fitted on the even-numbered scenes and read on the odd ones, so the
separations below are not fitted to the scenes they are measured on:

- `auc`: ROC AUC of the projection predicting a two-pack tote (0.5: no information);
- `gap_in_sd`: the two kinds' mean projections apart, in their pooled within-kind sd;
- `prior_sigma_along`: the prior's sd along the direction, against `posterior_gap`, the
  two kinds' posterior means apart along it: samples span both answers only where the
  prior's sd is a fair share of that gap.

Beside them, how much of the answer the ground truth's masks hold in plain statistics
(`truth_auc`, ROC AUC for a two-pack tote, below 0.5 where low values mean two-packs):
the share of the bags' pixels on a meeting line (what the global truth path adds,
`segmentation.latent.image_truth`), the mean instance area and the instance count. An
encoder that reads the truth could pass this much on.

Writes experiments/results/<name>.{json,md}; needs the data set (its command below) and
a global latent's weights.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import torch
from tqdm import tqdm

from picksim.bench.registry import WEIGHTS_DIR
from picksim.protocol import open_data_set
from picksim.provenance import ROOT, provenance, repository_path
from picksim.sim.data_compartments import CompartmentTruth
from segmentation.checkpoint import load
from segmentation.latent import LatentEncoder, image_truth
from segmentation.metrics import roc_auc
from segmentation.usage import encode

TWO_PACK_DATA = ("picksim generate --scenes 2400 --split train=2000,val=200,test=200 "
                 "--out data/a23t --workers 2 --config assets/totes/two_pack_totes.json")


def separation(values: np.ndarray, kind: np.ndarray) -> dict[str, float]:
    """How well a one-dimensional projection tells the kinds apart (`kind` True: two-pack)."""
    a, b = values[kind], values[~kind]
    pooled = np.sqrt((a.var(ddof=1) * (len(a) - 1) + b.var(ddof=1) * (len(b) - 1))
                     / (len(a) + len(b) - 2))
    return {"auc": round(roc_auc(values, kind), 3),
            "gap": round(float(a.mean() - b.mean()), 4),
            "gap_in_sd": round(float((a.mean() - b.mean()) / pooled), 3)}


def fitted_direction(mu_q: np.ndarray, kind: np.ndarray) -> np.ndarray:
    """Unit vector from the singles' mean posterior to the two-packs' mean posterior."""
    step = mu_q[kind].mean(axis=0) - mu_q[~kind].mean(axis=0)
    return step / np.linalg.norm(step)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", default=str(WEIGHTS_DIR / "latent.pt"))
    parser.add_argument("--data", default="data/a23t")
    parser.add_argument("--images", type=int, default=100)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--name", default="tote_bit")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    dataset = open_data_set(args.data, "val", "tote_bit")
    if dataset.info["scene_config"].get("joined_pair_scope") != "tote":
        print(f"tote_bit: {args.data} decides packs per pair, not per tote; make the data "
              f"set first: `{TWO_PACK_DATA}`", file=sys.stderr)
        sys.exit(2)
    model, _, _ = load(args.weights, "latent")
    if not isinstance(model.encoder, LatentEncoder):
        print(f"tote_bit: {args.weights} has no global z", file=sys.stderr)
        sys.exit(2)
    packs = CompartmentTruth(dataset)
    model.train()  # the encoder reads the targets through the training transform
    rows = []
    with torch.no_grad():
        for index in tqdm(range(min(args.images, len(dataset))), desc="images", unit="img"):
            truths = dataset.truth_masks(index).astype(bool)
            _, item_of = packs.labels(dataset, index, truths)
            scene = encode(model, dataset, index)
            masks = torch.from_numpy(truths)
            rows.append((any(label != item for label, item in item_of.items()),
                         scene.mu_q[0].numpy(), scene.mu_p[0].numpy(),
                         (0.5 * scene.logvar_p[0]).exp().numpy(),
                         (float(image_truth([{"masks": masks}])[0, 1]),
                          float(truths.sum()) / max(len(truths), 1), len(truths))))
    kind = np.array([r[0] for r in rows])
    mu_q, mu_p, sigma_p = (np.stack([r[k] for r in rows]) for k in (1, 2, 3))
    fit, read = np.arange(len(rows)) % 2 == 0, np.arange(len(rows)) % 2 == 1
    if min(kind[fit].sum(), (~kind[fit]).sum(), kind[read].sum(), (~kind[read]).sum()) < 2:
        print("tote_bit: too few totes of each kind; use more --images", file=sys.stderr)
        sys.exit(2)
    stats = np.array([r[4] for r in rows])
    direction = fitted_direction(mu_q[fit], kind[fit])
    along_q, along_p = mu_q[read] @ direction, mu_p[read] @ direction
    sigma_along = np.sqrt((sigma_p[read] ** 2) @ direction ** 2)
    posterior = separation(along_q, kind[read])
    result = {
        **provenance(), "weights": repository_path(args.weights),
        "data": repository_path(args.data), "images": len(rows),
        "two_pack_totes": int(kind.sum()),
        "posterior_mean": posterior, "prior_mean": separation(along_p, kind[read]),
        "prior_sigma_along": round(float(sigma_along.mean()), 4),
        "prior_sigma_over_posterior_gap": round(float(sigma_along.mean()
                                                      / abs(posterior["gap"])), 3),
        "posterior_mean_sd_along": round(float(along_q.std()), 4),
        "truth_auc": {name: round(roc_auc(stats[:, k], kind), 3) for k, name in enumerate(
            ("meeting_share_of_cover", "mean_instance_area", "instance_count"))},
    }
    out = ROOT / "experiments" / "results"
    (out / f"{args.name}.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / f"{args.name}.md").write_text(markdown(result))
    print(markdown(result))


def markdown(r: dict) -> str:
    q, p = r["posterior_mean"], r["prior_mean"]
    return "\n".join([
        f"# Does z carry the tote's two-pack question? ({r['weights']}, {r['data']})",
        "",
        f"`{r['command']}` at {r['commit']} on {r['machine']}. {r['images']} val totes, "
        f"{r['two_pack_totes']} of them two-pack totes; direction fitted on the even-numbered, "
        "read on the odd-numbered.",
        "",
        "| along the fitted direction | ROC AUC | gap | gap in within-kind sd |",
        "|---|---|---|---|",
        f"| posterior mean (image and truth) | {q['auc']} | {q['gap']} | {q['gap_in_sd']} |",
        f"| prior mean (image alone) | {p['auc']} | {p['gap']} | {p['gap_in_sd']} |",
        "",
        f"Prior sd along the direction: {r['prior_sigma_along']} "
        f"({r['prior_sigma_over_posterior_gap']} of the posterior gap).",
        "",
        "What the ground truth's masks hold, ROC AUC for a two-pack tote over all "
        f"{r['images']} totes: " + ", ".join(f"{k.replace('_', ' ')} {v}"
                                             for k, v in r["truth_auc"].items()) + ".",
        ""])


if __name__ == "__main__":
    main()
