"""Can the decoder split a tote's gaps and keep its seals whole, given the best code there
is? Per tote, the code found by gradient descent on the decoder's own MaskRCNN loss against
the ground truth (`segmentation.usage.best_code`: from the prior mean, the decoder's
weights fixed, its RoI heads scored on the boxes that decide merging, every compartment's
own and every touching pair's union), decoded beside the prior mean and the posterior
mean; per kind of seam between touching bags, the share of pairs one mask joins.

    python experiments/best_code.py [--data data/a23] [--split val] [--images 60]
        [--steps 40] [--lr 0.1] [--latent assets/weights/latent_conv.pt] [--name best_code]

Why: decoded from its posterior mean, the paper's global model still joins 63 % of the
flush end-to-end gaps (spread_where_ambiguous_probe.md), so z does not carry which of a
tote's seal-looking seams are gaps. Either the encoder does not find it, or no code can
say it to this decoder: one code for the whole image, read by 3 x 3 convs at every pixel,
acts on a seam through what the features there look like, and a tote's seals and gaps
look alike. If the best code splits the gaps and keeps the seals, the decoder can read it
and the encoder is what fails; if it cannot do better at the gaps without splitting the
seals, the path from z to the masks is what fails, and no encoder or prior can mend it.
Beside it, the ceiling of a code that could only merge or split all of a tote's
seal-looking seams at once: the share right if each tote took the side its majority is;
and the same shares by how many seal-looking pairs a tote holds (one code for a whole
tote can be right at a tote's one such pair, and tends to the ceiling as it holds more).
Writes experiments/results/<name>.{json,md}; needs a data set and a latent checkpoint.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
import torch
from lab.compartments import MIN_BAG_PX, CompartmentTruth
from lab.inputs import DATA_SET, open_data_set, open_model
from lab.seams import SEAL_LOOKING, SEAM_KINDS, pair_merges, touching_pairs
from tqdm import tqdm

from picksim.bench.registry import WEIGHTS_DIR
from picksim.errors import run_script
from picksim.provenance import provenance, repository_path, write_result
from segmentation.data import ToteDataset
from segmentation.inference import detection_set, prepare
from segmentation.latent import LatentMaskRCNN
from segmentation.usage import best_code, encode

CODES = ("prior_mean", "posterior_mean", "best_code")
NAMES = {"seal": "seal of a joined pack (joining is right)",
         "flush_end": "flush pair end to end (looks like a seal)",
         "flush_side": "flush pair side by side", "step": "across a height step"}


def deciding_boxes(parts: np.ndarray, pairs: list[tuple[int, int, str]]) -> np.ndarray:
    """(M, 4) x0, y0, x1, y1 boxes whose scores decide merging and splitting: every
    compartment's own, and every touching pair's union (a pack's whole where they are its
    two compartments, a merge of two bags elsewhere)."""
    def box(where: np.ndarray) -> list[float]:
        rows, cols = np.nonzero(where)
        return [cols.min(), rows.min(), cols.max() + 1, rows.max() + 1]

    own = [box(parts == i) for i in np.unique(parts) if i > 0]
    unions = [box((parts == i) | (parts == j)) for i, j, _ in pairs]
    return np.array(own + unions, np.float32).reshape(-1, 4)


def tote_codes(model: LatentMaskRCNN, dataset: ToteDataset, index: int, size: tuple[int, int],
               boxes: np.ndarray, steps: int, lr: float
               ) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Image `index`'s masks (in its `size`) decoded from each of CODES (the best code
    searched on `boxes`, `deciding_boxes`, from the prior mean: where inference starts),
    and the search: the loss at the prior mean and at the best code, and how far the code
    moved (in the prior's sigmas)."""
    model.train()  # the encoder and the losses read the targets through the training transform
    with torch.no_grad():
        scene = encode(model, dataset, index)
    proposals = torch.from_numpy(boxes) * (scene.batch.image_sizes[0][0] / size[0])
    found, curve = best_code(model, scene, scene.mu_p, proposals, steps, lr, seed=index)
    model.eval()  # the backbone and prior have no mode-dependent layers: the scene's maps serve
    codes = torch.cat([scene.mu_p, scene.mu_q, found])
    decoded = model.decode_codes(scene.batch, scene.features, 0, codes, size)
    moved = float(((found - scene.mu_p) / (0.5 * scene.logvar_p).exp()).norm())
    return ({name: detection_set(d).masks for name, d in zip(CODES, decoded, strict=True)},
            {"loss_prior_mean": curve[0], "loss_best_code": curve[-1],
             "moved_prior_sigmas": moved})


def one_choice_right(kinds: list[str]) -> int:
    """Of one tote's seal-looking pairs, how many a code that merges all or splits all of
    them gets right at best (the majority's side)."""
    seals = sum(k == "seal" for k in kinds)
    return max(seals, len(kinds) - seals)


def measure(model: LatentMaskRCNN, dataset: ToteDataset, images: int, steps: int, lr: float
            ) -> dict[str, Any]:
    """The pair table per code, the losses of the search and the one-choice ceiling over the
    first `images` of `dataset`."""
    compartments = CompartmentTruth(dataset)
    pairs = {k: {"pairs": 0, **{c: 0 for c in CODES}} for k in SEAM_KINDS}
    search: dict[str, list[float]] = {}
    totes = []
    count = min(images, len(dataset))
    for index in tqdm(range(count), desc="totes", unit="tote"):
        _, height = dataset.arrays(index)
        truths = dataset.truth_masks(index).astype(bool)
        parts, item_of = compartments.labels(dataset, index, truths)
        boxes = deciding_boxes(parts, touching_pairs(parts, height, item_of))
        masks, found = tote_codes(model, dataset, index, height.shape, boxes, steps, lr)
        for key, value in found.items():
            search.setdefault(key, []).append(value)
        rows = pair_merges(parts, height, item_of, MIN_BAG_PX, masks)
        looking = [row for row in rows if row["kind"] in SEAL_LOOKING]
        totes.append({"seal_looking": len(looking),
                      "one_choice": one_choice_right([row["kind"] for row in looking]),
                      **{c: sum(row[c] == (row["kind"] == "seal") for row in looking)
                         for c in CODES}})
        for row in rows:
            t = pairs[row["kind"]]
            t["pairs"] += 1
            for c in CODES:
                t[c] += int(row[c])
    return {"images": count,
            "pairs": {k: {"pairs": t["pairs"], **{c: t[c] / t["pairs"] if t["pairs"]
                                                   else None for c in CODES}}
                      for k, t in pairs.items()},
            "search": {k: float(np.mean(v)) for k, v in search.items()},
            "seal_looking_pairs": sum(t["seal_looking"] for t in totes),
            "one_choice_ceiling": sum(t["one_choice"] for t in totes) / max(
                sum(t["seal_looking"] for t in totes), 1),
            "by_seal_looking_pairs": by_seal_looking(totes), "totes": totes}


TOTE_BINS = ((1, 2), (3, 4), (5, 6), (7, 99))  # seal-looking pairs in a tote


def by_seal_looking(totes: list[dict[str, int]]) -> list[dict[str, Any]]:
    """Per bin of TOTE_BINS (totes by their count of seal-looking pairs): totes, pairs, the
    share of those pairs each code gets right and the one-choice ceiling. One code for a
    whole tote should do well where it has one such pair and fall toward the ceiling as
    it has more."""
    rows = []
    for lo, hi in TOTE_BINS:
        inside = [t for t in totes if lo <= t["seal_looking"] <= hi]
        n = sum(t["seal_looking"] for t in inside)
        rows.append({"from": lo, "to": hi, "totes": len(inside), "pairs": n,
                     **{k: sum(t[k] for t in inside) / n if n else None
                        for k in (*CODES, "one_choice")}})
    return rows


def seal_looking_right(pairs: dict[str, dict[str, Any]], code: str) -> float:
    """The share of seal-looking pairs a code's masks get right: seals joined, gaps not."""
    seal, gap = pairs["seal"], pairs["flush_end"]
    right = seal[code] * seal["pairs"] + (1 - gap[code]) * gap["pairs"]
    return right / max(seal["pairs"] + gap["pairs"], 1)


def markdown(result: dict[str, Any]) -> str:
    """The result's tables, as the .md file beside its JSON."""
    md = [f"# The best code a decoder can be handed ({result['images']} {result['split']} "
          f"totes, {result['steps']} steps of Adam at lr {result['lr']:g})", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}), "
          f"`{result['weights']}`.", "",
          "| touching pairs (>= 200 px each): one mask joins them | pairs | prior mean | "
          "posterior mean | best code |", "|---|---|---|---|---|"]
    for kind, r in result["pairs"].items():
        cells = " | ".join("" if r[c] is None else f"{r[c]:.2f}" for c in CODES)
        md.append(f"| {NAMES[kind]} | {r['pairs']} | {cells} |")
    right = {c: seal_looking_right(result["pairs"], c) for c in CODES}
    s = result["search"]
    md += ["", f"Seal-looking pairs right (seals joined, gaps split), of "
           f"{result['seal_looking_pairs']}: prior mean {right['prior_mean']:.0%}, posterior "
           f"mean {right['posterior_mean']:.0%}, best code {right['best_code']:.0%}; a code "
           f"that merges or splits all of a tote's at once: at most "
           f"{result['one_choice_ceiling']:.0%}.", "",
           "Loss (`segmentation.usage.code_loss`, on the deciding boxes) at the prior mean "
           f"{s['loss_prior_mean']:.3f}, at the best code {s['loss_best_code']:.3f}; the "
           f"best code lies {s['moved_prior_sigmas']:.1f} prior sigmas from the prior mean.",
           "", "| totes by their seal-looking pairs | totes | pairs | right: prior mean | "
           "posterior mean | best code | one choice per tote, at most |",
           "|---|---|---|---|---|---|---|"]
    for r in result["by_seal_looking_pairs"]:
        span = f"{r['from']}+" if r["to"] >= TOTE_BINS[-1][1] else f"{r['from']}-{r['to']}"
        cells = " | ".join("" if r[k] is None else f"{r[k]:.2f}"
                           for k in (*CODES, "one_choice"))
        md.append(f"| {span} | {r['totes']} | {r['pairs']} | {cells} |")
    md += [""]
    return "\n".join(md)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--split", default="val")
    parser.add_argument("--images", type=int, default=60)
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--lr", type=float, default=0.1)
    parser.add_argument("--latent", default=str(WEIGHTS_DIR / "latent_conv.pt"))
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--name", default="best_code")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    dataset = open_data_set(args.data, args.split)
    model = prepare(open_model(args.latent, "latent"))
    for p in model.parameters():
        p.requires_grad_(False)  # only the code is searched
    measured = measure(model, dataset, args.images, args.steps, args.lr)
    result = {**provenance(), "data": args.data, "split": args.split, "steps": args.steps,
              "lr": args.lr, "weights": repository_path(args.latent), **measured}
    write_result(args.name, result, markdown(result))


if __name__ == "__main__":
    run_script(main, "best_code")
