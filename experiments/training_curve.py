"""Does the decoder come to use z as training goes on? The training curve of latent arms
beside their matched MaskRCNN, measured at every kept step (`steps/model-N.pt`).

    python experiments/training_curve.py --arm latent-reference=DIR [--arm NAME=DIR ...]
        [--baseline DIR ...] [--data data/a23] [--split val] [--images 32] [--ap-images 100]
        [--samples 16] [--threads 1] [--start CKPT] [--every 1] [--cache runs/training-curve]
        [--name training_curve]

DIR is a `picksim train` folder (its `steps/` hold the kept models), named as given (a
relative path, as runs/NAME linked to a folder outside the work tree). At each kept step of
each latent arm, on the same first `images` scenes of the split (fixed, held out):

- z's use, paired per scene: the MaskRCNN loss decoding the scene's own posterior mean
  minus decoding the next scene's, and minus decoding the prior mean (negative: z carries
  what the encoder read in the ground truth), with 95 % bootstrap intervals over scenes;
- the samples (K of them, from the prior): their diversity (mean pairwise instance-set
  distance), and at the pixels of each kind of seam (a joined pack's seal, a flush gap end
  to end that looks like one, side by side, a step, a bag's interior) the share of samples
  that put a boundary there (split) and its spread 4 s (1 - s), with intervals;
- mask AP (COCO segm, 0.50:0.95) of the prior mean on the first `ap-images` scenes.

The matched MaskRCNN's kept model of the same step gives its AP on the same scenes and
its split at the same seams. A training that started from another's kept step N (a second
stage from `stage-X/steps/model-N.pt`) counts its steps on from N, so a stage two
continues its stage one's curve; it is paired with the baseline folder that started from
the same step (its second stage), named `maskrcnn+N`. One record per (arm, step) is
appended to CACHE/NAME.jsonl as it is measured; a rerun measures only the steps not yet
there (new checkpoints as they land). The result is experiments/results/NAME.{json,md};
`python experiments/figures.py --only training_curve` draws it.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lab.compartments import CompartmentTruth
from lab.inputs import DATA_SET, open_data_set
from lab.seams import seam_pixels, split_map
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO
from scipy import stats
from tqdm import tqdm

from picksim.errors import UsageError, run_script
from picksim.provenance import commit, provenance, write_result
from segmentation.checkpoint import CheckpointError, load, read
from segmentation.data import ToteDataset
from segmentation.heap import keep_freed_memory
from segmentation.inference import detection_set, draw_samples, sample_generator
from segmentation.maskrcnn import image_tensor
from segmentation.metrics import sample_diversity, summarize
from segmentation.usage import usage_losses

KEPT = re.compile(r"model-(\d+)\.pt$")
PLACES = ("seal", "flush_end", "flush_side", "step", "interior")
AP_FLOOR = 0.05  # detections that enter the AP: all the box head keeps
BOOTSTRAP = 2000  # resamples of the scenes behind every interval


def kept_steps(folder: Path, start: int = 0) -> dict[int, Path]:
    """{step: model file} of a training folder's kept models, counted on from `start`."""
    found = {}
    for path in (folder / "steps").glob("model-*.pt"):
        match = KEPT.search(path.name)
        if match:
            found[start + int(match.group(1))] = path
    return dict(sorted(found.items()))


def start_step(folder: Path) -> int:
    """The step a training went on from: N where its first kept model's `init` checkpoint is
    a kept step `steps/model-N.pt` of another training (a stage that started from a kept
    step of the stage before), else 0 (a start from shipped weights or from nothing)."""
    steps = kept_steps(folder)
    if not steps:
        return 0
    try:
        meta = read(next(iter(steps.values())))["meta"]
    except CheckpointError as exc:
        raise UsageError(str(exc)) from None
    init = (meta.get("init") or {}).get("checkpoint")
    if not init or Path(init).parent.name != "steps":
        return 0
    match = KEPT.search(Path(init).name)
    return int(match.group(1)) if match else 0


def baseline_name(start: int) -> str:
    """The matched MaskRCNN's records of the training that started from step `start`."""
    return "maskrcnn" if start == 0 else f"maskrcnn+{start}"


def is_baseline(name: str) -> bool:
    """Whether records of this name are the matched MaskRCNN's (`baseline_name`'s)."""
    return name.startswith("maskrcnn")


def interval(values: np.ndarray, seed: int, weights: np.ndarray | None = None
             ) -> dict[str, float]:
    """The mean of per-scene `values` (or the ratio of sums values / weights, as a pixel
    share pooled over scenes) and its 95 % percentile-bootstrap interval over scenes."""
    values = np.asarray(values, float)
    weights = np.ones_like(values) if weights is None else np.asarray(weights, float)
    if weights.sum() == 0:
        return {"mean": float("nan"), "low": float("nan"), "high": float("nan")}
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(values), (BOOTSTRAP, len(values)))
    totals = weights[picks].sum(axis=1)
    ratios = values[picks].sum(axis=1)[totals > 0] / totals[totals > 0]
    low, high = np.percentile(ratios, [2.5, 97.5])
    return {"mean": float(values.sum() / weights.sum()), "low": float(low), "high": float(high)}


# The question is whether z's use is flat or rising past the first 1000 steps, where
# every arm is still blind to z: a trend is fitted from there on, and one over the second
# half of the steps, which tells a rise that goes on from one that came early and stopped.
TREND_FROM_STEP = 1000
TRENDS = {"own_minus_other": lambda r: r["own_minus_other"]["mean"],
          "own_minus_prior": lambda r: r["own_minus_prior"]["mean"],
          "diversity": lambda r: r["diversity"]["mean"],
          "split_at_seals": lambda r: r["seams"]["seal"]["split"]["mean"]}


def trend(rows: list[dict[str, Any]], measure: str, from_step: int
          ) -> dict[str, float] | None:
    """The least-squares slope of a measure's step means against images seen, per 10 k
    images, over the steps from `from_step` on, with its 95 % t interval (over the
    checkpoints' scatter about the line: the steps share their scenes, so this is the
    rate's steadiness, not a sampling interval). None below three checkpoints. Its
    `from_step` is the first checkpoint it fits."""
    kept = [r for r in rows if r["step"] >= from_step]
    points = [(r["images_seen"] / 1e4, TRENDS[measure](r)) for r in kept]
    if len(points) < 3:
        return None
    x, y = np.array(points).T
    fit = stats.linregress(x, y)
    half = stats.t.ppf(0.975, len(x) - 2) * fit.stderr
    return {"slope_per_10k": float(fit.slope), "low": float(fit.slope - half),
            "high": float(fit.slope + half), "checkpoints": len(x),
            "from_step": min(r["step"] for r in kept), "to_step": max(r["step"] for r in rows)}


def trends(rows: list[dict[str, Any]], start: int = 0) -> dict[str, dict[str, Any]]:
    """An arm's trends of every measure: from TREND_FROM_STEP on, and over the second half
    of the steps it trained (from halfway between `start`, the step it went on from, and
    its last step)."""
    last = max((r["step"] for r in rows), default=0)
    windows = {f"from_step_{TREND_FROM_STEP}": TREND_FROM_STEP,
               "second_half": (start + last) // 2}
    return {window: {m: trend(rows, m, start) for m in TRENDS}
            for window, start in windows.items()}


class Scenes:
    """The fixed scenes of the curve: images, truths, seam maps, and the COCO ground truth
    of the AP scenes, made once for every checkpoint."""

    def __init__(self, dataset: ToteDataset, images: int, ap_images: int) -> None:
        self.dataset = dataset
        self.count = min(images, len(dataset))
        self.ap_count = min(ap_images, len(dataset))
        compartments = CompartmentTruth(dataset)
        self.inputs, self.places = [], []
        for index in tqdm(range(max(self.count, self.ap_count)), desc="scenes", unit="img"):
            color, height = dataset.arrays(index)
            self.inputs.append((image_tensor(color, height), color, height))
            if index < self.count:
                truths = dataset.truth_masks(index).astype(bool)
                parts, item_of = compartments.labels(dataset, index, truths)
                self.places.append(seam_pixels(parts, height, item_of))
        self.coco = self._coco_truth()

    def _coco_truth(self) -> COCO:
        ids = [self.dataset.images[i]["id"] for i in range(self.ap_count)]
        coco = COCO()
        annotations = [a for i in ids for a in self.dataset.annotations.get(i, [])]
        coco.dataset = {"images": [self.dataset.images[i] for i in range(self.ap_count)],
                        "annotations": annotations,
                        "categories": [{"id": 1, "name": "polybag"}]}
        coco.createIndex()
        return coco

    def mask_ap(self, model: torch.nn.Module) -> float:
        """COCO segm AP of a model's single pass (MaskRCNN, or the latent's prior mean)."""
        results = []
        with torch.inference_mode():
            for index in range(self.ap_count):
                found = detection_set(model([self.inputs[index][0]])[0], AP_FLOOR)
                if not len(found.masks):
                    continue
                rles = mask_utils.encode(np.asfortranarray(
                    found.masks.transpose(1, 2, 0).astype(np.uint8)))
                image_id = self.dataset.images[index]["id"]
                results += [{"image_id": image_id, "category_id": 1, "score": float(s),
                             "segmentation": {"size": list(found.masks.shape[1:]),
                                              "counts": r["counts"].decode("ascii")}}
                            for r, s in zip(rles, found.scores, strict=True)]
        return summarize(self.coco, results)["AP"]

    def seam_splits(self, split_maps: list[np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
        """Per kind of place, per scene: pixels, the sum of the split share and of its
        spread over them."""
        out = {kind: {"pixels": [], "split": [], "spread": []} for kind in PLACES}
        for places, split in zip(self.places, split_maps, strict=True):
            for kind in PLACES:
                where = places[kind]
                out[kind]["pixels"].append(float(where.sum()))
                out[kind]["split"].append(float(split[where].sum()))
                out[kind]["spread"].append(float((4 * split * (1 - split))[where].sum()))
        return {k: {n: np.array(v) for n, v in d.items()} for k, d in out.items()}


def seam_summary(sums: dict[str, dict[str, np.ndarray]], seed: int, spread: bool
                 ) -> dict[str, Any]:
    return {kind: {"pixels": int(d["pixels"].sum()),
                   "split": interval(d["split"], seed, d["pixels"]),
                   **({"spread": interval(d["spread"], seed, d["pixels"])} if spread else {})}
            for kind, d in sums.items()}


def measure_latent(model: torch.nn.Module, scenes: Scenes, samples: int, seed: int
                   ) -> dict[str, Any]:
    usage = usage_losses(model, scenes.dataset, scenes.count)
    own = usage["own_posterior"]
    diversity, splits = [], []
    for index in range(scenes.count):
        image, color, height = scenes.inputs[index]
        draws = draw_samples(model, image, samples, sample_generator(seed, color, height))
        diversity.append(sample_diversity([d.masks for d in draws]))
        splits.append(np.mean([split_map(d.masks, d.scores) for d in draws], axis=0))
    return {"own_minus_other": interval(own - usage["other_posterior"], seed),
            "own_minus_prior": interval(own - usage["prior_mean"], seed),
            "own_better_share": float(np.mean(own < usage["other_posterior"])),
            "loss_own_posterior": float(own.mean()),
            "kl_nats": float(usage["kl"].mean()),
            "diversity": interval(np.array(diversity), seed),
            "seams": seam_summary(scenes.seam_splits(splits), seed, spread=True),
            "mask_ap": scenes.mask_ap(model)}


def measure_baseline(model: torch.nn.Module, scenes: Scenes, seed: int) -> dict[str, Any]:
    splits = []
    with torch.inference_mode():
        for index in range(scenes.count):
            found = detection_set(model([scenes.inputs[index][0]])[0])
            splits.append(split_map(found.masks, found.scores).astype(float))
    return {"seams": seam_summary(scenes.seam_splits(splits), seed, spread=False),
            "mask_ap": scenes.mask_ap(model)}


def measured_at(threads: int) -> dict[str, Any]:
    """What a record was measured with: rows of one result file are measured across
    sessions, as checkpoints land, so each row names its own commit and thread count."""
    return {"commit": commit(), "threads": threads}


def finite_weights(model: torch.nn.Module) -> bool:
    """Whether every floating-point weight of a checkpoint is finite (a training whose
    loss became NaN keeps NaN weights from that step on)."""
    return all(bool(torch.isfinite(t).all()) for t in model.state_dict().values()
               if t.is_floating_point())


def measured_finite(record: dict[str, Any]) -> bool:
    """A record of a checkpoint that had finite weights and gave finite losses (records
    written before `finite_weights` was recorded tell it by their loss)."""
    return (record.get("finite_weights", True)
            and np.isfinite(record.get("loss_own_posterior", 0.0)))


def divergence(folder: Path) -> dict[str, int | None]:
    """Where a training's logged loss first stopped being finite, from its train.jsonl:
    the last finite logged step and the first non-finite one."""
    last_finite = first_nonfinite = None
    for line in (folder / "train.jsonl").read_text().splitlines():
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue  # a torn last line of a training under way
        if "loss" not in record:
            continue
        if np.isfinite(record["loss"]):
            last_finite = record["step"]
        else:
            first_nonfinite = record["step"]
            break
    return {"last_finite_logged_step": last_finite, "first_nonfinite_logged_step":
            first_nonfinite}


def read_cache(path: Path) -> dict[tuple[str, int], dict[str, Any]]:
    done = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                record = json.loads(line)
                done[(record["arm"], record["step"])] = record
            except (json.JSONDecodeError, KeyError):
                continue  # a torn last line is measured again
    return done


def arms(specs: list[str]) -> dict[str, Path]:
    out = {}
    for spec in specs:
        name, _, folder = spec.partition("=")
        if not name or not folder:
            raise UsageError(f"--arm {spec!r}: write NAME=FOLDER")
        if is_baseline(name):
            raise UsageError(f"--arm {name}: names from maskrcnn on are the matched "
                             "baseline's (--baseline)")
        out[name] = Path(folder)
    return out


def curve_figure(result: dict[str, Any], path: Path) -> None:
    """Four panels against images seen, each latent arm a colour, the matched MaskRCNN
    grey: z's use (loss gaps), the samples' split share at seals and at end-to-end gaps
    (dashed), their spread there, and mask AP."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 7), layout="constrained")
    use, split, spread, ap = axes.flat
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]

    def band(ax, x, rows, colour, style="-", label=None):
        ax.plot(x, [r["mean"] for r in rows], style, color=colour, marker="o", ms=3,
                label=label)
        ax.fill_between(x, [r["low"] for r in rows], [r["high"] for r in rows],
                        color=colour, alpha=0.15)

    for colour, (arm, rows) in zip(colours, result["arms"].items(), strict=False):
        x = [r["images_seen"] for r in rows]
        band(use, x, [r["own_minus_other"] for r in rows], colour, label=f"{arm}: own - other")
        band(use, x, [r["own_minus_prior"] for r in rows], colour, ":",
             label=f"{arm}: own - prior mean")
        for kind, style in (("seal", "-"), ("flush_end", "--")):
            band(split, x, [r["seams"][kind]["split"] for r in rows], colour, style,
                 label=f"{arm}: {'seals' if kind == 'seal' else 'end-to-end gaps'}")
            band(spread, x, [r["seams"][kind]["spread"] for r in rows], colour, style,
                 label=f"{arm}: {'seals' if kind == 'seal' else 'end-to-end gaps'}")
        ap.plot(x, [r["mask_ap"] for r in rows], "-o", color=colour, ms=3, label=arm)
        broke = result.get("diverged", {}).get(arm, {}).get("first_nonfinite_logged_step")
        if broke and rows:  # where its loss became NaN, in images: its rows' batch
            at = broke * rows[-1]["images_seen"] / rows[-1]["step"]
            for ax in axes.flat:
                ax.axvline(at, color=colour, ls="-.", lw=0.8,
                           label=f"{arm}: diverged" if ax is use else None)
    runs: dict[str, list[dict[str, Any]]] = {}
    for r in result["maskrcnn"]:
        runs.setdefault(r.get("arm", "maskrcnn"), []).append(r)
    for run, base in runs.items():  # each stage of the matched MaskRCNN its own grey line
        x = [r["images_seen"] for r in base]
        shade, name = ("grey", "matched MaskRCNN") if run == "maskrcnn" else ("dimgrey", run)
        ap.plot(x, [r["mask_ap"] for r in base], "-o", color=shade, ms=3, label=name)
        for kind, style in (("seal", "-"), ("flush_end", "--")):
            split.plot(x, [r["seams"][kind]["split"]["mean"] for r in base], style,
                       color=shade, label=f"{name}: {kind.replace('_', ' ')}")
    use.axhline(0, color="black", lw=0.6)
    use.set(ylabel="loss difference (negative: z is read)", title="z's use, paired per scene")
    split.set(ylabel="share of samples splitting there", title="split at seal-looking seams")
    spread.set(ylabel="4 s (1 - s)", title="the samples' spread there")
    ap.set(ylabel="mask AP (0.50:0.95)", title="mask AP: prior mean and matched MaskRCNN")
    for ax in axes.flat:
        ax.set_xlabel("training images seen")
        ax.legend(fontsize=6)
    fig.suptitle(f"Training curve: {result['images']} fixed {result['split']} scenes, "
                 f"K = {result['samples']}, 95 % bootstrap intervals over scenes", fontsize=10)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def markdown(result: dict[str, Any]) -> str:
    def ci(d: dict[str, float]) -> str:
        return f"{d['mean']:+.3f} [{d['low']:+.3f}, {d['high']:+.3f}]"

    def share(d: dict[str, float]) -> str:
        return f"{d['mean']:.3f} [{d['low']:.3f}, {d['high']:.3f}]"

    def at(r: dict[str, Any]) -> str:
        m = r.get("measured_at")
        if m is None:
            return "not recorded"
        sha, plus, dirty = m["commit"].partition("+")
        return f"{sha[:7]}{plus}{dirty}, {m['threads']} thread{'s' * (m['threads'] > 1)}"

    lines = [f"# The training curve ({result['images']} fixed {result['split']} scenes, "
             f"AP on {result['ap_images']}, K = {result['samples']})", "",
             f"`{result['command']}` at {result['commit']} (its last run; each row names "
             "the commit and threads it was measured at)", "",
             "| arm | step | images seen | own - other posterior loss | own - prior mean | "
             "diversity | split at seals | spread at seals | split at end-to-end gaps | "
             "spread at end-to-end gaps | mask AP | matched MaskRCNN AP | MaskRCNN split at "
             "seals / end-to-end gaps | measured at |", "|" + "---|" * 14]
    for arm, rows in result["arms"].items():
        for r in rows:
            b = r.get("baseline")
            seams = r["seams"]
            lines.append(
                f"| {arm} | {r['step']} | {r['images_seen']} | {ci(r['own_minus_other'])} | "
                f"{ci(r['own_minus_prior'])} | {share(r['diversity'])} | "
                f"{share(seams['seal']['split'])} | {share(seams['seal']['spread'])} | "
                f"{share(seams['flush_end']['split'])} | {share(seams['flush_end']['spread'])} | "
                f"{r['mask_ap']:.3f} | " + (f"{b['mask_ap']:.3f} | "
                                            f"{b['seams']['seal']['split']['mean']:.3f} / "
                                            f"{b['seams']['flush_end']['split']['mean']:.3f} |"
                                            if b else "not kept | |") + f" {at(r)} |")
    lines += ["", "Trends: the least-squares slope per 10 k images [95 % t interval over the "
              f"checkpoints' scatter], from step {TREND_FROM_STEP} on and over the second "
              "half of the steps:",
              "", "| arm | steps | checkpoints | own - other | own - prior mean | diversity | "
              "split at seals |", "|---|---|---|" + "---|" * len(TRENDS)]
    for arm, windows in result.get("trends", {}).items():
        for fits in windows.values():
            fit = next((f for f in fits.values() if f), None)
            if fit is None:
                continue
            lines.append(f"| {arm} | {fit['from_step']}-{fit['to_step']} | "
                         f"{fit['checkpoints']} | " + " | ".join(
                             f"{f['slope_per_10k']:+.3f} [{f['low']:+.3f}, {f['high']:+.3f}]"
                             for f in fits.values()) + " |")
    for arm, info in result.get("diverged", {}).items():
        lines += ["", f"**{arm} diverged**: its logged loss is finite at step "
                  f"{info['last_finite_logged_step']} and NaN from step "
                  f"{info['first_nonfinite_logged_step']} on; its kept "
                  f"{'steps' if len(info['checkpoints']) > 1 else 'step'} "
                  f"{', '.join(map(str, info['checkpoints']))} (non-finite) "
                  "left out of the rows, the trends and the figure."]
    lines += ["", "The matched MaskRCNN (step 0: the checkpoint every arm started from; "
              "maskrcnn+N: its stage that went on from step N):", "",
              "| run | step | images seen | mask AP | split at seals | split at end-to-end "
              "gaps | measured at |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {r.get('arm', 'maskrcnn')} | {r['step']} | {r['images_seen']} | "
              f"{r['mask_ap']:.3f} | "
              f"{share(r['seams']['seal']['split'])} | {share(r['seams']['flush_end']['split'])} | "
              f"{at(r)} |" for r in result["maskrcnn"]]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arm", action="append", required=True, help="NAME=FOLDER of a "
                        "latent training (repeatable)")
    parser.add_argument("--baseline", action="append", default=[],
                        help="the matched MaskRCNN's folder, one per stage (repeatable; "
                        "default: none; the arms' steps show its records where the cache "
                        "has them)")
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--split", default="val")
    parser.add_argument("--images", type=int, default=32)
    parser.add_argument("--ap-images", type=int, default=100)
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--cache", default="runs/training-curve")
    parser.add_argument("--name", default="training_curve")
    parser.add_argument("--start", help="the checkpoint the arms started from (the shipped "
                        "MaskRCNN, assets/weights/maskrcnn.pt), measured as the baseline's "
                        "step 0")
    parser.add_argument("--every", type=int, default=1, help="measure the kept steps that "
                        "are multiples of this (default: every kept step)")
    args = parser.parse_args()
    if args.every < 1:
        raise UsageError(f"--every must be at least 1, got {args.every}")
    torch.set_num_threads(args.threads)
    keep_freed_memory()
    folders = arms(args.arm)
    baselines_in = [Path(b) for b in args.baseline]
    for folder in (*folders.values(), *baselines_in):
        # a training under way may keep none yet
        if not (folder / "train.jsonl").is_file():
            raise UsageError(f"{folder} is no training folder (no train.jsonl): train with "
                             "a recipe whose stage sets keep_every")
    dataset = open_data_set(args.data, args.split)
    cache = Path(args.cache)
    cache.mkdir(parents=True, exist_ok=True)
    log_path = cache / f"{args.name}.jsonl"
    done = read_cache(log_path)
    starts = {folder: start_step(folder) for folder in (*folders.values(), *baselines_in)}
    measured_folders = [*folders.items(),
                        *((baseline_name(starts[b]), b) for b in baselines_in)]
    todo = [(arm, step, path) for arm, folder in measured_folders
            for step, path in kept_steps(folder, starts[folder]).items()
            if step % args.every == 0 and (arm, step) not in done]
    if args.start and ("maskrcnn", 0) not in done:
        todo.insert(0, ("maskrcnn", 0, Path(args.start)))
    if todo:
        scenes = Scenes(dataset, args.images, args.ap_images)
        with open(log_path, "a") as log:
            for arm, step, path in tqdm(todo, desc="checkpoints", unit="ckpt"):
                kind = "maskrcnn" if is_baseline(arm) else "latent"
                try:
                    model, _, meta = load(path, kind)
                except CheckpointError as exc:
                    raise UsageError(str(exc)) from None
                if not finite_weights(model):  # a diverged training: nothing to measure
                    measured = {"finite_weights": False}
                elif kind == "maskrcnn":
                    measured = measure_baseline(model, scenes, args.seed)
                else:
                    measured = measure_latent(model, scenes, args.samples, args.seed)
                batch = meta.get("train_config", {}).get("batch", 0)
                record = {"arm": arm, "step": step, "images_seen": step * batch,
                          "checkpoint": path.as_posix(), **measured,
                          "measured_at": measured_at(args.threads)}
                log.write(json.dumps(record) + "\n")
                log.flush()
                done[(arm, step)] = record
    diverged = {key: r for key, r in done.items() if not measured_finite(r)}
    done = {key: r for key, r in done.items() if key not in diverged}
    baselines = {(arm, step): r for (arm, step), r in done.items() if is_baseline(arm)}
    result = {**provenance(), "command": "python experiments/training_curve.py " + " ".join(
                  [f"--arm {a}={f.as_posix()}" for a, f in folders.items()]
                  + [f"--baseline {b.as_posix()}" for b in baselines_in]
                  + [f"--split {args.split}",
                     f"--images {args.images}", f"--ap-images {args.ap_images}",
                     f"--samples {args.samples}", f"--name {args.name}"]
                  + ([f"--start {args.start}"] if args.start else [])),
              "split": args.split, "images": args.images, "ap_images": args.ap_images,
              "samples": args.samples,
              "arms": {arm: [{**r, "baseline": baselines.get((baseline_name(starts[folder]),
                                                              r["step"]))}
                             for (a, _), r in sorted(done.items()) if a == arm]
                       for arm, folder in folders.items()},
              "maskrcnn": [r for _, r in sorted(baselines.items())]}
    result["trends"] = {arm: trends(rows, starts[folders[arm]])
                        for arm, rows in result["arms"].items()}
    result["diverged"] = {
        arm: {"checkpoints": sorted(step for a, step in diverged if a == arm),
              **divergence(folder)}
        for arm, folder in measured_folders if any(a == arm for a, _ in diverged)}
    write_result(args.name, result, markdown(result))


if __name__ == "__main__":
    run_script(main, "training_curve.py")
