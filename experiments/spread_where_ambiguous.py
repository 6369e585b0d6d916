"""Does the latent model put its spread where the bags are ambiguous? Per seam between two
touching bags, how often its K prior samples split them, and how often MaskRCNN does.

    python experiments/spread_where_ambiguous.py [--data data/a23] [--split val]
        [--images 100] [--samples 16] [--temperature 1] [--latent W] [--maskrcnn W]
        [--name spread_where_ambiguous]

The seams are those of `lab.seams`: seals of joined packs (one item: merging is
right), flush pairs end to end (the look a seal has, so the place a model cannot decide)
and side by side, and steps. Each image's tote is rebuilt from its seed to find the
seals (picksim.sim.compartments), and checked against the data set's ground truth.
At each seam pixel, `split` is the share of samples that put an
instance boundary within 1 px of it, and the spread 4 split (1 - split) is 1 where half
the samples split and half merge, 0 where they all agree. Interior pixels (3 px or more
from any boundary of the ground truth) get the same spread: there, a boundary is a false
split (a fold taken for a seam). A latent model that knows where it is unsure has more
spread at flush seams than at steps, and splits flush seams where MaskRCNN merges them.

A sample that misses a bag altogether also puts a boundary at its seams, so the seams'
spread holds detection drop-out as well. The second table counts it per bag (bags of at
least 200 visible pixels): the share of samples that find the bag (a mask with IoU >= 0.5),
for bags with a flush neighbour and the others, and how many bags are found by at least
90 % of the samples (the ones a 0.9-confidence mask can keep).
The third table counts whole pairs of touching compartments by the kind of their seam:
the share of pairs that one mask joins (it covers >= 30 % of each: a merge of two bags, or
a pack kept whole at a seal) in MaskRCNN's masks, in the latent's 0.9-confidence masks
(what the robot picks from), in its samples (mean, and the spread 4 s (1 - s) of that
share), and in what its decoder makes of the posterior mean, the code its encoder gives
seeing the ground truth: whether z could split a seam if a draw carried the answer. A
confidence mask shrunk away from a seam leaves the seam's pixels in background, so the
pixel table cannot say what it does there; the pair table can.
The last table (and the picture) is the samples' calibration where it matters: the pairs
that look like a seal (a pack's seal, or two flush bags end to end), binned by the share
of samples joining them, against the share of each bin that is a pack. A model whose
samples know what the image cannot tell joins a pair in s of its samples where a share s
of such pairs are packs; one that is sure at 15 or 16 of 16 but right half the time is the
one whose confidence masks double-pick. Beside it, at the pairs 15 or 16 samples join, how
often the posterior mean's decode joins the packs and the gaps among them. Below it,
whether one draw decides a tote's seal-looking pairs together: for every two such pairs
of a tote on which the samples disagree, the correlation (phi) of their joins across the
K samples. The packs are drawn
pair by pair, so a model that knows what the image cannot tell decides each on its own
(phi near 0); one image-wide z that flips every such seam at once gives phi near 1.
Writes experiments/results/<name>.{json,md,png}; needs a data set and the shipped weights.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
from lab.compartments import MIN_BAG_PX, CompartmentTruth
from lab.inputs import DATA_SET, open_data_set, open_model
from lab.seams import SEAL_LOOKING, SEAM_KINDS, pair_merges, seam_pixels, split_map
from tqdm import tqdm

from picksim.bench.registry import WEIGHTS_DIR
from picksim.errors import run_script
from picksim.provenance import RESULTS, provenance, repository_path, write_result
from segmentation.data import ToteDataset
from segmentation.inference import (
    combine,
    detect,
    detection_set,
    draw_samples,
    prepare,
    sample_generator,
)
from segmentation.maskrcnn import image_tensor
from segmentation.metrics import truths_found
from segmentation.usage import encode

FOUND_SHARE = 0.9  # samples that must find a bag for a 0.9-confidence mask to keep it
P = 0.9  # the confidence masks' p, as the robot table's latent run
# Bins of the share of samples joining a pair; the last holds 15 and 16 of 16, the joins
# that survive 0.9-confidence masks.
JOIN_EDGES = (0.0, 1 / 16, 0.25, 0.5, 0.75, 15 / 16 - 1e-9, 1.0 + 1e-9)


def calibration(looks: list[tuple[bool, float]]) -> list[dict[str, float | int | None]]:
    """Seal-looking pairs (is it a pack's seal, share of samples joining it) binned by that
    share, with the mean share and the share of packs in each bin."""
    is_seal = np.array([seal for seal, _ in looks], bool)
    share = np.array([joined for _, joined in looks], float)
    rows: list[dict[str, float | int | None]] = []
    for lo, hi in zip(JOIN_EDGES[:-1], JOIN_EDGES[1:], strict=True):
        inside = (share >= lo) & (share < hi)
        rows.append({"from": max(lo, 0.0), "to": min(hi, 1.0), "pairs": int(inside.sum()),
                     "samples_joining": float(share[inside].mean()) if inside.any() else None,
                     "seals": float(is_seal[inside].mean()) if inside.any() else None})
    return rows


def calibration_figure(rows: list[dict[str, float | int | None]], base: float, title: str,
                       path: Path) -> None:
    """Share of packs against share of samples joining, per bin, beside the diagonal."""
    fig, ax = plt.subplots(figsize=(4.6, 4.2))
    ax.plot([0, 1], [0, 1], color="grey", lw=1, label="calibrated")
    ax.axhline(base, color="grey", ls=":", lw=1, label=f"base rate {base:.2f}")
    used = [r for r in rows if r["pairs"]]
    ax.scatter([r["samples_joining"] for r in used], [r["seals"] for r in used],
               s=[8 + 2 * r["pairs"] for r in used], color="tab:red", zorder=3)
    for r in used:
        ax.annotate(str(r["pairs"]), (r["samples_joining"], r["seals"]), fontsize=7,
                    xytext=(4, -10), textcoords="offset points")
    ax.set(xlim=(-0.03, 1.03), ylim=(-0.03, 1.03), xlabel="share of samples joining the pair",
           ylabel="share of those pairs that are one pack", title=title)
    ax.title.set_fontsize(9)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


@torch.no_grad()
def posterior_masks(model: torch.nn.Module, dataset: ToteDataset, index: int,
                    image: torch.Tensor) -> np.ndarray:
    """The masks a latent model decodes from its posterior mean for image `index`: the code
    its encoder gives seeing the ground truth, the answer a draw would have to carry."""
    model.train()  # the encoder reads the targets through the training transform
    scene = encode(model, dataset, index)
    model.eval()  # the backbone has no mode-dependent layers: the scene's maps serve
    decoded = model.decode_codes(scene.batch, scene.features, 0, scene.mu_q,
                                 tuple(image.shape[-2:]))
    return detection_set(decoded[0]).masks


def decided_together(joins: list[list[bool]]) -> list[float]:
    """The correlation (phi) across samples of the joins of every two pairs of one tote,
    among the pairs its samples disagree on (a pair all samples agree on has none)."""
    varying = [np.array(j, float) for j in joins if 0 < np.mean(j) < 1]
    return [float(np.corrcoef(a, b)[0, 1]) for a, b in itertools.combinations(varying, 2)]


NAMES = {"seal": "seal of a joined pack (one item: merging is right)",
         "flush_end": "seam of a flush pair (< 10 mm) end to end (looks like a seal)",
         "flush_side": "seam of a flush pair side by side",
         "step": "seam across a height step",
         "interior": "inside a bag (>= 3 px from a seam)"}


def _means(totals: dict[str, dict[str, float]], count: str) -> dict[str, dict[str, float]]:
    """Each kind's sums divided by its `count` entry (nan where there are none)."""
    return {kind: {count: t[count], **{k: t[k] / t[count] if t[count] else float("nan")
                                       for k in t if k != count}}
            for kind, t in totals.items()}


def measure(dataset: ToteDataset, latent: torch.nn.Module, baseline: torch.nn.Module,
            images: int, samples: int, seed: int, temperature: float = 1.0
            ) -> dict[str, Any]:
    """The four tables of the module docstring over the first `images` of `dataset`, the
    latent's samples drawn with the prior's sigma times `temperature`."""
    compartments = CompartmentTruth(dataset)
    sums = {k: {"pixels": 0, "latent_split": 0.0, "latent_spread": 0.0, "maskrcnn_split": 0}
            for k in (*SEAM_KINDS, "interior")}
    bags = {k: {"bags": 0, "latent_found": 0.0, "latent_spread": 0.0, "latent_kept": 0,
                "maskrcnn_found": 0} for k in ("flush_neighbour", "other")}
    pairs = {k: {"pairs": 0, "maskrcnn": 0, "confidence": 0, "posterior": 0, "samples": 0.0,
                 "samples_spread": 0.0} for k in SEAM_KINDS}
    looks: list[tuple[bool, float]] = []
    sure: list[tuple[bool, bool]] = []  # (a pack?, posterior joins it) where 15-16 join
    phis: list[float] = []
    count = min(images, len(dataset))
    for index in tqdm(range(count), desc="images", unit="img"):
        color, height = dataset.arrays(index)
        image = image_tensor(color, height)
        truths = dataset.truth_masks(index).astype(bool)
        parts, item_of = compartments.labels(dataset, index, truths)
        places = seam_pixels(parts, height, item_of)
        draws = draw_samples(latent, image, samples, sample_generator(seed, color, height),
                             temperature)
        split = np.mean([split_map(d.masks, d.scores) for d in draws], axis=0)
        found = detect(baseline, image)
        share = np.mean([truths_found(d.masks, truths) for d in draws], axis=0)
        plain_found = truths_found(found.masks, truths)
        flush_ids = {item_of[int(i)] for i in np.unique(parts[places["flush_end"]
                                                                 | places["flush_side"]])}
        for b in np.nonzero(truths.sum(axis=(1, 2)) >= MIN_BAG_PX)[0]:
            t = bags["flush_neighbour" if b + 1 in flush_ids else "other"]
            t["bags"] += 1
            t["latent_found"] += float(share[b])
            t["latent_spread"] += float(4 * share[b] * (1 - share[b]))
            t["latent_kept"] += int(share[b] >= FOUND_SHARE)
            t["maskrcnn_found"] += int(plain_found[b])
        merges = pair_merges(parts, height, item_of, MIN_BAG_PX, {
            "maskrcnn": found.masks, "confidence": combine(draws, "confidence", P).masks,
            "posterior": posterior_masks(latent, dataset, index, image)},
            [d.masks for d in draws])
        looks += [(row["kind"] == "seal", row["samples"]) for row in merges
                  if row["kind"] in SEAL_LOOKING]
        sure += [(row["kind"] == "seal", row["posterior"]) for row in merges
                 if row["kind"] in SEAL_LOOKING and row["samples"] >= JOIN_EDGES[-2]]
        phis += decided_together([row["joins"] for row in merges
                                  if row["kind"] in SEAL_LOOKING])
        for row in merges:
            t = pairs[row["kind"]]
            t["pairs"] += 1
            t["maskrcnn"] += int(row["maskrcnn"])
            t["confidence"] += int(row["confidence"])
            t["posterior"] += int(row["posterior"])
            t["samples"] += row["samples"]
            t["samples_spread"] += 4 * row["samples"] * (1 - row["samples"])
        plain = split_map(found.masks, found.scores)
        for kind, where in places.items():
            s = sums[kind]
            s["pixels"] += int(where.sum())
            s["latent_split"] += float(split[where].sum())
            s["latent_spread"] += float((4 * split * (1 - split))[where].sum())
            s["maskrcnn_split"] += int(plain[where].sum())
    return {"images": count, "rows": _means(sums, "pixels"), "bags": _means(bags, "bags"),
            "pairs": _means(pairs, "pairs"), "calibration": calibration(looks),
            "seal_looking_pairs": len(looks),
            "seal_looking_packs": pairs["seal"]["pairs"] / max(len(looks), 1),
            "decided_together": {"pairs_of_pairs": len(phis),
                                 "mean_phi": float(np.mean(phis)) if phis else None,
                                 "phi_quartiles": np.percentile(phis, [25, 50, 75]).tolist()
                                 if phis else None},
            # of the seal-looking pairs a mask set joins, the share that are packs
            "joins_that_are_packs": {k: pairs["seal"][k] / max(sum(
                pairs[kind][k] for kind in SEAL_LOOKING), 1) for k in ("maskrcnn",
                                                                     "confidence",
                                                                     "posterior")},
            "sure_pairs": {
                "packs": sum(seal for seal, _ in sure),
                "packs_posterior_joins": sum(seal and j for seal, j in sure),
                "gaps": sum(not seal for seal, _ in sure),
                "gaps_posterior_joins": sum(not seal and j for seal, j in sure)}}


def markdown(result: dict[str, Any], name: str) -> str:
    """The result's tables, as the .md file beside its JSON."""
    md = [f"# Where the latent model's samples disagree ({result['images']} "
          f"{result['split']} images, K = {result['K']}"
          + (f", prior sigma x {result['temperature']:g}" if result["temperature"] != 1 else "")
          + ")", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}).", "",
          "| pixels | count | latent: share of samples splitting there | latent spread "
          "4 s (1 - s) | MaskRCNN splits there |", "|---|---|---|---|---|"]
    for kind, r in result["rows"].items():
        md.append(f"| {NAMES[kind]} | {r['pixels']} | {r['latent_split']:.3f} | "
                  f"{r['latent_spread']:.3f} | {r['maskrcnn_split']:.3f} |")
    md += ["", "At a seam, splitting is right; at a seal and inside a bag it is a false split. "
           "Spread 1: half the samples split, half merge; 0: all agree.", "",
           "| bags | count | latent: share of samples finding it | spread 4 s (1 - s) | "
           f"found by >= {FOUND_SHARE:.0%} of samples | MaskRCNN finds it |",
           "|---|---|---|---|---|---|"]
    for kind, r in result["bags"].items():
        md.append(f"| {kind.replace('_', ' ')} | {r['bags']} | {r['latent_found']:.3f} | "
                  f"{r['latent_spread']:.3f} | {r['latent_kept']:.3f} | "
                  f"{r['maskrcnn_found']:.3f} |")
    md += ["", "| touching pairs (>= 200 px each) | count | MaskRCNN: one mask joins them | "
           f"latent {P:g}-confidence masks join them | latent samples joining them | "
           "spread 4 s (1 - s) | latent's posterior mean (the truth's code) joins them |",
           "|---|---|---|---|---|---|---|"]
    for kind, r in result["pairs"].items():
        md.append(f"| {NAMES[kind]} | {r['pairs']} | {r['maskrcnn']:.3f} | "
                  f"{r['confidence']:.3f} | {r['samples']:.3f} | {r['samples_spread']:.3f} | "
                  f"{r['posterior']:.3f} |")
    packs = result["joins_that_are_packs"]
    md += ["", "At a seal, joining is right (the pack kept whole); at every other seam it is "
           "a merge of two bags, the robot's double pick. Of the seal-looking pairs "
           f"({result['seal_looking_pairs']}, {result['seal_looking_packs']:.0%} of them "
           f"packs) that a mask set joins, packs are {packs['maskrcnn']:.0%} for MaskRCNN "
           f"and {packs['confidence']:.0%} for the latent's confidence masks.", "",
           "| seal-looking pairs, by share of samples joining them | pairs | mean share "
           "joining | share that are one pack |", "|---|---|---|---|"]
    for r in result["calibration"]:
        mean = "" if r["samples_joining"] is None else f"{r['samples_joining']:.2f}"
        seals = "" if r["seals"] is None else f"{r['seals']:.2f}"
        md.append(f"| {r['from']:.2f} - {r['to']:.2f} | {r['pairs']} | {mean} | {seals} |")
    sure = result["sure_pairs"]
    md += ["", f"Where 15 or 16 samples join ({sure['packs']} packs, {sure['gaps']} gaps), "
           f"the posterior mean's decode joins {sure['packs_posterior_joins']} of the packs "
           f"and {sure['gaps_posterior_joins']} of the gaps."]
    together = result["decided_together"]
    if together["pairs_of_pairs"]:
        md += ["", f"Decided together: {together['pairs_of_pairs']} pairs of seal-looking "
               "pairs of one tote that the samples disagree on; their joins correlate phi = "
               f"{together['mean_phi']:.2f} on average (quartiles "
               + ", ".join(f"{q:.2f}" for q in together["phi_quartiles"]) + "); 0: each "
               "decided on its own, 1: one draw decides both."]
    md += ["", f"![calibration at seal-looking pairs]({name}.png)"]
    return "\n".join(md) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--split", default="val")
    parser.add_argument("--images", type=int, default=100)
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--temperature", type=float, default=1.0,
                        help="the prior's sigma times this (1: the model's own prior)")
    parser.add_argument("--latent", default=str(WEIGHTS_DIR / "latent_conv.pt"))
    parser.add_argument("--maskrcnn", default=str(WEIGHTS_DIR / "maskrcnn.pt"))
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--name", default="spread_where_ambiguous")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    dataset = open_data_set(args.data, args.split)
    latent = prepare(open_model(args.latent, "latent"))
    baseline = prepare(open_model(args.maskrcnn, "maskrcnn"))
    if args.temperature <= 0:
        print("spread_where_ambiguous: --temperature must be positive", file=sys.stderr)
        sys.exit(2)
    measured = measure(dataset, latent, baseline, args.images, args.samples, args.seed,
                       args.temperature)
    result = {**provenance(), "data": args.data, "split": args.split,
              "images": measured.pop("images"), "K": args.samples, "seed": args.seed,
              "temperature": args.temperature,
              "weights": {"latent": repository_path(args.latent),
                          "maskrcnn": repository_path(args.maskrcnn)}, **measured}
    calibration_figure(result["calibration"], result["seal_looking_packs"],
                       f"{repository_path(args.latent)}, {result['images']} {args.split} totes",
                       RESULTS / f"{args.name}.png")
    write_result(args.name, result, markdown(result, args.name))


if __name__ == "__main__":
    run_script(main, "spread_where_ambiguous")
