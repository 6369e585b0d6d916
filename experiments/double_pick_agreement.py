"""Where a run's double picks came from: the seam between the two bags each lifted, and,
for a latent model, how many of its K samples merged them. If the latent model's double
picks sit on flush seams end to end (the look a joined pack's seal has: the one place the
image cannot tell one item from two) and its samples agree there, it does not put its
spread where it matters; if they sit elsewhere, that is where to look next.

    python experiments/double_pick_agreement.py --runs RUN [RUN ...] [--threads T]
        [--name double_pick_agreement]

RUN is a folder `picksim run` or robot_table.py wrote; the runs must share their starting
totes (one robot table). Each double pick is replayed (`picksim replay`'s code, which checks
the outcome again) and the seam between the two lifted bags (the first two, where more
came up) classified by `lab.seams.seam_between` on the compartments of the tote
before the grasp: flush end to end, flush side by side, across a height step, or apart
(not touching in view: one lay under the other). Beside each kind: how many grasps were
planned on a mask merging the two (record `truth`), and for a latent run how many of its
samples merged them (one mask covering MERGE_COVER of each: 15 or more of 16 is where a
merge survives the 0.9-confidence masks) and the mean share of the seam's pixels a sample
splits (puts a boundary within 1 px of: a merged pair's masks may still stop short of part
of its seam). The base rate beside them: the touching pairs of bags of each kind in the
runs' starting totes (every episode's first observation).
Writes experiments/results/<name>.{json,md,png}.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
from lab.seams import SEAM_KINDS, merged_by, seam_between, split_map, touching_pairs
from tqdm import tqdm

from picksim.bench.env import TotePickEnv
from picksim.bench.harness import episode_seed
from picksim.bench.replay import load_run_settings, replay
from picksim.errors import UsageError, run_script
from picksim.provenance import RESULTS, provenance, repository_path, write_result
from picksim.sim.compartments import compartment_labels
from picksim.sim.observation import Observation

KINDS = tuple(k for k in SEAM_KINDS if k != "seal") + ("apart",)  # two items never share a seal
NAMES = {"flush_end": "flush, end to end (looks like a seal)", "flush_side":
         "flush, side by side", "step": "across a height step", "apart": "apart in view"}


def compartments(env: TotePickEnv, observation: Observation
                 ) -> tuple[np.ndarray, dict[int, int]]:
    """The observation's compartment labels and {label: bag instance}."""
    parts, pack_of = compartment_labels(env.scene, observation.instances, observation.grid)
    items = {int(i): int(i) for i in np.unique(observation.instances) if i > 0}
    return parts, {**items, **pack_of}


def touching_bag_pairs(env: TotePickEnv, observation: Observation) -> Counter[str]:
    """Pairs of visible bags by the kind of seam between them (pairs apart not counted):
    `seam_between` for each pair of bags that some two of their compartments touch."""
    parts, item_of = compartments(env, observation)
    touching = {tuple(sorted((item_of[i], item_of[j])))
                for i, j, _ in touching_pairs(parts, observation.height, item_of)
                if item_of[i] != item_of[j]}
    return Counter(seam_between(parts, observation.height, item_of, a, b)[0]
                   for a, b in sorted(touching))


def double_pick(folder: Path, index: int, env: TotePickEnv) -> dict[str, Any]:
    """One double pick, replayed: its seam kind, merge, cups, and the samples merging the
    two bags and splitting their seam."""
    replayed = replay(folder, index, env)
    a, b = replayed.record["lifted"][:2]
    obs = replayed.before
    parts, item_of = compartments(env, obs)
    kind, seam = seam_between(parts, obs.height, item_of, a, b)
    truth = replayed.record["truth"]
    samples = replayed.prediction.samples
    split = (float(np.mean([split_map(s.masks, s.scores)[seam].mean() for s in samples]))
             if samples and seam.any() else None)
    one, other = obs.instances == a, obs.instances == b
    return {"attempt": index, "episode": replayed.record["episode"],
            "step": replayed.record["step"], "lifted": [a, b], "kind": kind,
            "on_merge": {a, b} <= set(truth["mask_bags"]),
            "cups_on_both": {a, b} <= set(truth["cup_bags"]),
            "samples": len(samples),
            "samples_merging": sum(merged_by(s.masks, one, other) for s in samples),
            "samples_split": split, "replay_matches": replayed.matches}


def summarise(doubles: list[dict[str, Any]], attempts: int) -> dict[str, Any]:
    """Counts per seam kind; for a latent run the samples' mean split share at each and
    the double picks most samples (all but at most one) merged."""
    rows = {}
    for kind in KINDS:
        here = [d for d in doubles if d["kind"] == kind]
        splits = [d["samples_split"] for d in here if d["samples_split"] is not None]
        rows[kind] = {"doubles": len(here), "on_merge": sum(d["on_merge"] for d in here),
                      "cups_on_both": sum(d["cups_on_both"] for d in here),
                      "samples_split": float(np.mean(splits)) if splits else None,
                      "most_samples_merging": sum(d["samples"] > 0 and d["samples_merging"]
                                                  >= d["samples"] - 1 for d in here)}
    return {"attempts": attempts, "doubles": len(doubles),
            "replays_differing": sum(not d["replay_matches"] for d in doubles), "rows": rows}


def figure(result: dict[str, Any], path: Path) -> None:
    """Double picks per 1000 attempts by seam kind, per run, beside the base rate."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 3.8))
    x = np.arange(len(KINDS))
    width = 0.8 / len(result["runs"])
    for k, run in enumerate(result["runs"].values()):
        per_1000 = [1000 * run["rows"][kind]["doubles"] / run["attempts"] for kind in KINDS]
        left.bar(x + k * width, per_1000, width, label=run["label"])
    left.set_xticks(x + 0.4 - width / 2, [NAMES[k].split(" (")[0] for k in KINDS], fontsize=8)
    left.set_ylabel("double picks per 1000 attempts")
    left.legend(fontsize=7)
    base = result["starting_totes"]["touching_pairs"]
    right.bar(x[:-1], [base[k] for k in KINDS[:-1]], 0.6, color="grey")
    right.set_xticks(x[:-1], [NAMES[k].split(" (")[0] for k in KINDS[:-1]], fontsize=8)
    right.set_ylabel("touching pairs in the starting totes")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def markdown(result: dict[str, Any], name: str) -> str:
    base = result["starting_totes"]
    pairs = sum(base["touching_pairs"].values())
    lines = [f"# Which seams the robot's double picks sit on ({base['episodes']} starting "
             "totes)", "", f"`{result['command']}` at `{result['commit']}` "
             f"({result['machine']}).", "",
             "| run | seam between the two lifted bags | double picks | per 1000 attempts | "
             "planned on a mask merging both | cups on both | latent: all samples but at "
             "most one merging them | latent: share of that seam's pixels a sample splits |",
             "|---|---|---|---|---|---|---|---|"]
    for run in result["runs"].values():
        label = run["label"]
        for kind in KINDS:
            r = run["rows"][kind]
            split = "" if r["samples_split"] is None else f"{r['samples_split']:.2f}"
            lines.append(f"| {label} | {NAMES[kind]} | {r['doubles']} | "
                         f"{1000 * r['doubles'] / run['attempts']:.1f} | {r['on_merge']} | "
                         f"{r['cups_on_both']} | {r['most_samples_merging']} | {split} |")
        lines.append(f"| {label} | all ({run['attempts']} attempts; replays differing "
                     f"from the record: {run['replays_differing']}) | {run['doubles']} | "
                     f"{1000 * run['doubles'] / run['attempts']:.1f} | | | | |")
    lines += ["", f"Base rate: of the {pairs} touching pairs of bags in the starting totes, "
              + ", ".join(f"{NAMES[k]} {base['touching_pairs'][k]} "
                          f"({base['touching_pairs'][k] / max(pairs, 1):.0%})"
                          for k in KINDS[:-1]) + ".", "", f"![double picks by seam]({name}.png)"]
    return "\n".join(lines) + "\n"


def measure(folders: list[Path]) -> dict[str, Any]:
    """The starting totes' base rate and every run's double picks by seam kind. Raises
    UsageError for a folder that is no run, or runs that start from different totes."""
    settings = [load_run_settings(folder) for folder in folders]
    starts = {(s.spec.seed, json.dumps(s.scene.to_dict(), sort_keys=True)) for s in settings}
    if len(starts) > 1:
        raise UsageError("the runs start from different totes (seed or scene config); "
                         "compare the runs of one robot table")
    spec = settings[0].spec
    env = settings[0].env()
    episodes = sorted({r["episode"] for s in settings for r in s.records})
    base: Counter[str] = Counter()
    for episode in tqdm(episodes, desc="starting totes", unit="tote"):
        env.reset(seed=episode_seed(spec.seed, episode))
        base += touching_bag_pairs(env, env.observation)
    result: dict[str, Any] = {"starting_totes": {
        "episodes": len(episodes), "touching_pairs": {k: base[k] for k in KINDS[:-1]}},
        "runs": {}}
    for folder, setting in zip(folders, settings, strict=True):
        run_spec, records = setting.spec, setting.records
        wanted = [i for i, r in enumerate(records) if r["outcome"] == "double"]
        doubles = [double_pick(folder, i, env)
                   for i in tqdm(wanted, desc=f"double picks of {folder.name}", unit="pick")]
        result["runs"][repository_path(folder)] = {"label": run_spec.label,
                                                   **summarise(doubles, len(records)),
                                                   "picks": doubles}
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", nargs="+", type=Path, required=True, help="run folders")
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--name", default="double_pick_agreement")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    try:
        result = {**provenance(), **measure(args.runs)}
    except UsageError as exc:
        raise UsageError(f"{exc}; make the runs first, e.g. `python experiments/robot_table.py "
                         "--grasps 1000 --out runs/robot`") from None
    figure(result, RESULTS / f"{args.name}.png")
    write_result(args.name, result, markdown(result, args.name))


if __name__ == "__main__":
    run_script(main, "double_pick_agreement")
