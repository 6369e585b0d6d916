"""How far does one prior draw of a global latent move its masks, and how far along the
tote's answer do the prior's draws reach? On totes whose two-pack question is one per tote,
`tote_bit.py` found that the encoder reads the answer, the prior's draws straddle it and
(with the area truth path) the decoder acts on the two kinds' mean codes; yet the samples
split end-to-end gaps all together (`spread_where_ambiguous.py`). This says which link
keeps them together.

    python experiments/draw_response.py --weights W [--data data/a23t] [--images 200]
        [--samples 16] [--name draw_response]

The two kinds' mean posterior codes (c0: totes of singles, c1: two-pack totes) come from
the even-numbered val totes. Each odd-numbered tote is decoded with the K draws `picksim
run` makes from its prior (the generator seeded from the image) and with c0 and c1. Per
decode:

- `t`, its position along the step from c0 (0) to c1 (1): (z - c0).(c1 - c0) / |c1 - c0|^2;
- the share of the tote's end-to-end gap pixels and of its seal pixels (`picksim.bench.
  seams`) that its masks split, and its detections (score >= 0.5).
Each draw is also decoded projected onto the line through c0 and c1 (its parts across the
step dropped), and its distance from that line is set beside the posterior means'.

What the JSON holds:
- `kind_codes`: what the whole step c0 -> c1 does to the masks: the decoder's response to
  the answer the encoder gives;
- `t`: how far the prior's draws move along the step (within-tote sd, 5-95 % range);
- `draws.plain`: how much their masks differ (within-tote sd of each read), the
  within-tote slope of each read on t and the share of its variance t explains (R^2). The
  slope times the draws' sd of t is the spread the step alone would give them.
  `draws.projected`: the same for the projected draws;
- `off_step`: the mean distance from the line of the draws, of the prior means and of the
  fitting totes' posterior means (what the decoder was trained on).

If c0 and c1 split gaps at very different rates but the draws barely move along the step,
what is missing is the prior's spread. If the draws span the step but their masks do not
follow t while the projected draws' do, it is the draws' parts across the step, away from
where the posterior puts its codes. The figure plots t against the gap share per draw,
plain and projected, beside the kinds' codes.

Writes experiments/results/<name>.{json,md,png}; needs the two-pack data set (its command
below) and a global latent's weights.
"""

from __future__ import annotations

import argparse
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
from lab.compartments import CompartmentTruth
from lab.inputs import TWO_PACK_DATA_SET, open_global_latent, open_two_pack_data_set
from lab.seams import seam_pixels, split_map
from tqdm import tqdm

from picksim.errors import run_script
from picksim.provenance import RESULTS, provenance, repository_path, write_result
from segmentation.inference import detection_set, sample_generator
from segmentation.maskrcnn import image_tensor
from segmentation.usage import DETECTION_SCORE, encode

SHARES = ("gap", "seal")  # seam pixels whose split share each decode is read at
T_BINS = (-np.inf, 0.2, 0.4, 0.6, 0.8, np.inf)  # positions along the step, for the response


def step_position(z: np.ndarray, singles: np.ndarray, two_packs: np.ndarray) -> np.ndarray:
    """Position of each code (rows of z) along the step from the singles' code (0) to the
    two-packs' code (1); directions across the step do not count."""
    step = two_packs - singles
    return (z - singles) @ step / (step @ step)


def off_step(z: np.ndarray, singles: np.ndarray, two_packs: np.ndarray) -> np.ndarray:
    """Each code's distance from the line through the two kinds' codes."""
    t = step_position(z, singles, two_packs)
    return np.linalg.norm(z - singles - t[:, None] * (two_packs - singles), axis=1)


def within_tote_fit(ts: list[np.ndarray], ys: list[np.ndarray]) -> dict[str, float]:
    """Pooled within-tote least squares of y on t (each tote's means removed, so totes that
    differ in both do not make a slope): the slope and the share of y's within-tote
    variance that t explains."""
    tc = np.concatenate([t - t.mean() for t in ts])
    yc = np.concatenate([y - y.mean() for y in ys])
    txx, tyy, txy = tc @ tc, yc @ yc, tc @ yc
    return {"slope": round(float(txy / txx), 4) if txx > 0 else float("nan"),
            "r2": round(float(txy ** 2 / (txx * tyy)), 4) if txx > 0 and tyy > 0 else 0.0}


def binned_response(ts: np.ndarray, ys: np.ndarray) -> list[dict[str, float]]:
    """Mean of y per bin of t (T_BINS; None: open), the decoder's response along the step
    read from the draws that land there."""
    rows = []
    for low, high in zip(T_BINS[:-1], T_BINS[1:], strict=True):
        inside = (ts >= low) & (ts < high)
        rows.append({"t_from": None if low == -np.inf else low,
                     "t_to": None if high == np.inf else high, "draws": int(inside.sum()),
                     "mean": round(float(ys[inside].mean()), 4) if inside.any() else None})
    return rows


def decode_reads(detections: list[dict[str, torch.Tensor]], places: dict[str, np.ndarray]
                 ) -> dict[str, np.ndarray]:
    """Per decoded set: the share of gap and seal pixels it splits (nan where the tote has
    none) and its detections (score >= DETECTION_SCORE)."""
    where = {"gap": places["flush_end"], "seal": places["seal"]}
    reads: dict[str, list[float]] = {**{s: [] for s in SHARES}, "detections": []}
    for d in detections:
        found = detection_set(d)
        split = split_map(found.masks, found.scores)
        for s in SHARES:
            reads[s].append(float(split[where[s]].mean()) if where[s].any() else float("nan"))
        reads["detections"].append(float((found.scores >= DETECTION_SCORE).sum()))
    return {k: np.array(v) for k, v in reads.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", required=True, help="a global latent's checkpoint")
    parser.add_argument("--data", default=TWO_PACK_DATA_SET)
    parser.add_argument("--images", type=int, default=200)
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--name", default="draw_response")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    dataset = open_two_pack_data_set(args.data, "val")
    model = open_global_latent(args.weights)
    packs = CompartmentTruth(dataset)
    count = min(args.images, len(dataset))
    labelled, kinds = [], []  # each tote rebuilt once: its compartments and its kind
    for i in tqdm(range(count), desc="compartments", unit="img"):
        truths = dataset.truth_masks(i).astype(bool)
        labelled.append(packs.labels(dataset, i, truths))
        kinds.append(len(labelled[-1][1]) > len(truths))  # more compartments than items
    kinds = np.array(kinds)
    fit = np.arange(count) % 2 == 0
    if min(kinds[fit].sum(), (~kinds[fit]).sum(), kinds[~fit].sum()) < 2:
        print("draw_response: too few totes of each kind; use more --images", file=sys.stderr)
        sys.exit(2)
    model.train()  # the encoder reads the targets through the training transform
    with torch.no_grad():
        mu_q = np.stack([encode(model, dataset, int(i)).mu_q[0].numpy()
                         for i in tqdm(np.flatnonzero(fit), desc="encoder", unit="img")])
    singles, two_packs = (mu_q[kinds[fit] == k].mean(axis=0) for k in (False, True))
    codes = torch.from_numpy(np.stack([singles, two_packs])).float()
    model.eval()
    totes = []
    with torch.no_grad():
        for index in tqdm(np.flatnonzero(~fit), desc="draws", unit="img"):
            color, height = dataset.arrays(int(index))
            parts, item_of = labelled[index]
            places = seam_pixels(parts, height, item_of)
            image = image_tensor(color, height)
            batch, _ = model.transform([image])
            features = model.backbone(batch.tensors)
            mu_p, logvar_p = model.prior(features)
            z = model.draw(mu_p[0], logvar_p[0], args.samples,
                           sample_generator(args.seed, color, height))
            t = step_position(z.numpy(), singles, two_packs)
            projected = codes[0] + torch.from_numpy(t).float()[:, None] * (codes[1] - codes[0])
            decoded = model.decode_codes(batch, features, 0, torch.cat([z, projected, codes]),
                                         tuple(image.shape[-2:]))
            reads = decode_reads(decoded, places)
            k = args.samples
            totes.append({"two_pack": bool(kinds[index]), "t": t,
                          "t_prior_mean": float(step_position(mu_p[0].numpy(), singles,
                                                              two_packs)),
                          "off_step": off_step(z.numpy(), singles, two_packs),
                          "off_step_prior_mean": float(off_step(mu_p[0].numpy()[None], singles,
                                                                two_packs)[0]),
                          **{r: v[:k] for r, v in reads.items()},
                          **{f"{r}_projected": v[k:2 * k] for r, v in reads.items()},
                          **{f"{r}_codes": v[2 * k:] for r, v in reads.items()}})
    result = {**provenance(), "weights": repository_path(args.weights),
              "data": repository_path(args.data), "images": count, "K": args.samples,
              "seed": args.seed, "step_length": round(float(np.linalg.norm(two_packs - singles)),
                                                      4),
              **summary(totes),
              "off_step_posterior_means": round(float(off_step(mu_q, singles, two_packs).mean()),
                                                4)}
    figure(totes, RESULTS / f"{args.name}.png", repository_path(args.weights))
    write_result(args.name, result, markdown(result, args.name))


def summary(totes: list[dict]) -> dict:
    """The kinds' codes' reads, where the draws lie along the step and how their reads
    move with it (see the module's docstring)."""
    t_all = np.concatenate([r["t"] for r in totes])
    kind_codes: dict[str, dict[str, float]] = {}
    draws: dict[str, dict[str, dict[str, float]]] = {"plain": {}, "projected": {}}
    for read in (*SHARES, "detections"):
        have = [r for r in totes if not np.isnan(r[f"{read}_codes"]).any()]
        codes = np.stack([r[f"{read}_codes"] for r in have])
        kind_codes[read] = {"totes": len(have), "singles_code": round(float(codes[:, 0].mean()), 4),
                            "two_packs_code": round(float(codes[:, 1].mean()), 4)}
        for name, key in (("plain", read), ("projected", f"{read}_projected")):
            fit = within_tote_fit([r["t"] for r in have], [r[key] for r in have])
            draws[name][read] = {
                "mean": round(float(np.mean([r[key].mean() for r in have])), 4),
                "within_tote_sd": round(float(np.mean([r[key].std() for r in have])), 4),
                **fit, "spread_from_step": round(abs(fit["slope"]) * float(
                    np.mean([r["t"].std() for r in have])), 4)}
    return {"totes": len(totes), "two_pack_totes": int(sum(r["two_pack"] for r in totes)),
            "kind_codes": kind_codes,
            "t": {"prior_mean": round(float(np.mean([r["t_prior_mean"] for r in totes])), 4),
                  "within_tote_sd": round(float(np.mean([r["t"].std() for r in totes])), 4),
                  "p5": round(float(np.percentile(t_all, 5)), 4),
                  "p95": round(float(np.percentile(t_all, 95)), 4),
                  "share_beyond_codes": round(float(((t_all < 0) | (t_all > 1)).mean()), 4)},
            "off_step": {"prior_draws": round(float(np.mean([r["off_step"].mean()
                                                             for r in totes])), 4),
                         "prior_means": round(float(np.mean([r["off_step_prior_mean"]
                                                             for r in totes])), 4)},
            "draws": draws,
            "gap_response_in_single_totes": {
                name: binned_response(
                    np.concatenate([r["t"] for r in totes if not r["two_pack"]
                                    and not np.isnan(r["gap"]).any()] or [np.zeros(0)]),
                    np.concatenate([r[key] for r in totes if not r["two_pack"]
                                    and not np.isnan(r["gap"]).any()] or [np.zeros(0)]))
                for name, key in (("draws", "gap"), ("projected", "gap_projected"))}}


def markdown(r: dict, name: str) -> str:
    t, codes, draws, off = r["t"], r["kind_codes"], r["draws"], r["off_step"]
    labels = {"gap": "share of end-to-end gap pixels split",
              "seal": "share of seal pixels split", "detections": "detections (score >= 0.5)"}
    return "\n".join([
        f"# How far a prior draw moves the masks ({r['weights']}, {r['data']})", "",
        f"`{r['command']}` at {r['commit']} on {r['machine']}. {r['totes']} reading totes "
        f"({r['two_pack_totes']} two-pack), K = {r['K']}; the kinds' mean posterior codes from "
        f"the other {r['images'] - r['totes']}, {r['step_length']} apart.", "",
        f"Along the step from the singles' code (t = 0) to the two-packs' (t = 1): the prior "
        f"mean lies at t = {t['prior_mean']}, its draws' within-tote sd is "
        f"{t['within_tote_sd']}, 90 % of them lie in [{t['p5']}, {t['p95']}], and "
        f"{t['share_beyond_codes']:.0%} lie beyond one of the codes. Distance from the line "
        f"through the codes: draws {off['prior_draws']}, prior means {off['prior_means']}, "
        f"the fitting totes' posterior means {r['off_step_posterior_means']}.", "",
        "| | singles' code | two-packs' code | decoded | mean | within-tote sd | "
        "within-tote slope on t | R^2 | sd from the step alone |",
        "|---|---|---|---|---|---|---|---|---|",
        *(f"| {labels[k]} ({codes[k]['totes']} totes) | {codes[k]['singles_code']} | "
          f"{codes[k]['two_packs_code']} | {name_} | {d['mean']} | {d['within_tote_sd']} | "
          f"{d['slope']} | {d['r2']} | {d['spread_from_step']} |"
          for k in codes for name_, d in (("draws", draws["plain"][k]),
                                          ("draws projected onto the line",
                                           draws["projected"][k]))), "",
        "In totes of singles (every end-to-end gap is between two items, so splitting is "
        "right), the share of gap pixels split by the draws landing at each t:", "",
        "| t | " + " | ".join(_bin(b) for b in r["gap_response_in_single_totes"]["draws"])
        + " |", "|---|" + "---|" * len(T_BINS[1:]),
        *(f"| {label} | " + " | ".join(f"{b['mean']} ({b['draws']})" if b["mean"] is not None
                                       else "-" for b in r["gap_response_in_single_totes"][k])
          + " |" for k, label in (("draws", "draws"), ("projected", "projected draws"))), "",
        f"![t against the gap share per draw]({name}.png)", ""])


def _bin(b: dict) -> str:
    if b["t_from"] is None:
        return f"< {b['t_to']}"
    return f">= {b['t_from']}" if b["t_to"] is None else f"{b['t_from']} - {b['t_to']}"


def figure(totes: list[dict], path, weights: str) -> None:
    """Per draw, its position along the step against the share of gap pixels it splits;
    the kinds' codes at t = 0 and 1, averaged over the totes."""
    have = [r for r in totes if not np.isnan(r["gap_codes"]).any()]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), sharey=True)
    for ax, key, title in ((axes[0], "gap", "prior draws"),
                           (axes[1], "gap_projected", "prior draws projected onto the line")):
        for two_pack, colour, label in ((False, "tab:blue", "totes of singles"),
                                        (True, "tab:orange", "two-pack totes")):
            rows = [r for r in have if r["two_pack"] == two_pack]
            if not rows:
                continue
            ax.scatter(np.concatenate([r["t"] for r in rows]),
                       np.concatenate([r[key] for r in rows]), s=4, alpha=0.3, color=colour,
                       label=f"{title}, {label}")
            ends = np.stack([r["gap_codes"] for r in rows]).mean(axis=0)
            ax.plot([0, 1], ends, "o-", color=colour, markersize=8, markeredgecolor="black",
                    label=f"kinds' codes, {label} (mean)")
        ax.set_xlabel("position t from the singles' code (0) to the two-packs' (1)")
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("share of end-to-end gap pixels split")
    fig.suptitle(f"How far a prior draw moves the masks: {weights}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    run_script(main, "draw_response")
