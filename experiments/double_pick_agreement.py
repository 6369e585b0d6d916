"""Where a run's double picks came from: the two bags each lifted, whether they lay end to
end (the look a joined pack has) or side by side, and, for a latent model, how many of its
K samples merged them.

    python experiments/double_pick_agreement.py --runs runs/robot23/maskrcnn \
        runs/robot23/latent-p0.9 [--name double_pick_agreement]

Each double pick is replayed (`picksim replay`'s code, which checks the outcome again). Two
bags lie *end to end* when some compartment of one has a compartment of the other about a
bag's length (within 3 cm) away along its length and within 3 cm across: the pairs a
joined pack looks like. A sample *merges* the pair when one of its masks covers at least
30 % of the visible pixels of each. A latent model that knows where it cannot tell a pack
from two bags has samples that disagree there, and its 0.9-confidence masks then split
them; a double pick that most samples merge is one the model was sure of.
Writes experiments/results/<name>.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from tqdm import tqdm

from picksim.bench.diagnosis import MERGE_COVER
from picksim.bench.replay import BagPose, replay
from picksim.bench.results import read_records
from picksim.provenance import ROOT, provenance, repository_path

NEAR = 0.03  # metres of slack in "a bag's length away" and "in line"


def relation(a: BagPose, b: BagPose) -> str:
    """'end to end' or 'side by side' (in line across the width) or 'other'."""
    u = np.array([math.cos(a.yaw), math.sin(a.yaw)])
    v = np.array([-u[1], u[0]])
    best = "other"
    for ca in a.centres:
        for cb in b.centres:
            d = np.subtract(cb, ca)
            along, across = abs(float(d @ u)), abs(float(d @ v))
            if abs(along - a.length) < NEAR and across < NEAR:
                return "end to end"
            if abs(across - a.width) < NEAR and along < NEAR:
                best = "side by side"
    return best


def merged_by(masks: np.ndarray, one: np.ndarray, other: np.ndarray) -> bool:
    """Whether one of `masks` covers MERGE_COVER of each of the two bags' pixels."""
    if len(masks) == 0:
        return False
    cover_one = (masks & one).sum(axis=(1, 2)) / max(one.sum(), 1)
    cover_other = (masks & other).sum(axis=(1, 2)) / max(other.sum(), 1)
    return bool(((cover_one >= MERGE_COVER) & (cover_other >= MERGE_COVER)).any())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", nargs="+", required=True, help="run folders")
    parser.add_argument("--name", default="double_pick_agreement")
    args = parser.parse_args()
    result = {**provenance(), "runs": {}}
    md = ["# Where the double picks came from", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}).", "",
          "| run | double picks | end to end | side by side | other | samples merging the "
          "pair (quartiles, of K) |", "|---|---|---|---|---|---|"]
    for folder in map(Path, args.runs):
        records, _ = read_records(folder / "records.jsonl")
        doubles = [i for i, r in enumerate(records) if r["outcome"] == "double"]
        rows = []
        for index in tqdm(doubles, desc=folder.name, unit="pick"):
            replayed = replay(folder, index)
            first, second = replayed.record["lifted"][:2]
            pose = replayed.poses
            instances = replayed.before.instances
            one, other = instances == first, instances == second
            samples = replayed.prediction.samples
            rows.append({"attempt": index, "lifted": replayed.record["lifted"],
                         "replay_matches": replayed.matches,
                         "relation": relation(pose[first], pose[second]),
                         "samples": len(samples),
                         "samples_merging": sum(merged_by(s.masks, one, other) for s in samples)})
        counts = {k: sum(r["relation"] == k for r in rows)
                  for k in ("end to end", "side by side", "other")}
        merging = [r["samples_merging"] for r in rows if r["samples"]]
        quartiles = np.percentile(merging, [25, 50, 75]).tolist() if merging else None
        result["runs"][repository_path(folder)] = {"double_picks": len(rows), **counts,
                                                   "samples_merging_quartiles": quartiles,
                                                   "picks": rows}
        k = rows[0]["samples"] if rows else 0
        md.append(f"| {repository_path(folder)} | {len(rows)} | {counts['end to end']} | "
                  f"{counts['side by side']} | {counts['other']} | "
                  f"{quartiles if quartiles else '-'}{f' of {k}' if merging else ''} |")
    out = ROOT / "experiments" / "results"
    (out / f"{args.name}.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / f"{args.name}.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
